# meshloc::synth — the synthetic dataset generator: the procedural town-square
# scene (geometry + textures) and, on top of it, cameras, photos, queries,
# point cloud and pairs.
add_library(meshloc_synth STATIC
  building.cc
  camera_placement.cc
  city_scene.cc
  mesh_builder.cc
  photo_model.cc
  point_cloud_synth.cc
  procedural_texture.cc
  synth_dataset.cc
  view_overlap.cc
)
add_library(meshloc::synth ALIAS meshloc_synth)
set_target_properties(meshloc_synth PROPERTIES EXPORT_NAME synth OUTPUT_NAME meshloc_synth)
target_link_libraries(meshloc_synth PUBLIC meshloc_render PRIVATE TBB::tbb)
meshloc_set_warnings(meshloc_synth)
