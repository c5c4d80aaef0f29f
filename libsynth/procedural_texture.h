// Procedural textures for the synthetic scene: counter-based hashing, noise
// and materials, and the texture atlas that lays surfaces out in images.
//
// Everything here is a pure function of its arguments (a seed and
// coordinates in metres on the surface), so a texel's value does not depend
// on which thread computes it or in which order: the atlas fills its images
// in parallel over rows and is byte-identical for any thread count.
//
// Noise: value and gradient ("Perlin") lattice noise with a quintic fade
// (Perlin, "Improving Noise", SIGGRAPH 2002), summed over octaves as
// fractional Brownian motion (fBm); the lattice gradients come from a 64-bit
// hash of (seed, lattice point) instead of a permutation table, so the noise
// never repeats over the scene.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "libmesh/image_io.h"

namespace meshloc::synth {

using Rgb = Eigen::Vector3f;  // sRGB in [0, 1]

// SplitMix64's finalizer: a bijective 64-bit mix (Steele et al., "Fast
// splittable pseudorandom number generators", OOPSLA 2014).
uint64_t Mix64(uint64_t x);
// Hash of a seed and up to three integer coordinates.
uint64_t Hash(uint64_t seed, int64_t a, int64_t b = 0, int64_t c = 0);
// Uniform in [0, 1) from a hash (its top 24 bits).
float HashToUnit(uint64_t h);
// A stream of numbers drawn from (seed, stream, counter): the n-th draw is
// Hash(seed, stream, n), so a stream gives the same values wherever it is
// used and independent streams never interfere.
class SceneRng {
 public:
  SceneRng(uint64_t seed, uint64_t stream) : seed_(Mix64(seed ^ Mix64(stream + 0x5bd1e995u))) {}
  float Uniform() { return HashToUnit(Hash(seed_, static_cast<int64_t>(counter_++))); }
  float Uniform(float lo, float hi) { return lo + (hi - lo) * Uniform(); }
  // Integer in [lo, hi] (inclusive).
  int Int(int lo, int hi);
  bool Bernoulli(float p) { return Uniform() < p; }

 private:
  uint64_t seed_;
  uint64_t counter_ = 0;
};

// Lattice noise in [-1, 1] (gradient noise reaches about +-0.7).
float ValueNoise(uint64_t seed, float x, float y);
float GradientNoise(uint64_t seed, float x, float y);
// fBm of gradient noise: sum of `octaves` octaves, frequency x2 and
// amplitude x`gain` each, normalized to about [-1, 1].
float Fbm(uint64_t seed, float x, float y, int octaves, float gain = 0.5f);
// 1 - |noise| summed over octaves: sharp ridges (cracks, veins) near 1.
float RidgedFbm(uint64_t seed, float x, float y, int octaves);

// Material kinds, each a function of surface coordinates in metres (x along
// the surface, y up the surface / along the slope).
enum class MaterialKind {
  kBrick,
  kPlaster,
  kAshlar,
  kPaving,
  kRoofTiles,
  kSlate,
  kGlass,
  kWood,
  kStone,
  kBark,
  kLeaves,
  kWater,
  kMetal,
  kGrass,
};
std::string MaterialKindToString(MaterialKind kind);

struct Material {
  MaterialKind kind = MaterialKind::kPlaster;
  Rgb color_a{0.8f, 0.75f, 0.65f};  // main colour
  Rgb color_b{0.6f, 0.55f, 0.5f};   // secondary (mortar, joints, veins, moss)
  float scale = 1.0f;               // element size multiplier (bricks, stones, tiles)
  float weathering = 0.5f;          // 0..1: strength of stains, dirt and cracks
  uint64_t seed = 0;

  // The colour at surface point (x, y), metres.
  Rgb Eval(float x, float y) const;
};

// Something that paints a surface: colour at surface coordinates (metres).
class SurfacePainter {
 public:
  virtual ~SurfacePainter() = default;
  virtual Rgb Paint(float x, float y) const = 0;
};

class MaterialPainter : public SurfacePainter {
 public:
  explicit MaterialPainter(Material material) : material_(material) {}
  Rgb Paint(float x, float y) const override { return material_.Eval(x, y); }

 private:
  Material material_;
};

// A rectangle of one texture whose texels show `painter` over the surface
// rectangle [origin, origin + size] (metres) at `texel_m` metres a texel,
// with `kChartPaddingTexels` extra texels on every side (the painter is
// evaluated there too) so that bilinear and the first mip levels do not
// bleed in neighbouring charts.
struct Chart {
  int texture = 0;
  Eigen::Vector2f origin_m = Eigen::Vector2f::Zero();
  Eigen::Vector2f size_m = Eigen::Vector2f::Zero();
  float texel_m = 0.03f;
  std::shared_ptr<const SurfacePainter> painter;
  // Set by TextureAtlas::Pack: top-left texel of the padded rectangle, and
  // the interior size in texels.
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};

inline constexpr int kChartPaddingTexels = 3;

class TextureAtlas {
 public:
  // Adds an (empty) texture; returns its index.
  int AddTexture();
  // Adds a chart to texture `texture`; returns its id. size_m > 0.
  int AddChart(int texture,
               const Eigen::Vector2f& origin_m,
               const Eigen::Vector2f& size_m,
               float texel_m,
               std::shared_ptr<const SurfacePainter> painter);

  // Lays the charts of every texture out (shelf packing, tallest first, in a
  // deterministic order) and sizes the textures. Call once, after the last
  // AddChart and before Uv / Render.
  void Pack();

  // Texture coordinates (u right, v up; mesh::Mesh convention) of surface
  // point `point_m` of chart `chart`.
  Eigen::Vector2f Uv(int chart, const Eigen::Vector2f& point_m) const;

  // Fills every texture (RGB), in parallel over rows with `num_threads`
  // threads (0 = all cores); texels outside every chart get `background`.
  std::vector<mesh::ImageU8> Render(int num_threads, const Rgb& background = Rgb(0.5f, 0.5f, 0.5f)) const;

  int num_textures() const { return static_cast<int>(texture_sizes_.size()); }
  int num_charts() const { return static_cast<int>(charts_.size()); }
  const Chart& chart(int id) const { return charts_[id]; }
  // Width and height of texture `texture` in texels (after Pack).
  Eigen::Vector2i texture_size(int texture) const { return texture_sizes_[texture]; }
  uint64_t TotalTexels() const;

 private:
  std::vector<Chart> charts_;
  std::vector<Eigen::Vector2i> texture_sizes_;
  bool packed_ = false;
};

// sRGB float [0, 1] to 8-bit, clamped and rounded.
uint8_t ToU8(float value);

}  // namespace meshloc::synth
