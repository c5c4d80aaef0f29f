#include "libsynth/city_scene.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <sstream>
#include <system_error>

#include "libmesh/error.h"
#include "libmesh/ply_io.h"
#include "librender/texture.h"
#include "libsynth/building.h"
#include "libsynth/mesh_builder.h"
#include "libsynth/procedural_texture.h"

namespace meshloc::synth {
namespace {

using Eigen::Vector2f;
using Eigen::Vector3f;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void CheckRange(double value, double lo, double hi, const std::string& field) {
  if (!(value >= lo && value <= hi)) {
    std::ostringstream message;
    message << "must be in [" << lo << ", " << hi << "], got " << value;
    throw Error({"", -1, "CitySceneOptions." + field}, message.str());
  }
}

Material MakeMaterial(MaterialKind kind, const Rgb& a, const Rgb& b, float scale, float weathering, uint64_t seed) {
  Material m;
  m.kind = kind;
  m.color_a = a;
  m.color_b = b;
  m.scale = scale;
  m.weathering = weathering;
  m.seed = seed;
  return m;
}

// The paving of the square and the streets around it, in world x, y
// (metres): granite setts, bands of large flagstones on a grid, a ring of
// slabs around the fountain, manhole covers, and bigger darker setts
// outside the open area.
class GroundPainter : public SurfacePainter {
 public:
  GroundPainter(uint64_t seed, const Eigen::AlignedBox2f& open_area, const Vector2f& fountain, float fountain_r)
      : open_(open_area), fountain_(fountain), fountain_r_(fountain_r) {
    SceneRng rng(seed, 7);
    setts_ = MakeMaterial(
        MaterialKind::kPaving, Rgb(0.55f, 0.54f, 0.52f), Rgb(0.42f, 0.38f, 0.32f), 1.0f, 0.7f, Mix64(seed + 1));
    street_ = MakeMaterial(
        MaterialKind::kPaving, Rgb(0.40f, 0.40f, 0.41f), Rgb(0.25f, 0.24f, 0.22f), 1.7f, 0.8f, Mix64(seed + 2));
    slabs_ = MakeMaterial(
        MaterialKind::kAshlar, Rgb(0.72f, 0.68f, 0.60f), Rgb(0.4f, 0.38f, 0.34f), 1.2f, 0.6f, Mix64(seed + 3));
    cover_ = MakeMaterial(
        MaterialKind::kMetal, Rgb(0.25f, 0.25f, 0.26f), Rgb(0.45f, 0.28f, 0.15f), 1.0f, 0.7f, Mix64(seed + 4));
    spacing_ = rng.Uniform(9.0f, 13.0f);
    band_offset_ = Vector2f(rng.Uniform(0.0f, spacing_), rng.Uniform(0.0f, spacing_));
    const int covers = rng.Int(4, 8);
    for (int i = 0; i < covers; ++i) {
      covers_.emplace_back(rng.Uniform(open_.min().x(), open_.max().x()),
                           rng.Uniform(open_.min().y(), open_.max().y()));
    }
  }

  Rgb Paint(float x, float y) const override {
    if (x < open_.min().x() - 0.5f || x > open_.max().x() + 0.5f || y < open_.min().y() - 0.5f ||
        y > open_.max().y() + 0.5f) {
      return street_.Eval(x, y);
    }
    for (const Vector2f& c : covers_) {
      const float r = (Vector2f(x, y) - c).norm();
      if (r < 0.36f) {
        Rgb m = cover_.Eval(x, y);
        if (r > 0.32f || std::fmod(r, 0.06f) < 0.012f) m *= 0.6f;
        return m;
      }
    }
    const Vector2f d = Vector2f(x, y) - fountain_;
    const float r = d.norm();
    if (r > fountain_r_ + 0.1f && r < fountain_r_ + 1.7f) {
      const float arc = std::atan2(d.y(), d.x()) * (fountain_r_ + 0.9f);
      return slabs_.Eval(arc, r);
    }
    const float bx = std::fmod(std::abs(x - band_offset_.x()), spacing_);
    const float by = std::fmod(std::abs(y - band_offset_.y()), spacing_);
    if (bx < 0.7f) return slabs_.Eval(y, x);
    if (by < 0.7f) return slabs_.Eval(x, y);
    return setts_.Eval(x, y);
  }

 private:
  Eigen::AlignedBox2f open_;
  Vector2f fountain_;
  float fountain_r_;
  Material setts_, street_, slabs_, cover_;
  float spacing_ = 10.0f;
  Vector2f band_offset_ = Vector2f::Zero();
  std::vector<Vector2f> covers_;
};

// Places props on the open square away from each other.
class PropPlacer {
 public:
  PropPlacer(const Eigen::AlignedBox2f& open_area, std::vector<Obstacle2D>* obstacles)
      : open_(open_area), obstacles_(obstacles) {}

  // True when a footprint of radius `r` at p fits with `gap_m` to the others.
  bool Free(const Vector2f& p, float r, float gap_m) const {
    const Eigen::AlignedBox2f inner(open_.min() + Vector2f::Constant(r + 0.5f),
                                    open_.max() - Vector2f::Constant(r + 0.5f));
    if (!inner.contains(p)) return false;
    for (const Obstacle2D& o : *obstacles_) {
      if (o.Distance(p.x(), p.y()) < r + gap_m) return false;
    }
    return true;
  }

 private:
  Eigen::AlignedBox2f open_;
  std::vector<Obstacle2D>* obstacles_;
};

Obstacle2D Disc(const Vector2f& c, float r) {
  Obstacle2D o;
  o.center = c;
  o.radius = r;
  return o;
}

Obstacle2D Rect(const Vector2f& c, const Vector2f& half, float angle) {
  Obstacle2D o;
  o.center = c;
  o.half_extents = half;
  o.angle_rad = angle;
  return o;
}

// Horizontal frame at p (z = ground) rotated by `angle` about +z.
Frame GroundFrame(const Vector2f& p, float angle) {
  Frame f;
  f.origin = Vector3f(p.x(), p.y(), 0.0f);
  f.x = Vector3f(std::cos(angle), std::sin(angle), 0.0f);
  f.y = Vector3f(-std::sin(angle), std::cos(angle), 0.0f);
  f.z = Vector3f::UnitZ();
  return f;
}

int RingSegments(float radius, float tessellation_m) {
  return std::clamp(static_cast<int>(std::ceil(2.0f * std::numbers::pi_v<float> * radius / tessellation_m)), 12, 256);
}

struct PropMaterials {
  std::shared_ptr<MaterialPainter> stone, water, bark, leaves, metal, wood;
};

void AddFountain(const Vector2f& c, float R, int texture, float texel, PropMaterials& m, MeshBuilder* b) {
  const float tess = b->tessellation_m();
  const Vector3f base(c.x(), c.y(), 0.0f);
  const int segs = RingSegments(R, tess);
  b->AddCylinder(base, R, R, 0.55f, segs, false, texture, texel, m.stone, Vector2f(0, 0));
  b->AddCylinder(base + Vector3f(0, 0, 0.4f),
                 R - 0.3f,
                 R - 0.3f,
                 0.15f,
                 segs,
                 false,
                 texture,
                 texel,
                 m.stone,
                 Vector2f(0, 10),
                 true);
  b->AddAnnulus(base + Vector3f(0, 0, 0.55f), R - 0.3f, R, segs, texture, texel, m.stone, Vector2f(50, 0));
  b->AddCylinder(base, R - 0.3f, R - 0.3f, 0.4f, segs, true, texture, texel, m.water, Vector2f(0, 0));
  const int small = RingSegments(1.3f, tess);
  b->AddCylinder(base, 0.45f, 0.4f, 1.6f, small, false, texture, texel, m.stone, Vector2f(80, 0));
  b->AddCylinder(base + Vector3f(0, 0, 1.6f), 0.3f, 1.3f, 0.4f, small, true, texture, texel, m.stone, Vector2f(90, 0));
  b->AddCylinder(
      base + Vector3f(0, 0, 2.0f), 0.15f, 0.12f, 0.8f, small, false, texture, texel, m.stone, Vector2f(100, 0));
  b->AddEllipsoid(
      base + Vector3f(0, 0, 3.0f), Vector3f(0.3f, 0.3f, 0.35f), 0.1f, 77, texture, texel, m.stone, Vector2f(110, 0));
}

}  // namespace

void CitySceneOptions::Check() const {
  CheckRange(square_size_m, 40.0, 400.0, "square_size_m");
  CheckRange(num_buildings, 8, 16, "num_buildings");
  CheckRange(texel_size_m, 0.005, 0.5, "texel_size_m");
  CheckRange(tessellation_m, 0.05, 5.0, "tessellation_m");
  CheckRange(num_threads, 0, 1024, "num_threads");
}

Json CitySceneOptions::ToJson() const {
  return Json{{"random_seed", random_seed},
              {"square_size_m", square_size_m},
              {"num_buildings", num_buildings},
              {"texel_size_m", texel_size_m},
              {"tessellation_m", tessellation_m},
              {"num_threads", num_threads}};
}

CitySceneOptions CitySceneOptions::Preset(const std::string& name) {
  CitySceneOptions o;
  if (name == "default") return o;
  if (name == "tiny") {
    o.square_size_m = 60.0;
    o.num_buildings = 8;
    o.texel_size_m = 0.1;
    o.tessellation_m = 1.0;
    return o;
  }
  throw Error({"", -1, "preset '" + name + "'"}, "unknown city scene preset (known: tiny, default)");
}

float Obstacle2D::Distance(float x, float y) const {
  const Vector2f d = Vector2f(x, y) - center;
  if (radius > 0.0f) return std::max(0.0f, d.norm() - radius);
  const float c = std::cos(angle_rad), s = std::sin(angle_rad);
  const Vector2f local(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
  const Vector2f q = local.cwiseAbs() - half_extents;
  return q.cwiseMax(Vector2f::Zero()).norm();
}

bool CityScene::IsWalkable(float x, float y, float clearance_m) const {
  if (!open_area.contains(Vector2f(x, y))) return false;
  for (const Obstacle2D& o : obstacles) {
    if (o.Distance(x, y) <= clearance_m) return false;
  }
  return true;
}

Json CityScene::StatsJson() const {
  uint64_t texels = 0;
  for (const mesh::ImageU8& image : texture_images) texels += static_cast<uint64_t>(image.width) * image.height;
  return Json{{"vertices", mesh.NumVertices()},
              {"faces", mesh.NumFaces()},
              {"buildings", num_buildings},
              {"props", num_props},
              {"lamps", lamp_positions.size()},
              {"textures", texture_images.size()},
              {"texels", texels},
              {"geometry_seconds", geometry_seconds},
              {"texture_seconds", texture_seconds},
              {"color_seconds", color_seconds},
              {"options", options_json}};
}

CityScene BuildCityScene(const CitySceneOptions& options) {
  options.Check();
  const auto t0 = Clock::now();
  CityScene scene;
  scene.options_json = options.ToJson();
  const uint64_t seed = options.random_seed;
  const float S = static_cast<float>(options.square_size_m);
  const float texel = static_cast<float>(options.texel_size_m);
  SceneRng rng(seed, 1);

  // Layout: the buildings line the four sides of the square, their fronts
  // (facade 0) facing the centre, leaving streets at the corners and some
  // gaps between them.
  const float max_depth = std::min(14.0f, 0.16f * S);
  const float front = 0.5f * S - max_depth;  // distance of the front line from the centre
  const float corner = max_depth + 4.0f;
  scene.open_area = Eigen::AlignedBox2f(Vector2f::Constant(-front + 1.0f), Vector2f::Constant(front - 1.0f));
  std::vector<int> per_side(4, options.num_buildings / 4);
  for (int i = 0; i < options.num_buildings % 4; ++i) {
    int side = rng.Int(0, 3);
    while (per_side[side] > options.num_buildings / 4) side = (side + 1) % 4;
    ++per_side[side];
  }
  std::vector<BuildingSpec> buildings;
  for (int side = 0; side < 4; ++side) {
    const float angle = -0.5f * std::numbers::pi_v<float> + 0.5f * std::numbers::pi_v<float> * static_cast<float>(side);
    const Vector3f outward(std::cos(angle), std::sin(angle), 0.0f);
    const Vector3f along = outward.cross(Vector3f::UnitZ());
    const int n = per_side[side];
    const float available = S - 2.0f * corner;
    std::vector<float> gaps(n + 1, 0.0f), weights(n);
    float gap_sum = 0.0f, weight_sum = 0.0f;
    for (int i = 1; i < n; ++i) {
      if (rng.Bernoulli(0.35f)) gaps[i] = rng.Uniform(3.5f, 6.0f);
      gap_sum += gaps[i];
    }
    for (int i = 0; i < n; ++i) weight_sum += (weights[i] = rng.Uniform(0.75f, 1.25f));
    float a = -0.5f * available;
    for (int i = 0; i < n; ++i) {
      a += gaps[i];
      const float width = weights[i] / weight_sum * (available - gap_sum);
      const float depth = rng.Uniform(0.65f, 1.0f) * max_depth;
      const float setback = rng.Uniform(0.0f, 1.5f);
      Frame frame;
      frame.origin = outward * (front + setback) + along * a;
      frame.x = along;
      frame.y = outward;
      frame.z = Vector3f::UnitZ();
      const uint64_t stream = 1000 + static_cast<uint64_t>(buildings.size());
      buildings.push_back(RandomBuilding(seed, stream, frame, width, depth));
      const Vector3f c = frame(0.5f * width, 0.5f * depth, 0.0f);
      scene.obstacles.push_back(
          Rect(Vector2f(c.x(), c.y()), Vector2f(0.5f * width, 0.5f * depth), std::atan2(along.y(), along.x())));
      a += width;
    }
  }
  scene.num_buildings = static_cast<int>(buildings.size());

  TextureAtlas atlas;
  MeshBuilder builder(&atlas, static_cast<float>(options.tessellation_m));
  for (size_t i = 0; i < buildings.size(); ++i) {
    const int texture = atlas.AddTexture();
    EmitBuilding(buildings[i], texture, texel, &builder);
  }

  // Props on the square.
  const Vector2f open_size = scene.open_area.sizes();
  const Vector2f fountain(rng.Uniform(-0.08f, 0.08f) * open_size.x(), rng.Uniform(-0.08f, 0.08f) * open_size.y());
  const float fountain_r = std::min(rng.Uniform(3.0f, 4.5f), 0.12f * open_size.minCoeff());
  const int ground_texture = atlas.AddTexture();
  const int props_texture = atlas.AddTexture();
  PropMaterials pm;
  pm.stone = std::make_shared<MaterialPainter>(MakeMaterial(
      MaterialKind::kStone, Rgb(0.82f, 0.79f, 0.72f), Rgb(0.6f, 0.58f, 0.55f), 1.0f, 0.5f, Mix64(seed + 11)));
  pm.water = std::make_shared<MaterialPainter>(
      MakeMaterial(MaterialKind::kWater, Rgb(0.22f, 0.38f, 0.42f), Rgb::Zero(), 1.0f, 0.0f, Mix64(seed + 12)));
  pm.bark = std::make_shared<MaterialPainter>(MakeMaterial(
      MaterialKind::kBark, Rgb(0.36f, 0.28f, 0.2f), Rgb(0.16f, 0.12f, 0.09f), 1.0f, 0.0f, Mix64(seed + 13)));
  pm.leaves = std::make_shared<MaterialPainter>(MakeMaterial(
      MaterialKind::kLeaves, Rgb(0.42f, 0.58f, 0.22f), Rgb(0.12f, 0.25f, 0.08f), 1.0f, 0.0f, Mix64(seed + 14)));
  pm.metal = std::make_shared<MaterialPainter>(MakeMaterial(
      MaterialKind::kMetal, Rgb(0.16f, 0.2f, 0.18f), Rgb(0.42f, 0.26f, 0.14f), 1.0f, 0.4f, Mix64(seed + 15)));
  pm.wood = std::make_shared<MaterialPainter>(MakeMaterial(
      MaterialKind::kWood, Rgb(0.52f, 0.36f, 0.22f), Rgb(0.2f, 0.14f, 0.1f), 1.0f, 0.5f, Mix64(seed + 16)));
  AddFountain(fountain, fountain_r, props_texture, texel, pm, &builder);
  scene.obstacles.push_back(Disc(fountain, fountain_r));
  PropPlacer placer(scene.open_area, &scene.obstacles);
  float material_x = 200.0f;  // distinct surface coordinates per prop
  auto next_material = [&]() { return Vector2f(material_x += 40.0f, 0.0f); };
  const float tess = static_cast<float>(options.tessellation_m);

  auto try_place = [&](float r, float gap, Vector2f* p, const std::function<Vector2f()>& sample) {
    for (int attempt = 0; attempt < 200; ++attempt) {
      *p = sample();
      if (placer.Free(*p, r, gap)) return true;
    }
    return false;
  };
  auto uniform_in_open = [&]() {
    return Vector2f(rng.Uniform(scene.open_area.min().x(), scene.open_area.max().x()),
                    rng.Uniform(scene.open_area.min().y(), scene.open_area.max().y()));
  };
  // Street lamps around the edge of the open area.
  const int lamps = rng.Int(8, 12);
  for (int i = 0; i < lamps; ++i) {
    Vector2f p;
    const bool placed = try_place(0.2f, 2.0f, &p, [&]() {
      const float t = (static_cast<float>(i) + rng.Uniform(0.0f, 0.6f)) / static_cast<float>(lamps);
      const float perimeter = 4.0f * t;
      const int side = std::min(3, static_cast<int>(perimeter));
      const float u = perimeter - static_cast<float>(side);
      const Vector2f lo = scene.open_area.min() + Vector2f::Constant(1.5f);
      const Vector2f hi = scene.open_area.max() - Vector2f::Constant(1.5f);
      const float x = lo.x() + (hi.x() - lo.x()) * u, y = lo.y() + (hi.y() - lo.y()) * u;
      switch (side) {
        case 0:
          return Vector2f(x, lo.y());
        case 1:
          return Vector2f(hi.x(), y);
        case 2:
          return Vector2f(hi.x() - (x - lo.x()), hi.y());
        default:
          return Vector2f(lo.x(), hi.y() - (y - lo.y()));
      }
    });
    if (!placed) continue;
    const Vector3f base(p.x(), p.y(), 0.0f);
    builder.AddCylinder(base, 0.1f, 0.06f, 3.8f, 12, false, props_texture, texel, pm.metal, next_material());
    builder.AddBox(GroundFrame(p, 0.0f),
                   Vector3f(-0.17f, -0.17f, 3.8f),
                   Vector3f(0.17f, 0.17f, 4.25f),
                   0x3Fu,
                   props_texture,
                   texel,
                   pm.metal,
                   next_material());
    scene.lamp_positions.emplace_back(p.x(), p.y(), 4.0f);
    scene.obstacles.push_back(Disc(p, 0.2f));
    ++scene.num_props;
  }
  // Trees, mostly in rows a few metres inside the edge.
  const int trees = rng.Int(6, 12);
  for (int i = 0; i < trees; ++i) {
    const float crown_r = rng.Uniform(1.6f, 2.6f);
    Vector2f p;
    if (!try_place(0.5f * crown_r, 1.5f, &p, uniform_in_open)) continue;
    const float trunk_r = rng.Uniform(0.2f, 0.3f);
    const float trunk_h = rng.Uniform(2.6f, 3.4f);
    const float crown_z = rng.Uniform(1.5f, 2.3f);
    const Vector3f base(p.x(), p.y(), 0.0f);
    builder.AddCylinder(base,
                        trunk_r,
                        0.7f * trunk_r,
                        trunk_h + 0.8f * crown_z,
                        RingSegments(trunk_r, 0.15f),
                        false,
                        props_texture,
                        texel,
                        pm.bark,
                        next_material());
    builder.AddEllipsoid(base + Vector3f(0, 0, trunk_h + 0.9f * crown_z),
                         Vector3f(crown_r, crown_r * rng.Uniform(0.85f, 1.15f), crown_z),
                         0.18f,
                         Hash(seed, i, 31),
                         props_texture,
                         2.0f * texel,  // leaves are noise at any scale
                         pm.leaves,
                         next_material());
    scene.obstacles.push_back(Disc(p, std::max(trunk_r + 0.3f, 0.5f * crown_r)));
    ++scene.num_props;
  }
  // Monument columns.
  const int columns = rng.Int(2, 3);
  for (int i = 0; i < columns; ++i) {
    Vector2f p;
    if (!try_place(0.8f, 3.0f, &p, uniform_in_open)) continue;
    const float height = rng.Uniform(4.0f, 6.0f);
    const Frame f = GroundFrame(p, rng.Uniform(0.0f, 1.5f));
    builder.AddBox(f,
                   Vector3f(-0.65f, -0.65f, 0.0f),
                   Vector3f(0.65f, 0.65f, 0.9f),
                   0x3Fu,
                   props_texture,
                   texel,
                   pm.stone,
                   next_material());
    builder.AddCylinder(Vector3f(p.x(), p.y(), 0.9f),
                        0.4f,
                        0.34f,
                        height,
                        RingSegments(0.4f, std::min(tess, 0.2f)),
                        false,
                        props_texture,
                        texel,
                        pm.stone,
                        next_material());
    builder.AddBox(f,
                   Vector3f(-0.55f, -0.55f, 0.9f + height),
                   Vector3f(0.55f, 0.55f, 1.35f + height),
                   0x3Fu,
                   props_texture,
                   texel,
                   pm.stone,
                   next_material());
    builder.AddEllipsoid(Vector3f(p.x(), p.y(), 2.0f + height),
                         Vector3f(0.35f, 0.35f, 0.7f),
                         0.25f,
                         Hash(seed, i, 37),
                         props_texture,
                         texel,
                         pm.metal,
                         next_material());
    scene.obstacles.push_back(Disc(p, 0.95f));
    ++scene.num_props;
  }
  // Benches, facing the fountain.
  const int benches = rng.Int(6, 10);
  for (int i = 0; i < benches; ++i) {
    Vector2f p;
    if (!try_place(1.0f, 1.0f, &p, uniform_in_open)) continue;
    const Vector2f to_fountain = fountain - p;
    const float angle = std::atan2(to_fountain.y(), to_fountain.x()) - 0.5f * std::numbers::pi_v<float>;
    const Frame f = GroundFrame(p, angle);
    // The frame's +y points at the fountain: seat, backrest at -y, two legs.
    builder.AddBox(f,
                   Vector3f(-0.9f, -0.22f, 0.42f),
                   Vector3f(0.9f, 0.22f, 0.49f),
                   0x3Fu,
                   props_texture,
                   texel,
                   pm.wood,
                   next_material());
    builder.AddBox(f,
                   Vector3f(-0.9f, -0.3f, 0.55f),
                   Vector3f(0.9f, -0.24f, 0.98f),
                   0x3Fu,
                   props_texture,
                   texel,
                   pm.wood,
                   next_material());
    for (float x : {-0.75f, 0.67f}) {
      builder.AddBox(f,
                     Vector3f(x, -0.3f, 0.0f),
                     Vector3f(x + 0.08f, 0.22f, 0.42f),
                     0x2Fu,
                     props_texture,
                     texel,
                     pm.metal,
                     next_material());
    }
    scene.obstacles.push_back(Rect(p, Vector2f(0.95f, 0.32f), angle));
    ++scene.num_props;
  }

  // Ground: the open area (and a margin) at full texture resolution, the
  // streets around it coarser; both grids share their lines, so no cracks.
  const float G = 0.5f * S + 12.0f;
  const float inner = front + 0.5f;
  auto ground_painter = std::make_shared<GroundPainter>(Mix64(seed + 21), scene.open_area, fountain, fountain_r);
  const int inner_chart =
      atlas.AddChart(ground_texture, Vector2f(-inner, -inner), Vector2f(2 * inner, 2 * inner), texel, ground_painter);
  const int outer_chart =
      atlas.AddChart(ground_texture, Vector2f(-G, -G), Vector2f(2 * G, 2 * G), 4.0f * texel, ground_painter);
  const std::vector<float> breaks = {-G, -inner, inner, G};
  // The ground is flat: half as many grid lines as the relief.
  builder.set_tessellation_m(2.0f * tess);
  builder.AddGrid(
      Vector3f(0, 0, 0),
      Vector3f::UnitX(),
      Vector3f::UnitY(),
      breaks,
      breaks,
      [](int i, int j) { return i == 1 && j == 1; },
      inner_chart);
  builder.AddGrid(
      Vector3f(0, 0, 0),
      Vector3f::UnitX(),
      Vector3f::UnitY(),
      breaks,
      breaks,
      [](int i, int j) { return !(i == 1 && j == 1); },
      outer_chart);

  atlas.Pack();
  scene.mesh = builder.Finish();
  scene.geometry_seconds = SecondsSince(t0);

  const auto t1 = Clock::now();
  scene.texture_images = atlas.Render(options.num_threads);
  for (int t = 0; t < atlas.num_textures(); ++t)
    scene.mesh.textures.push_back({"textures/" + std::to_string(t) + ".png"});
  scene.texture_seconds = SecondsSince(t1);

  // Vertex colours: the mean texture colour over each face (the mip level
  // whose texels match the face's size), averaged over the vertex's faces
  // weighted by area.
  const auto t2 = Clock::now();
  const int threads = options.num_threads > 0 ? options.num_threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(threads);
  std::vector<render::MipTexture> mips(scene.texture_images.size());
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, mips.size(), [&](size_t i) {
      mips[i] = render::MipTexture::FromImage(scene.texture_images[i], scene.mesh.textures[i].path);
    });
  });
  const mesh::Mesh& m = scene.mesh;
  std::vector<Vector3f> face_color(m.NumFaces());
  std::vector<float> face_area(m.NumFaces());
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, m.NumFaces(), 4096), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t f = r.begin(); f < r.end(); ++f) {
        const mesh::Face& face = m.faces[f];
        face_area[f] =
            0.5f *
            (m.positions[face[1]] - m.positions[face[0]]).cross(m.positions[face[2]] - m.positions[face[0]]).norm();
        const render::MipTexture& tex = mips[m.face_texture[f]];
        const Vector2f a = m.wedge_uvs[3 * f], b = m.wedge_uvs[3 * f + 1], c = m.wedge_uvs[3 * f + 2];
        const Vector2f ab = (b - a).cwiseProduct(Vector2f(tex.width(), tex.height()));
        const Vector2f ac = (c - a).cwiseProduct(Vector2f(tex.width(), tex.height()));
        const float texel_area = 0.5f * std::abs(ab.x() * ac.y() - ab.y() * ac.x());
        const Vector2f centroid = (a + b + c) / 3.0f;
        face_color[f] = tex.Sample(centroid.x(), centroid.y(), std::sqrt(texel_area));
      }
    });
  });
  std::vector<Vector3f> sum(m.NumVertices(), Vector3f::Zero());
  std::vector<float> weight(m.NumVertices(), 0.0f);
  for (size_t f = 0; f < m.NumFaces(); ++f) {
    const float w = face_area[f] + 1e-9f;
    for (uint32_t v : m.faces[f]) {
      sum[v] += w * face_color[f];
      weight[v] += w;
    }
  }
  scene.mesh.colors.resize(m.NumVertices());
  for (size_t v = 0; v < m.NumVertices(); ++v) {
    const Vector3f c = weight[v] > 0.0f ? Vector3f(sum[v] / weight[v]) : Vector3f::Constant(128.0f);
    for (int k = 0; k < 3; ++k) scene.mesh.colors[v][k] = static_cast<uint8_t>(std::clamp(std::lround(c[k]), 0L, 255L));
  }
  scene.color_seconds = SecondsSince(t2);
  scene.mesh.Validate("synthetic city scene");
  return scene;
}

void WriteCityScene(const CityScene& scene, const std::string& dir) {
  const std::filesystem::path root(dir);
  std::error_code ec;
  std::filesystem::create_directories(root / "textures", ec);
  if (ec) throw Error({(root / "textures").string(), -1, ""}, "cannot create folder: " + ec.message());
  ThrowUnless(scene.texture_images.size() == scene.mesh.textures.size(),
              {dir, -1, "textures"},
              "scene has " + std::to_string(scene.texture_images.size()) + " texture images for " +
                  std::to_string(scene.mesh.textures.size()) + " texture references");
  int threads = 0;
  if (scene.options_json.contains("num_threads")) threads = scene.options_json["num_threads"].get<int>();
  tbb::task_arena arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency());
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, scene.texture_images.size(), [&](size_t i) {
      mesh::WriteImage(scene.texture_images[i], (root / scene.mesh.textures[i].path).string());
    });
  });
  mesh::PlyWriteOptions ply;
  ply.comments.push_back("meshloc synthetic city scene, options " + scene.options_json.dump());
  mesh::WritePlyMesh(scene.mesh, (root / "scene.ply").string(), ply);
}

}  // namespace meshloc::synth
