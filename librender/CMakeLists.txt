# meshloc::render — everything that casts rays (Embree scene, renderers,
# bakers, sparse ray-cast queries, the render cache). Its sources arrive with
# the render issue; until then the target only forwards meshloc::mesh so the
# layer exists for the tools and the exported package.
add_library(meshloc_render INTERFACE)
add_library(meshloc::render ALIAS meshloc_render)
set_target_properties(meshloc_render PROPERTIES EXPORT_NAME render)
target_link_libraries(meshloc_render INTERFACE meshloc_mesh embree)
