meshloc_add_test(pose_test SOURCES
  p3p_test.cc absolute_pose_test.cc pose_refinement_test.cc position_averaging_test.cc
  LIBS meshloc::loc)
meshloc_add_test(evaluation_test SOURCES evaluation_test.cc LIBS meshloc::loc)
meshloc_add_test(report_test SOURCES report_test.cc LIBS meshloc::loc)
