# meshloc::loc — localization: features, matching, retrieval, lifting, pose
# estimation, evaluation. Sources arrive with the localization issues.
add_library(meshloc_loc INTERFACE)
add_library(meshloc::loc ALIAS meshloc_loc)
set_target_properties(meshloc_loc PROPERTIES EXPORT_NAME loc)
target_link_libraries(meshloc_loc INTERFACE meshloc_render)
