# meshloc::mesh — the scene data model, its file formats, geometry that needs
# no ray casting, and the shared utilities (errors, logging, CLI, progress,
# hashing, atomic writes, JSON).
configure_file(version.h.in ${CMAKE_BINARY_DIR}/generated/libmesh/version.h @ONLY)

add_library(meshloc_mesh STATIC
  atomic_file.cc
  camera.cc
  cli.cc
  colmap_model.cc
  dataset_import.cc
  dataset_import_12scenes.cc
  dataset_import_aachen.cc
  dataset_import_colmap.cc
  dataset_manifest.cc
  dataset_verify.cc
  depth_map_io.cc
  draco_io.cc
  error.cc
  hash.cc
  hloc_lists.cc
  image_io.cc
  json_io.cc
  logging.cc
  mesh.cc
  mesh_distance.cc
  mesh_io.cc
  normal_estimation.cc
  obj_io.cc
  off_io.cc
  ply_io.cc
  ply_write.cc
  point_cloud.cc
  poisson.cc
  poisson_extract.cc
  poisson_octree.cc
  poisson_solver.cc
  progress.cc
  remesh.cc
  rigid3.cc
  simplify.cc
  subprocess.cc
  surface_trim.cc
  xyz_io.cc
)
add_library(meshloc::mesh ALIAS meshloc_mesh)
set_target_properties(meshloc_mesh PROPERTIES EXPORT_NAME mesh OUTPUT_NAME meshloc_mesh)
target_include_directories(meshloc_mesh PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(meshloc_mesh
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json CLI11::CLI11 spdlog::spdlog TBB::tbb
  PRIVATE draco::draco OpenImageIO::OpenImageIO OpenEXR::OpenEXR PkgConfig::xxhash CGAL::CGAL)
meshloc_set_warnings(meshloc_mesh)
# CGAL's jet fitting needs its Eigen SVD, and its parallel point-set
# processing TBB (both linked above).
set_source_files_properties(normal_estimation.cc PROPERTIES COMPILE_DEFINITIONS "CGAL_EIGEN3_ENABLED;CGAL_LINKED_WITH_TBB")
