meshloc_add_test(render_test SOURCES
  scene_test.cc render_test.cc ao_baker_test.cc render_cache_test.cc
  LIBS meshloc::render)
meshloc_add_test(texture_test SOURCES
  texture_atlas_test.cc texture_baker_test.cc view_selection_test.cc
  LIBS meshloc::render)
# ml-texture's acceptance test builds its dataset with libsynth (tests may
# use the upper layer; librender itself does not).
meshloc_add_test(texture_synth_test SOURCES texture_synth_test.cc LIBS meshloc::render meshloc::synth)
# Runs the built ml-ao / ml-render (MESHLOC_BIN).
meshloc_add_test(render_tools_test SOURCES tools_test.cc LIBS meshloc::mesh)
add_dependencies(render_tools_test ml-ao ml-render)
