# One executable per stage, each a thin main over one library call.
