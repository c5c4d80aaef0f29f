# One executable per stage, each a thin main over one library call.
meshloc_add_tool(ml-render SOURCES ml_render.cc LIBS meshloc::render)
meshloc_add_tool(ml-ao SOURCES ml_ao.cc LIBS meshloc::render)
meshloc_add_tool(ml-convert SOURCES ml_convert.cc LIBS meshloc::mesh)
meshloc_add_tool(ml-eval SOURCES ml_eval.cc LIBS meshloc::loc)
meshloc_add_tool(ml-report SOURCES ml_report.cc LIBS meshloc::loc)
meshloc_add_tool(ml-texture SOURCES ml_texture.cc LIBS meshloc::render)
meshloc_add_tool(ml-data SOURCES ml_data.cc LIBS meshloc::mesh)
