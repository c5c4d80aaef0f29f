meshloc_add_test(pose_test SOURCES
  p3p_test.cc absolute_pose_test.cc pose_refinement_test.cc position_averaging_test.cc
  LIBS meshloc::loc)
meshloc_add_test(evaluation_test SOURCES evaluation_test.cc LIBS meshloc::loc)
meshloc_add_test(report_test SOURCES report_test.cc LIBS meshloc::loc)
meshloc_add_test(sfm_baseline_test SOURCES sfm_baseline_test.cc LIBS meshloc::loc)
meshloc_add_test(feature_io_test SOURCES feature_io_test.cc LIBS meshloc::loc hdf5::hdf5)
meshloc_add_test(localize_test SOURCES
  lifting_test.cc match_strategies_test.cc localizer_test.cc
  LIBS meshloc::loc)
meshloc_add_test(sift_test SOURCES sift_test.cc LIBS meshloc::loc)
meshloc_add_test(matching_test SOURCES matching_test.cc LIBS meshloc::loc)
meshloc_add_test(retrieval_test SOURCES retrieval_test.cc LIBS meshloc::loc)
