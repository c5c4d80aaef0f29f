meshloc_add_test(core_test SOURCES
  error_test.cc atomic_file_test.cc hash_test.cc progress_test.cc cli_test.cc json_io_test.cc subprocess_test.cc
  LIBS meshloc::mesh)
meshloc_add_test(mesh_test SOURCES mesh_test.cc point_cloud_test.cc LIBS meshloc::mesh)
meshloc_add_test(geometry_test SOURCES camera_test.cc rigid3_test.cc LIBS meshloc::mesh)
meshloc_add_test(ply_io_test SOURCES ply_io_test.cc LIBS meshloc::mesh OpenMeshCore CGAL::CGAL)
meshloc_add_test(mesh_formats_test SOURCES obj_io_test.cc off_io_test.cc xyz_io_test.cc draco_io_test.cc mesh_io_test.cc
  LIBS meshloc::mesh OpenMeshCore CGAL::CGAL)
meshloc_add_test(colmap_model_test SOURCES colmap_model_test.cc hloc_lists_test.cc LIBS meshloc::mesh)
meshloc_add_test(dataset_test SOURCES dataset_manifest_test.cc dataset_verify_test.cc dataset_import_test.cc LIBS meshloc::mesh_image)
meshloc_add_test(image_io_test SOURCES image_io_test.cc depth_map_io_test.cc LIBS meshloc::mesh_image OpenEXR::OpenEXR OpenImageIO::OpenImageIO)
meshloc_add_test(simplify_test SOURCES simplify_test.cc mesh_distance_test.cc remesh_test.cc LIBS meshloc::mesh)
meshloc_add_test(poisson_test SOURCES poisson_test.cc poisson_octree_test.cc surface_trim_test.cc normal_estimation_test.cc LIBS meshloc::mesh)
