# Tool tests: run the built executables on tiny inputs.
meshloc_add_test(tools_test SOURCES ml_convert_test.cc LIBS meshloc::mesh)
add_dependencies(tools_test ml-convert)
meshloc_add_test(ml_eval_tool_test SOURCES ml_eval_test.cc LIBS meshloc::loc)
add_dependencies(ml_eval_tool_test ml-eval)
meshloc_add_test(ml_data_tool_test SOURCES ml_data_test.cc LIBS meshloc::mesh)
add_dependencies(ml_data_tool_test ml-data)
meshloc_add_test(ml_texture_tool_test SOURCES ml_texture_test.cc LIBS meshloc::render)
add_dependencies(ml_texture_tool_test ml-texture)
