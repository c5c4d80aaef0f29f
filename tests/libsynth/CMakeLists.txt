meshloc_add_test(synth_scene_test SOURCES
  city_scene_test.cc procedural_texture_test.cc
  LIBS meshloc::synth)
meshloc_add_test(synth_dataset_test SOURCES
  photo_model_test.cc point_cloud_synth_test.cc synth_dataset_test.cc
  LIBS meshloc::synth)
