#include "libmesh/point_cloud.h"

#include <bit>
#include <cstring>
#include <fstream>
#include <sstream>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"

namespace meshloc::mesh {

const std::vector<float>* PointCloud::FindScalar(const std::string& name) const {
  for (const auto& s : scalars) {
    if (s.name == name) return &s.values;
  }
  return nullptr;
}

std::vector<float>& PointCloud::AddScalar(const std::string& name, float fill) {
  for (auto& s : scalars) {
    if (s.name == name) return s.values;
  }
  scalars.push_back({name, std::vector<float>(positions.size(), fill)});
  return scalars.back().values;
}

void PointCloud::Validate(const std::string& source) const {
  const size_t n = positions.size();
  for (size_t i = 0; i < n; ++i) {
    if (!positions[i].allFinite()) throw Error({source, -1, "point " + std::to_string(i)}, "position is not finite");
  }
  if (!normals.empty()) {
    if (normals.size() != n) {
      throw Error({source, -1, "normals"},
                  "has " + std::to_string(normals.size()) + " entries, expected " + std::to_string(n));
    }
    for (size_t i = 0; i < n; ++i) {
      if (!normals[i].allFinite()) throw Error({source, -1, "point " + std::to_string(i)}, "normal is not finite");
    }
  }
  if (!colors.empty() && colors.size() != n) {
    throw Error({source, -1, "colors"},
                "has " + std::to_string(colors.size()) + " entries, expected " + std::to_string(n));
  }
  for (const auto& s : scalars) {
    if (s.values.size() != n) {
      throw Error({source, -1, "scalar '" + s.name + "'"},
                  "has " + std::to_string(s.values.size()) + " values, expected " + std::to_string(n));
    }
  }
  if (!visibility_offsets.empty()) {
    if (visibility_offsets.size() != n + 1 || visibility_offsets.front() != 0 ||
        visibility_offsets.back() != visible_images.size()) {
      throw Error({source, -1, "visibility"}, "offsets do not describe " + std::to_string(n) + " rows");
    }
    for (size_t i = 0; i < n; ++i) {
      if (visibility_offsets[i + 1] < visibility_offsets[i]) {
        throw Error({source, -1, "visibility of point " + std::to_string(i)}, "offsets decrease");
      }
    }
  }
}

std::string PointCloud::ToString() const {
  std::ostringstream out;
  out << "PointCloud(points=" << NumPoints() << ", normals=" << (HasNormals() ? "yes" : "no")
      << ", colors=" << (HasColors() ? "yes" : "no") << ", visibility=" << (HasVisibility() ? "yes" : "no");
  for (const auto& s : scalars) out << ", " << s.name;
  out << ")";
  return out.str();
}

// The .vis layout is little-endian; this machine family (x86-64, aarch64) is
// too, which the static_assert below pins down.
static_assert(std::endian::native == std::endian::little, "fused.ply.vis I/O assumes a little-endian host");

void ReadVisibility(const std::string& path, int64_t num_points_expected, PointCloud* cloud) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error({path}, "cannot open visibility file");
  in.seekg(0, std::ios::end);
  const uint64_t file_size = static_cast<uint64_t>(in.tellg());
  in.seekg(0);
  uint64_t num_points = 0;
  if (!in.read(reinterpret_cast<char*>(&num_points), sizeof(num_points))) {
    throw Error({path, -1, "header"}, "file is truncated (no point count)");
  }
  if (num_points_expected >= 0 && num_points != static_cast<uint64_t>(num_points_expected)) {
    throw Error(
        {path, -1, "header"},
        "lists " + std::to_string(num_points) + " points, the point cloud has " + std::to_string(num_points_expected));
  }
  // Every point needs at least its 4-byte count: reject absurd counts before
  // allocating.
  if (num_points > (file_size - sizeof(uint64_t)) / sizeof(uint32_t)) {
    throw Error({path, -1, "header"}, "point count " + std::to_string(num_points) + " exceeds the file size");
  }
  std::vector<uint64_t> offsets;
  offsets.reserve(num_points + 1);
  offsets.push_back(0);
  std::vector<uint32_t> images;
  for (uint64_t i = 0; i < num_points; ++i) {
    uint32_t count = 0;
    if (!in.read(reinterpret_cast<char*>(&count), sizeof(count))) {
      throw Error({path, -1, "point " + std::to_string(i)}, "file is truncated");
    }
    const size_t old = images.size();
    images.resize(old + count);
    if (count > 0 && !in.read(reinterpret_cast<char*>(images.data() + old), count * sizeof(uint32_t))) {
      throw Error({path, -1, "point " + std::to_string(i)}, "file is truncated in the image list");
    }
    offsets.push_back(images.size());
  }
  if (in.peek() != std::char_traits<char>::eof()) throw Error({path}, "trailing bytes after the last point");
  cloud->visibility_offsets = std::move(offsets);
  cloud->visible_images = std::move(images);
}

void WriteVisibility(const PointCloud& cloud, const std::string& path) {
  if (!cloud.HasVisibility()) throw Error({path}, "point cloud has no visibility to write");
  cloud.Validate(path);
  AtomicOutputFile out(path);
  auto& s = out.stream();
  const uint64_t n = cloud.NumPoints();
  s.write(reinterpret_cast<const char*>(&n), sizeof(n));
  for (uint64_t i = 0; i < n; ++i) {
    const uint64_t begin = cloud.visibility_offsets[i];
    const uint32_t count = static_cast<uint32_t>(cloud.visibility_offsets[i + 1] - begin);
    s.write(reinterpret_cast<const char*>(&count), sizeof(count));
    s.write(reinterpret_cast<const char*>(cloud.visible_images.data() + begin), count * sizeof(uint32_t));
  }
  out.Commit();
}

}  // namespace meshloc::mesh
