// Plain-text point sets as in CGAL's examples: XYZ ("x y z" per line, optionally
// followed by "nx ny nz") and PWN (points with normals, always 6 numbers).
#pragma once

#include <string>

#include "libmesh/point_cloud.h"

namespace meshloc::mesh {

PointCloud ReadXyzPointCloud(const std::string& path);
// Writes normals when the cloud has them (required for .pwn).
void WriteXyzPointCloud(const PointCloud& cloud, const std::string& path);

}  // namespace meshloc::mesh
