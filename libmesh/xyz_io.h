// Plain-text point sets as in CGAL's examples: XYZ ("x y z" per line,
// optionally followed by "nx ny nz") and PWN (points with normals, always 6
// numbers). Blank lines and '#' comment lines are skipped and line 1 may hold
// the point count, as in CGAL::IO::read_XYZ.
#pragma once

#include <string>

#include "libmesh/point_cloud.h"

namespace meshloc::mesh {

// Throws meshloc::Error naming the file and the 1-based line on malformed or
// non-finite numbers, lines with other than 3 or 6 numbers (6 for .pwn),
// files mixing lines with and without normals, and a point count on line 1
// that differs from the points read.
PointCloud ReadXyzPointCloud(const std::string& path);

// Writes normals when the cloud has them (required for .pwn); colors and
// scalars have no place in the format and are dropped. Atomic.
void WriteXyzPointCloud(const PointCloud& cloud, const std::string& path);

}  // namespace meshloc::mesh
