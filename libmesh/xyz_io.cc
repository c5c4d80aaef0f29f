#include "libmesh/xyz_io.h"

#include <cmath>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/io_internal.h"

namespace meshloc::mesh {
namespace {

bool IsPwn(const std::string& path) {
  return io::LowerExtension(path) == ".pwn";
}

}  // namespace

// Follows CGAL::IO::read_XYZ line by line: blank lines and lines whose first
// non-blank character is '#' are skipped; line 1 may hold just the point
// count; every other line holds "x y z" or "x y z nx ny nz". Unlike CGAL,
// which ignores extra numbers, uses a zero normal for 3-number lines among
// 6-number ones and ignores the count, this reader rejects lines with another
// number of values, files that mix lines with and without normals, and a
// count that does not match the points read (a truncated file): each would
// otherwise be silently wrong.
PointCloud ReadXyzPointCloud(const std::string& path) {
  const std::string data = io::ReadWholeFile(path);
  const bool pwn = IsPwn(path);
  PointCloud cloud;
  cloud.positions.reserve(data.size() / 24);
  io::LineScanner lines(data);
  std::string_view line;
  int64_t declared_count = -1;
  int values_per_line = 0;  // 3 or 6, fixed by the first point line
  while (lines.Next(&line)) {
    line = io::Trim(line);
    if (line.empty() || line.front() == '#') continue;
    const int64_t line_number = lines.line_number();
    io::Tokenizer tokens(line);
    std::string_view token[7];
    int n = 0;
    while (n < 7 && tokens.Next(&token[n])) ++n;
    const auto where = [&] {
      return ErrorLocation{path, line_number, "point " + std::to_string(cloud.positions.size())};
    };
    if (n == 1 && line_number == 1 && io::ParseNumber(token[0], &declared_count) && declared_count >= 0) continue;
    if (n != 3 && n != 6) {
      throw Error(where(),
                  "expected 3 (x y z) or 6 (x y z nx ny nz) numbers, found " +
                      (n == 7 ? std::string("more than 6") : std::to_string(n)));
    }
    if (pwn && n != 6) throw Error(where(), "a .pwn line needs 6 numbers (point and normal)");
    if (values_per_line == 0) values_per_line = n;
    if (n != values_per_line) {
      throw Error(where(),
                  "has " + std::to_string(n) + " numbers but earlier lines have " + std::to_string(values_per_line) +
                      " (mixed lines with and without normals)");
    }
    float v[6];
    for (int k = 0; k < n; ++k) {
      if (!io::ParseNumber(token[k], &v[k])) {
        throw Error(where(), "malformed number " + io::Quote(token[k]));
      }
      if (!std::isfinite(v[k])) {
        throw Error(where(), "value " + io::Quote(token[k]) + " is not finite");
      }
    }
    cloud.positions.emplace_back(v[0], v[1], v[2]);
    if (n == 6) cloud.normals.emplace_back(v[3], v[4], v[5]);
  }
  if (declared_count >= 0 && static_cast<size_t>(declared_count) != cloud.positions.size()) {
    throw Error({path, 1, "header"},
                "declares " + std::to_string(declared_count) + " points but the file has " +
                    std::to_string(cloud.positions.size()) + " (truncated?)");
  }
  cloud.Validate(path);
  return cloud;
}

void WriteXyzPointCloud(const PointCloud& cloud, const std::string& path) {
  cloud.Validate(path);
  if (IsPwn(path) && !cloud.HasNormals()) {
    throw Error({path}, "a .pwn file needs normals and the point cloud has none (write .xyz instead)");
  }
  AtomicOutputFile out(path);
  io::ChunkedWriter w(out.stream());
  for (size_t i = 0; i < cloud.NumPoints(); ++i) {
    const Vec3f& p = cloud.positions[i];
    w.Put(p.x()).Put(' ').Put(p.y()).Put(' ').Put(p.z());
    if (cloud.HasNormals()) {
      const Vec3f& n = cloud.normals[i];
      w.Put(' ').Put(n.x()).Put(' ').Put(n.y()).Put(' ').Put(n.z());
    }
    w.EndLine();
  }
  w.Flush();
  out.Commit();
}

}  // namespace meshloc::mesh
