# meshloc::loc — localization: features, matching, retrieval, lifting, pose
# estimation, evaluation.
add_library(meshloc_loc STATIC
  absolute_pose.cc
  correspondences.cc
  error_plot.cc
  evaluation.cc
  p3p.cc
  pose_refinement.cc
  position_averaging.cc
  report.cc
)
add_library(meshloc::loc ALIAS meshloc_loc)
set_target_properties(meshloc_loc PROPERTIES EXPORT_NAME loc OUTPUT_NAME meshloc_loc)
target_link_libraries(meshloc_loc PUBLIC meshloc_render PRIVATE TBB::tbb)
meshloc_set_warnings(meshloc_loc)
