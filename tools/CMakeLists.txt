# One executable per stage, each a thin main over one library call.
meshloc_add_tool(ml-convert SOURCES ml_convert.cc LIBS meshloc::mesh)
