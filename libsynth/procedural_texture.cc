#include "libsynth/procedural_texture.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "libmesh/error.h"

namespace meshloc::synth {
namespace {

float Fade(float t) {
  return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f);
}
float Lerp(float a, float b, float t) {
  return a + (b - a) * t;
}
Rgb Mix(const Rgb& a, const Rgb& b, float t) {
  return a + (b - a) * t;
}
float Clamp01(float v) {
  return std::clamp(v, 0.0f, 1.0f);
}
float SmoothStep(float e0, float e1, float x) {
  const float t = Clamp01((x - e0) / (e1 - e0));
  return t * t * (3.0f - 2.0f * t);
}
int64_t FloorToInt(float v) {
  return static_cast<int64_t>(std::floor(v));
}

// 16 unit gradient directions; a lattice point picks one with its hash.
constexpr float kGradX[16] = {1.0f,
                              0.9239f,
                              0.7071f,
                              0.3827f,
                              0.0f,
                              -0.3827f,
                              -0.7071f,
                              -0.9239f,
                              -1.0f,
                              -0.9239f,
                              -0.7071f,
                              -0.3827f,
                              0.0f,
                              0.3827f,
                              0.7071f,
                              0.9239f};
constexpr float kGradY[16] = {0.0f,
                              0.3827f,
                              0.7071f,
                              0.9239f,
                              1.0f,
                              0.9239f,
                              0.7071f,
                              0.3827f,
                              0.0f,
                              -0.3827f,
                              -0.7071f,
                              -0.9239f,
                              -1.0f,
                              -0.9239f,
                              -0.7071f,
                              -0.3827f};

float GradDot(uint64_t seed, int64_t ix, int64_t iy, float dx, float dy) {
  const uint64_t h = Hash(seed, ix, iy) >> 60;
  return kGradX[h] * dx + kGradY[h] * dy;
}

float LatticeValue(uint64_t seed, int64_t ix, int64_t iy) {
  return HashToUnit(Hash(seed, ix, iy)) * 2.0f - 1.0f;
}

// Cells of a running-bond pattern of rows `row_h` high and blocks about
// `block_l` long, each block boundary shifted by up to +-jitter/2 block
// lengths and every row offset by `row_offset` (a fraction of a block; < 0:
// a random offset per row). Returns the block's (col, row) and the distance
// from (x, y) to the nearest joint, metres.
struct BlockCell {
  int64_t col = 0;
  int64_t row = 0;
  float edge_distance = 0.0f;
  float fx = 0.0f;  // position inside the block, [0, 1) along x
  float fy = 0.0f;  // and along y
};

BlockCell Blocks(uint64_t seed, float x, float y, float row_h, float block_l, float jitter, float row_offset) {
  BlockCell cell;
  const float ry = y / row_h;
  cell.row = FloorToInt(ry);
  cell.fy = ry - static_cast<float>(cell.row);
  const float offset =
      row_offset >= 0.0f ? ((cell.row & 1) != 0 ? row_offset : 0.0f) : HashToUnit(Hash(seed, cell.row, 7001));
  const float bx = x / block_l + offset;
  int64_t col = FloorToInt(bx);
  auto boundary = [&](int64_t k) {
    return static_cast<float>(k) + jitter * (HashToUnit(Hash(seed, k, cell.row, 7002)) - 0.5f);
  };
  float left = boundary(col);
  float right = boundary(col + 1);
  if (bx < left) {
    --col;
    right = left;
    left = boundary(col);
  } else if (bx >= right) {
    ++col;
    left = right;
    right = boundary(col + 1);
  }
  cell.col = col;
  cell.fx = (bx - left) / (right - left);
  const float dx = std::min(bx - left, right - bx) * block_l;
  const float dy = std::min(cell.fy, 1.0f - cell.fy) * row_h;
  cell.edge_distance = std::min(dx, dy);
  return cell;
}

// Dirt, vertical rain streaks and soot; `w` = weathering in [0, 1].
Rgb Weather(const Rgb& c, uint64_t seed, float x, float y, float w) {
  const float dirt = std::max(0.0f, Fbm(seed + 301, x * 0.6f, y * 0.6f, 3) + 0.15f);
  const float streak = std::max(0.0f, Fbm(seed + 302, x * 3.5f, y * 0.3f, 2));
  const float f = 1.0f - w * (0.22f * dirt + 0.18f * streak);
  return c * f;
}

// Per-texel-scale speckle (a few millimetres), for stone grain.
float Speckle(uint64_t seed, float x, float y, float cell_m) {
  return HashToUnit(Hash(seed, FloorToInt(x / cell_m), FloorToInt(y / cell_m))) - 0.5f;
}

Rgb BrickColor(const Material& m, float x, float y) {
  const float s = m.scale;
  const BlockCell b = Blocks(m.seed, x, y, 0.075f * s, 0.235f * s, 0.06f, 0.5f);
  const float mortar = 0.0055f * s;
  if (b.edge_distance < mortar) {
    const float n = 0.08f * ValueNoise(m.seed + 2, x * 180.0f, y * 180.0f);
    return m.color_b * (0.82f + n);
  }
  const uint64_t h = Hash(m.seed, b.col, b.row, 11);
  const float tone = HashToUnit(h) * 2.0f - 1.0f;
  const float kind = HashToUnit(Mix64(h));
  Rgb c = m.color_a * (1.0f + 0.2f * tone);
  c.x() *= 1.0f + 0.06f * (HashToUnit(Mix64(h + 1)) - 0.5f);
  c.z() *= 1.0f + 0.08f * (HashToUnit(Mix64(h + 2)) - 0.5f);
  if (kind < 0.07f) {
    c *= 0.55f;  // over-burnt clinker
  } else if (kind > 0.95f) {
    c = Mix(c, Rgb(0.86f, 0.72f, 0.52f), 0.45f);  // pale brick
  }
  c *= 1.0f + 0.08f * Fbm(m.seed + 3, x * 45.0f, y * 45.0f, 2) + 0.05f * Speckle(m.seed + 4, x, y, 0.004f);
  // Rounded arrises look darker at the joint.
  c *= 0.86f + 0.14f * SmoothStep(mortar, mortar + 0.006f * s, b.edge_distance);
  return c;
}

Rgb PlasterColor(const Material& m, float x, float y) {
  const uint64_t seed = m.seed;
  // Flaked-off plaster shows the brick underneath (colour_b).
  const float flake = Fbm(seed + 9, x * 0.45f, y * 0.45f, 4) + 0.12f * Fbm(seed + 10, x * 6.0f, y * 6.0f, 2);
  const float flake_threshold = 0.75f - 0.35f * m.weathering;
  if (flake > flake_threshold) {
    Material brick = m;
    brick.color_a = m.color_b;
    brick.color_b = Rgb(0.72f, 0.70f, 0.66f);
    brick.scale = 1.0f;
    const Rgb c = BrickColor(brick, x, y);
    return c * (0.75f + 0.25f * SmoothStep(flake_threshold, flake_threshold + 0.04f, flake));
  }
  Rgb c = m.color_a;
  c *= 1.0f + 0.08f * Fbm(seed + 1, x * 0.9f, y * 0.9f, 4);
  c *= 1.0f + 0.05f * Fbm(seed + 2, x * 22.0f, y * 22.0f, 3) + 0.035f * Speckle(seed + 3, x, y, 0.005f);
  // Patches of newer plaster, slightly off-tone.
  const float patch = ValueNoise(seed + 6, x * 0.55f, y * 0.55f);
  if (patch > 0.5f) c *= 1.0f + 0.06f * SmoothStep(0.5f, 0.53f, patch);
  // The rim of a flake is darker (exposed edge).
  c *= 1.0f - 0.25f * SmoothStep(flake_threshold - 0.05f, flake_threshold, flake);
  // Hairline cracks: the zero set of one noise, where a mask allows.
  const float crack =
      std::abs(GradientNoise(seed + 7, x * 0.8f, y * 0.8f) + 0.25f * GradientNoise(seed + 8, x * 6.0f, y * 6.0f));
  const float crack_mask = Fbm(seed + 11, x * 0.25f, y * 0.25f, 2);
  if (crack < 0.012f && crack_mask > 0.25f - 0.3f * m.weathering) c *= 0.55f + 25.0f * crack;
  return Weather(c, seed, x, y, m.weathering);
}

Rgb AshlarColor(const Material& m, float x, float y) {
  const float s = m.scale;
  const BlockCell b = Blocks(m.seed, x, y, 0.38f * s, 0.75f * s, 0.45f, -1.0f);
  const float joint = 0.006f * s;
  if (b.edge_distance < joint) return m.color_b * (0.75f + 0.1f * ValueNoise(m.seed + 2, x * 120.0f, y * 120.0f));
  const uint64_t h = Hash(m.seed, b.col, b.row, 13);
  Rgb c = m.color_a * (1.0f + 0.12f * (HashToUnit(h) * 2.0f - 1.0f));
  c *= 1.0f + 0.09f * Fbm(m.seed + 3, x * 7.0f, y * 7.0f, 3) + 0.06f * Speckle(m.seed + 4, x, y, 0.004f);
  c *= 0.85f + 0.15f * SmoothStep(joint, joint + 0.02f * s, b.edge_distance);
  return Weather(c, m.seed, x, y, m.weathering);
}

Rgb PavingColor(const Material& m, float x, float y) {
  const float s = m.scale;
  const BlockCell b = Blocks(m.seed, x, y, 0.11f * s, 0.14f * s, 0.5f, -1.0f);
  const float joint = 0.007f * s;
  const float dirt = Fbm(m.seed + 5, x * 0.15f, y * 0.15f, 5);
  if (b.edge_distance < joint) {
    return m.color_b * (0.8f + 0.15f * ValueNoise(m.seed + 2, x * 90.0f, y * 90.0f)) * (1.0f - 0.2f * dirt);
  }
  const uint64_t h = Hash(m.seed, b.col, b.row, 17);
  const float tone = HashToUnit(h) * 2.0f - 1.0f;
  Rgb c = m.color_a * (1.0f + 0.22f * tone);
  c = Mix(c, Rgb(c.x() * 1.1f, c.y() * 0.95f, c.z() * 0.9f), HashToUnit(Mix64(h)));  // pinkish granite
  // Granite crystals: black and white specks.
  const float sp = Speckle(m.seed + 4, x, y, 0.0035f);
  if (sp > 0.42f) c *= 1.35f;
  if (sp < -0.42f) c *= 0.45f;
  c *= 1.0f + 0.06f * Fbm(m.seed + 3, x * 30.0f, y * 30.0f, 2);
  c *= 0.8f + 0.2f * SmoothStep(joint, joint + 0.015f * s, b.edge_distance);  // domed setts
  c *= 1.0f - m.weathering * 0.25f * std::max(0.0f, dirt);
  const float wet = Fbm(m.seed + 6, x * 0.4f, y * 0.4f, 3);
  if (wet > 0.35f) c *= 1.0f - 0.25f * SmoothStep(0.35f, 0.45f, wet) * m.weathering;
  return c;
}

Rgb RoofTileColor(const Material& m, float x, float y, bool slate) {
  const float s = m.scale;
  const BlockCell b = slate ? Blocks(m.seed, x, y, 0.16f * s, 0.26f * s, 0.3f, 0.5f)
                            : Blocks(m.seed, x, y, 0.24f * s, 0.21f * s, 0.0f, 0.5f);
  const uint64_t h = Hash(m.seed, b.col, b.row, 19);
  Rgb c = m.color_a * (1.0f + 0.16f * (HashToUnit(h) * 2.0f - 1.0f));
  if (HashToUnit(Mix64(h)) < 0.05f) c *= 0.7f;
  // The tile above overlaps the top of this one and shades it; the lower
  // edge catches light.
  c *= 1.0f - 0.4f * SmoothStep(0.65f, 1.0f, b.fy);
  if (b.fy < 0.06f) c *= 1.15f;
  if (b.fx < 0.04f || b.fx > 0.96f) c *= 0.7f;
  c *= 1.0f + 0.06f * Fbm(m.seed + 3, x * 25.0f, y * 25.0f, 2);
  const float moss = Fbm(m.seed + 7, x * 0.8f, y * 0.8f, 4) + 0.2f * Fbm(m.seed + 8, x * 8.0f, y * 8.0f, 2);
  if (moss > 0.55f - 0.3f * m.weathering) c = Mix(c, m.color_b, 0.6f * SmoothStep(0.25f, 0.6f, moss));
  return Weather(c, m.seed, x, y, 0.6f * m.weathering);
}

Rgb GlassColor(const Material& m, float x, float y) {
  // Reflections of the sky: a soft, mostly horizontal cloud pattern and a
  // brighter band near the top.
  const float cloud = Fbm(m.seed, x * 0.35f, y * 0.9f, 4);
  Rgb c = m.color_a * (0.75f + 0.6f * std::max(0.0f, cloud));
  c += Rgb(0.05f, 0.06f, 0.07f) * (0.5f + 0.5f * GradientNoise(m.seed + 1, x * 2.0f, y * 0.5f));
  return c;
}

Rgb WoodColor(const Material& m, float x, float y) {
  const float plank_w = 0.11f * m.scale;
  const int64_t plank = FloorToInt(x / plank_w);
  const float fx = x / plank_w - static_cast<float>(plank);
  const uint64_t h = Hash(m.seed, plank, 23);
  Rgb c = m.color_a * (1.0f + 0.15f * (HashToUnit(h) * 2.0f - 1.0f));
  const float grain = std::sin(x * 260.0f + 6.0f * Fbm(m.seed + plank, x * 3.0f, y * 0.8f, 3));
  c *= 1.0f + 0.1f * grain + 0.05f * GradientNoise(m.seed + 2, x * 80.0f, y * 4.0f);
  if (fx < 0.05f || fx > 0.95f) c = m.color_b;
  return Weather(c, m.seed, x, y, m.weathering);
}

Rgb StoneColor(const Material& m, float x, float y) {
  Rgb c = m.color_a * (1.0f + 0.1f * Fbm(m.seed, x * 1.5f, y * 1.5f, 4));
  const float vein = RidgedFbm(m.seed + 1, x * 0.9f, y * 0.9f, 3);
  c = Mix(c, m.color_b, 0.5f * SmoothStep(0.85f, 0.97f, vein));
  c *= 1.0f + 0.06f * Speckle(m.seed + 2, x, y, 0.003f) + 0.05f * Fbm(m.seed + 3, x * 20.0f, y * 20.0f, 2);
  return Weather(c, m.seed, x, y, m.weathering);
}

Rgb BarkColor(const Material& m, float x, float y) {
  const float furrow = RidgedFbm(m.seed, x * 18.0f, y * 2.5f, 3);
  Rgb c = Mix(m.color_a, m.color_b, SmoothStep(0.6f, 0.95f, furrow));
  c *= 1.0f + 0.12f * Fbm(m.seed + 1, x * 40.0f, y * 12.0f, 2);
  return c;
}

Rgb LeavesColor(const Material& m, float x, float y) {
  const float clump = Fbm(m.seed, x * 4.0f, y * 4.0f, 4);
  const float leaf = ValueNoise(m.seed + 1, x * 38.0f, y * 38.0f) + 0.5f * ValueNoise(m.seed + 2, x * 90.0f, y * 90.0f);
  Rgb c = Mix(m.color_b, m.color_a, Clamp01(0.5f + 0.8f * clump));
  c *= 0.75f + 0.3f * leaf;
  if (HashToUnit(Hash(m.seed + 3, FloorToInt(x / 0.02f), FloorToInt(y / 0.02f))) < 0.04f) c *= 1.5f;
  return c;
}

Rgb WaterColor(const Material& m, float x, float y) {
  const float ripple = Fbm(m.seed, x * 2.5f, y * 2.5f, 4);
  Rgb c = m.color_a * (0.8f + 0.35f * ripple);
  if (ripple > 0.45f) c = Mix(c, Rgb(0.85f, 0.9f, 0.95f), SmoothStep(0.45f, 0.6f, ripple));
  return c;
}

Rgb MetalColor(const Material& m, float x, float y) {
  Rgb c = m.color_a * (1.0f + 0.1f * Fbm(m.seed, x * 12.0f, y * 12.0f, 3));
  const float rust = Fbm(m.seed + 1, x * 3.0f, y * 3.0f, 4);
  c = Mix(c, m.color_b, 0.7f * SmoothStep(0.3f, 0.6f, rust) * m.weathering);
  return c;
}

Rgb GrassColor(const Material& m, float x, float y) {
  Rgb c = Mix(m.color_b, m.color_a, Clamp01(0.5f + Fbm(m.seed, x * 0.7f, y * 0.7f, 4)));
  c *= 0.7f + 0.45f * (HashToUnit(Hash(m.seed + 1, FloorToInt(x / 0.01f), FloorToInt(y / 0.03f))));
  return c;
}

}  // namespace

uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

uint64_t Hash(uint64_t seed, int64_t a, int64_t b, int64_t c) {
  uint64_t h = Mix64(seed ^ 0x632be59bd9b4e019ull);
  h = Mix64(h ^ static_cast<uint64_t>(a));
  h = Mix64(h ^ (static_cast<uint64_t>(b) * 0x9e3779b97f4a7c15ull));
  return Mix64(h ^ (static_cast<uint64_t>(c) * 0xc2b2ae3d27d4eb4full));
}

float HashToUnit(uint64_t h) {
  return static_cast<float>(h >> 40) * (1.0f / 16777216.0f);
}

int SceneRng::Int(int lo, int hi) {
  const int n = hi - lo + 1;
  return lo + std::min(n - 1, static_cast<int>(Uniform() * static_cast<float>(n)));
}

float ValueNoise(uint64_t seed, float x, float y) {
  const int64_t ix = FloorToInt(x);
  const int64_t iy = FloorToInt(y);
  const float fx = Fade(x - static_cast<float>(ix));
  const float fy = Fade(y - static_cast<float>(iy));
  const float a = Lerp(LatticeValue(seed, ix, iy), LatticeValue(seed, ix + 1, iy), fx);
  const float b = Lerp(LatticeValue(seed, ix, iy + 1), LatticeValue(seed, ix + 1, iy + 1), fx);
  return Lerp(a, b, fy);
}

float GradientNoise(uint64_t seed, float x, float y) {
  const int64_t ix = FloorToInt(x);
  const int64_t iy = FloorToInt(y);
  const float dx = x - static_cast<float>(ix);
  const float dy = y - static_cast<float>(iy);
  const float fx = Fade(dx);
  const float fy = Fade(dy);
  const float a = Lerp(GradDot(seed, ix, iy, dx, dy), GradDot(seed, ix + 1, iy, dx - 1.0f, dy), fx);
  const float b =
      Lerp(GradDot(seed, ix, iy + 1, dx, dy - 1.0f), GradDot(seed, ix + 1, iy + 1, dx - 1.0f, dy - 1.0f), fx);
  return Lerp(a, b, fy);
}

float Fbm(uint64_t seed, float x, float y, int octaves, float gain) {
  float sum = 0.0f;
  float norm = 0.0f;
  float amplitude = 1.0f;
  for (int i = 0; i < octaves; ++i) {
    sum += amplitude * GradientNoise(seed + static_cast<uint64_t>(i) * 0x9e37u, x, y);
    norm += amplitude;
    amplitude *= gain;
    // Rotate each octave by about 37 degrees (and double it) so that the
    // lattice axes of the octaves do not line up.
    const float rx = 1.6f * x - 1.2f * y;
    const float ry = 1.2f * x + 1.6f * y;
    x = rx + 17.3f;
    y = ry + 5.1f;
  }
  return 1.4f * sum / norm;
}

float RidgedFbm(uint64_t seed, float x, float y, int octaves) {
  float sum = 0.0f;
  float norm = 0.0f;
  float amplitude = 1.0f;
  for (int i = 0; i < octaves; ++i) {
    sum += amplitude * (1.0f - std::abs(GradientNoise(seed + static_cast<uint64_t>(i) * 0x7f4au, x, y)));
    norm += amplitude;
    amplitude *= 0.5f;
    const float rx = 1.6f * x - 1.2f * y;
    const float ry = 1.2f * x + 1.6f * y;
    x = rx + 3.7f;
    y = ry + 11.9f;
  }
  return sum / norm;
}

std::string MaterialKindToString(MaterialKind kind) {
  switch (kind) {
    case MaterialKind::kBrick:
      return "brick";
    case MaterialKind::kPlaster:
      return "plaster";
    case MaterialKind::kAshlar:
      return "ashlar";
    case MaterialKind::kPaving:
      return "paving";
    case MaterialKind::kRoofTiles:
      return "roof_tiles";
    case MaterialKind::kSlate:
      return "slate";
    case MaterialKind::kGlass:
      return "glass";
    case MaterialKind::kWood:
      return "wood";
    case MaterialKind::kStone:
      return "stone";
    case MaterialKind::kBark:
      return "bark";
    case MaterialKind::kLeaves:
      return "leaves";
    case MaterialKind::kWater:
      return "water";
    case MaterialKind::kMetal:
      return "metal";
    case MaterialKind::kGrass:
      return "grass";
  }
  return "unknown";
}

Rgb Material::Eval(float x, float y) const {
  switch (kind) {
    case MaterialKind::kBrick:
      return Weather(BrickColor(*this, x, y), seed, x, y, weathering);
    case MaterialKind::kPlaster:
      return PlasterColor(*this, x, y);
    case MaterialKind::kAshlar:
      return AshlarColor(*this, x, y);
    case MaterialKind::kPaving:
      return PavingColor(*this, x, y);
    case MaterialKind::kRoofTiles:
      return RoofTileColor(*this, x, y, false);
    case MaterialKind::kSlate:
      return RoofTileColor(*this, x, y, true);
    case MaterialKind::kGlass:
      return GlassColor(*this, x, y);
    case MaterialKind::kWood:
      return WoodColor(*this, x, y);
    case MaterialKind::kStone:
      return StoneColor(*this, x, y);
    case MaterialKind::kBark:
      return BarkColor(*this, x, y);
    case MaterialKind::kLeaves:
      return LeavesColor(*this, x, y);
    case MaterialKind::kWater:
      return WaterColor(*this, x, y);
    case MaterialKind::kMetal:
      return MetalColor(*this, x, y);
    case MaterialKind::kGrass:
      return GrassColor(*this, x, y);
  }
  return color_a;
}

int TextureAtlas::AddTexture() {
  texture_sizes_.emplace_back(0, 0);
  packed_ = false;
  return static_cast<int>(texture_sizes_.size()) - 1;
}

int TextureAtlas::AddChart(int texture,
                           const Eigen::Vector2f& origin_m,
                           const Eigen::Vector2f& size_m,
                           float texel_m,
                           std::shared_ptr<const SurfacePainter> painter) {
  ThrowUnless(texture >= 0 && texture < num_textures(),
              {"", -1, "texture " + std::to_string(texture)},
              "chart added to a texture that does not exist");
  ThrowUnless(size_m.x() > 0.0f && size_m.y() > 0.0f && texel_m > 0.0f && painter != nullptr,
              {"", -1, "chart " + std::to_string(charts_.size())},
              "chart needs a positive size, texel and a painter");
  Chart chart;
  chart.texture = texture;
  chart.origin_m = origin_m;
  chart.size_m = size_m;
  chart.texel_m = texel_m;
  chart.painter = std::move(painter);
  chart.width = std::max(1, static_cast<int>(std::ceil(size_m.x() / texel_m - 1e-3f)));
  chart.height = std::max(1, static_cast<int>(std::ceil(size_m.y() / texel_m - 1e-3f)));
  charts_.push_back(std::move(chart));
  packed_ = false;
  return static_cast<int>(charts_.size()) - 1;
}

void TextureAtlas::Pack() {
  constexpr int kPad = 2 * kChartPaddingTexels;
  for (int t = 0; t < num_textures(); ++t) {
    std::vector<int> ids;
    uint64_t area = 0;
    int max_width = 0;
    for (int i = 0; i < num_charts(); ++i) {
      if (charts_[i].texture != t) continue;
      ids.push_back(i);
      area += static_cast<uint64_t>(charts_[i].width + kPad) * (charts_[i].height + kPad);
      max_width = std::max(max_width, charts_[i].width + kPad);
    }
    std::stable_sort(ids.begin(), ids.end(), [&](int a, int b) {
      if (charts_[a].height != charts_[b].height) return charts_[a].height > charts_[b].height;
      return charts_[a].width > charts_[b].width;
    });
    // Shelf packing at a few candidate widths around the square root of the
    // area (about square textures keep mip levels balanced); the smallest
    // texture wins, the first on ties.
    auto shelve = [&](int width, bool place) {
      int x = 0, y = 0, shelf_height = 0;
      for (int id : ids) {
        Chart& c = charts_[id];
        const int w = c.width + kPad;
        if (x + w > width) {
          y += shelf_height;
          x = 0;
          shelf_height = 0;
        }
        if (place) {
          c.x = x;
          c.y = y;
        }
        x += w;
        shelf_height = std::max(shelf_height, c.height + kPad);
      }
      return std::max(4, (y + shelf_height + 3) / 4 * 4);
    };
    const double root = std::sqrt(static_cast<double>(area));
    int width = 0;
    uint64_t best = 0;
    for (double factor : {1.05, 1.2, 1.4, 1.7, 2.0}) {
      int w = std::max(max_width, static_cast<int>(std::ceil(root * factor)));
      w = (w + 3) / 4 * 4;
      const uint64_t texels = static_cast<uint64_t>(w) * shelve(w, false);
      if (width == 0 || texels < best) {
        width = w;
        best = texels;
      }
    }
    const int height = shelve(width, true);
    texture_sizes_[t] = Eigen::Vector2i(std::max(4, width), height);
  }
  packed_ = true;
}

Eigen::Vector2f TextureAtlas::Uv(int chart, const Eigen::Vector2f& point_m) const {
  const Chart& c = charts_[chart];
  const Eigen::Vector2i size = texture_sizes_[c.texture];
  const float col = static_cast<float>(c.x + kChartPaddingTexels) + (point_m.x() - c.origin_m.x()) / c.texel_m;
  const float row =
      static_cast<float>(c.y + kChartPaddingTexels + c.height) - (point_m.y() - c.origin_m.y()) / c.texel_m;
  return {col / static_cast<float>(size.x()), 1.0f - row / static_cast<float>(size.y())};
}

uint64_t TextureAtlas::TotalTexels() const {
  uint64_t total = 0;
  for (const Eigen::Vector2i& s : texture_sizes_) total += static_cast<uint64_t>(s.x()) * s.y();
  return total;
}

std::vector<mesh::ImageU8> TextureAtlas::Render(int num_threads, const Rgb& background) const {
  ThrowUnless(packed_, {"", -1, "texture atlas"}, "Render called before Pack");
  std::vector<mesh::ImageU8> images;
  images.reserve(texture_sizes_.size());
  const int threads = num_threads > 0 ? num_threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(threads);
  for (int t = 0; t < num_textures(); ++t) {
    const Eigen::Vector2i size = texture_sizes_[t];
    images.emplace_back(size.x(), size.y(), 3);
    mesh::ImageU8& image = images.back();
    std::vector<int> ids;
    for (int i = 0; i < num_charts(); ++i) {
      if (charts_[i].texture == t) ids.push_back(i);
    }
    const uint8_t bg[3] = {ToU8(background.x()), ToU8(background.y()), ToU8(background.z())};
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, size.y(), 8), [&](const tbb::blocked_range<int>& rows) {
        for (int row = rows.begin(); row < rows.end(); ++row) {
          uint8_t* line = &image.pixels[static_cast<size_t>(row) * size.x() * 3];
          for (int x = 0; x < size.x(); ++x) std::copy(bg, bg + 3, line + 3 * x);
          for (int id : ids) {
            const Chart& c = charts_[id];
            const int padded_h = c.height + 2 * kChartPaddingTexels;
            if (row < c.y || row >= c.y + padded_h) continue;
            const float my =
                c.origin_m.y() + (static_cast<float>(c.y + kChartPaddingTexels + c.height - row) - 0.5f) * c.texel_m;
            const int padded_w = c.width + 2 * kChartPaddingTexels;
            for (int i = 0; i < padded_w; ++i) {
              const float mx = c.origin_m.x() + (static_cast<float>(i - kChartPaddingTexels) + 0.5f) * c.texel_m;
              const Rgb v = c.painter->Paint(mx, my);
              uint8_t* px = line + 3 * (c.x + i);
              px[0] = ToU8(v.x());
              px[1] = ToU8(v.y());
              px[2] = ToU8(v.z());
            }
          }
        }
      });
    });
  }
  return images;
}

uint8_t ToU8(float value) {
  if (!(value > 0.0f)) return 0;
  if (value >= 1.0f) return 255;
  return static_cast<uint8_t>(std::lround(value * 255.0f));
}

}  // namespace meshloc::synth
