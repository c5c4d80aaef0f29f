# meshloc::loc — localization: features, matching, retrieval, lifting, pose
# estimation, evaluation.
add_library(meshloc_loc STATIC
  absolute_pose.cc
  correspondences.cc
  covisibility.cc
  error_plot.cc
  evaluation.cc
  feature_io.cc
  lifting.cc
  localizer.cc
  match_strategies.cc
  matching.cc
  p3p.cc
  pose_refinement.cc
  position_averaging.cc
  report.cc
  report_plot.cc
  retrieval.cc
  sfm_baseline.cc
  sift.cc
)
add_library(meshloc::loc ALIAS meshloc_loc)
set_target_properties(meshloc_loc PROPERTIES EXPORT_NAME loc OUTPUT_NAME meshloc_loc)
target_link_libraries(meshloc_loc PUBLIC meshloc_render PRIVATE TBB::tbb SQLite::SQLite3 PkgConfig::hdf5 meshloc_opencv_features2d)
meshloc_set_warnings(meshloc_loc)
