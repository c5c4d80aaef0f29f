// Analytic test meshes for librender's tests.
#pragma once

#include <cmath>
#include <numbers>

#include "libmesh/camera.h"
#include "libmesh/mesh.h"
#include "libmesh/rigid3.h"

namespace meshloc::render::test_scenes {

// An n x n grid of quads (2 triangles each) spanning [x0, x1] x [y0, y1] at
// height z, counter-clockwise seen from +z (normal +z).
inline mesh::Mesh MakeGrid(float x0, float x1, float y0, float y1, float z, int n = 1) {
  mesh::Mesh m;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      m.positions.emplace_back(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * j / n, z);
    }
  }
  auto id = [n](int i, int j) { return static_cast<uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      m.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return m;
}

// Appends `b` to `a` (vertex indices of b shifted).
inline void Append(const mesh::Mesh& b, mesh::Mesh* a) {
  const auto offset = static_cast<uint32_t>(a->positions.size());
  a->positions.insert(a->positions.end(), b.positions.begin(), b.positions.end());
  a->colors.insert(a->colors.end(), b.colors.begin(), b.colors.end());
  a->normals.insert(a->normals.end(), b.normals.begin(), b.normals.end());
  for (auto f : b.faces) a->faces.push_back({f[0] + offset, f[1] + offset, f[2] + offset});
}

// A UV sphere (vertices on the exact sphere), outward normals, poles on the
// x axis: rays of a camera looking along z then meet edges and vertices only
// at generic points (a ray through a pole, where many thin triangles meet,
// can slip between them unless the scene is built robust).
inline mesh::Mesh MakeSphere(const mesh::Vec3f& center, float radius, int n_lat, int n_lon) {
  mesh::Mesh m;
  const double pi = std::numbers::pi;
  for (int i = 0; i <= n_lat; ++i) {
    const double theta = pi * i / n_lat;
    for (int j = 0; j < n_lon; ++j) {
      const double phi = 2 * pi * j / n_lon;
      const mesh::Vec3f dir(static_cast<float>(std::cos(theta)),
                            static_cast<float>(std::sin(theta) * std::cos(phi)),
                            static_cast<float>(std::sin(theta) * std::sin(phi)));
      m.positions.push_back(center + radius * dir);
      m.normals.push_back(dir);
    }
  }
  auto id = [n_lon](int i, int j) { return static_cast<uint32_t>(i * n_lon + (j % n_lon)); };
  for (int i = 0; i < n_lat; ++i) {
    for (int j = 0; j < n_lon; ++j) {
      m.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return m;
}

// A PINHOLE camera with focal length f and the principal point at the centre.
inline Camera MakePinhole(int width, int height, double f) {
  return Camera::Create(CameraModelId::kPinhole, width, height, {f, f, width / 2.0, height / 2.0});
}

// The pose of a camera at `center` looking down world +z (identity rotation).
inline Rigid3 LookingDownZ(const Eigen::Vector3d& center) {
  return PoseFromCenter(Eigen::Quaterniond::Identity(), center);
}

}  // namespace meshloc::render::test_scenes
