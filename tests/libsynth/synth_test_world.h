// A small hand-built textured scene for libsynth's unit tests: a courtyard
// of four walls around a paved square with a pillar in the middle, and the
// helpers to build it (boxes and quads with planar wedge UVs).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "libmesh/image_io.h"
#include "libmesh/mesh.h"
#include "libsynth/synth_dataset.h"
#include "libsynth/synth_random.h"

namespace meshloc::synth::test_world {

// Appends an n x n grid of quads spanning origin + [0, 1] e1 + [0, 1] e2,
// counter-clockwise seen from e1 x e2 (the outside), with flat normals and
// UVs of `texels_per_m` world metres per texture repeat.
inline void AddQuad(const mesh::Vec3f& origin,
                    const mesh::Vec3f& e1,
                    const mesh::Vec3f& e2,
                    int n,
                    float metres_per_repeat,
                    mesh::Mesh* m) {
  const mesh::Vec3f normal = e1.cross(e2).normalized();
  const auto base = static_cast<uint32_t>(m->positions.size());
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      m->positions.push_back(origin + e1 * (float(i) / n) + e2 * (float(j) / n));
      m->normals.push_back(normal);
      m->colors.push_back({128, 128, 128});
    }
  }
  const float len1 = e1.norm() / metres_per_repeat, len2 = e2.norm() / metres_per_repeat;
  auto id = [&](int i, int j) { return base + static_cast<uint32_t>(j * (n + 1) + i); };
  auto uv = [&](int i, int j) { return mesh::Vec2f(len1 * i / n, len2 * j / n); };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      m->faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m->wedge_uvs.insert(m->wedge_uvs.end(), {uv(i, j), uv(i + 1, j), uv(i + 1, j + 1)});
      m->faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
      m->wedge_uvs.insert(m->wedge_uvs.end(), {uv(i, j), uv(i + 1, j + 1), uv(i, j + 1)});
    }
  }
}

// An axis-aligned box [lo, hi] with outward faces.
inline void AddBox(const mesh::Vec3f& lo, const mesh::Vec3f& hi, int n, float metres_per_repeat, mesh::Mesh* m) {
  const mesh::Vec3f d = hi - lo;
  const mesh::Vec3f ex(d.x(), 0, 0), ey(0, d.y(), 0), ez(0, 0, d.z());
  AddQuad(lo, ey, ex, n, metres_per_repeat, m);       // bottom (-z)
  AddQuad(lo + ez, ex, ey, n, metres_per_repeat, m);  // top (+z)
  AddQuad(lo, ex, ez, n, metres_per_repeat, m);       // -y
  AddQuad(lo + ey, ez, ex, n, metres_per_repeat, m);  // +y
  AddQuad(lo, ez, ey, n, metres_per_repeat, m);       // -x
  AddQuad(lo + ex, ey, ez, n, metres_per_repeat, m);  // +x
}

// A texture with detail at several scales (value noise of hashed lattice
// points), or one flat gray when `flat` is set.
inline mesh::ImageU8 MakeTexture(int size, bool flat, uint64_t seed = 7) {
  mesh::ImageU8 image(size, size, 3, 128);
  if (flat) return image;
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      float v = 0.0f;
      for (int octave = 0; octave < 4; ++octave) {
        const int cell = 32 >> octave;
        const uint64_t h =
            HashCounter(seed, RandomPurpose::kExposure, uint64_t(x / cell), uint64_t(y / cell) + 1000 * octave);
        v += static_cast<float>(h & 0xFF) / 255.0f / float(1 << octave);
      }
      const float g = std::clamp(60.0f + 100.0f * v, 0.0f, 255.0f);
      image.at(x, y, 0) = static_cast<uint8_t>(g);
      image.at(x, y, 1) = static_cast<uint8_t>(g * 0.9f);
      image.at(x, y, 2) = static_cast<uint8_t>(g * 0.8f);
    }
  }
  return image;
}

// The courtyard: ground [-20, 20]^2 at z = 0, walls of height 8 m whose
// inner faces are at x, y = +-12, a 1 x 1 x 4 m pillar at the centre, four
// lamps at 4 m height near the walls. Cameras stand in [-9, 9]^2.
struct Courtyard {
  mesh::Mesh mesh;
  std::vector<mesh::ImageU8> textures;
  std::vector<Eigen::Vector3f> lamps{{-10, 0, 4}, {10, 0, 4}, {0, -10, 4}, {0, 10, 4}};

  explicit Courtyard(bool flat_texture = false) {
    AddQuad({-20, -20, 0}, {40, 0, 0}, {0, 40, 0}, 20, 2.0f, &mesh);
    AddBox({-13, -13, 0}, {-12, 13, 8}, 8, 2.0f, &mesh);
    AddBox({12, -13, 0}, {13, 13, 8}, 8, 2.0f, &mesh);
    AddBox({-12, -13, 0}, {12, -12, 8}, 8, 2.0f, &mesh);
    AddBox({-12, 12, 0}, {12, 13, 8}, 8, 2.0f, &mesh);
    AddBox({-0.5f, -0.5f, 0}, {0.5f, 0.5f, 4}, 2, 2.0f, &mesh);
    mesh.textures.push_back({"textures/0.png"});
    textures.push_back(MakeTexture(256, flat_texture));
  }

  SynthWorld World() const {
    SynthWorld world;
    world.mesh = &mesh;
    world.textures = &textures;
    world.lamp_positions = lamps;
    world.area.open_area = Eigen::AlignedBox2f(Eigen::Vector2f(-9, -9), Eigen::Vector2f(9, 9));
    world.area.is_walkable = [](float x, float y, float clearance) {
      return std::abs(x) <= 9 && std::abs(y) <= 9 && std::max(std::abs(x), std::abs(y)) >= 0.5f + clearance;
    };
    world.stats = Json{{"faces", mesh.NumFaces()}};
    return world;
  }
};

// Small, fast options for the courtyard.
inline SynthDatasetOptions SmallOptions() {
  SynthDatasetOptions o = SynthDatasetOptions::Preset("tiny");
  o.cameras.num_db = 10;
  o.cameras.num_queries = 4;
  o.cameras.min_view_depth_m = 2.0;
  return o;
}

}  // namespace meshloc::synth::test_world
