#include "libsynth/building.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>

namespace meshloc::synth {
namespace {

using Eigen::Vector2f;
using Eigen::Vector3f;

constexpr float kRoofThickness = 0.18f;  // vertical thickness of the roof slab, metres

Rgb JitterColor(SceneRng& rng, const Rgb& c, float amount) {
  const float common = 1.0f + amount * rng.Uniform(-1.0f, 1.0f);
  Rgb out = c * common;
  for (int k = 0; k < 3; ++k) out[k] *= 1.0f + 0.4f * amount * rng.Uniform(-1.0f, 1.0f);
  return out;
}

template <size_t N>
Rgb Pick(SceneRng& rng, const std::array<Rgb, N>& palette) {
  return palette[static_cast<size_t>(rng.Int(0, static_cast<int>(N) - 1))];
}

const std::array<Rgb, 10> kPlasterColors = {{{0.90f, 0.85f, 0.72f},
                                             {0.86f, 0.72f, 0.48f},
                                             {0.88f, 0.72f, 0.66f},
                                             {0.76f, 0.80f, 0.82f},
                                             {0.76f, 0.85f, 0.76f},
                                             {0.92f, 0.91f, 0.87f},
                                             {0.80f, 0.52f, 0.40f},
                                             {0.93f, 0.83f, 0.52f},
                                             {0.70f, 0.62f, 0.70f},
                                             {0.62f, 0.70f, 0.60f}}};
const std::array<Rgb, 6> kBrickColors = {{{0.56f, 0.26f, 0.18f},
                                          {0.45f, 0.20f, 0.15f},
                                          {0.70f, 0.42f, 0.26f},
                                          {0.78f, 0.66f, 0.46f},
                                          {0.50f, 0.34f, 0.26f},
                                          {0.62f, 0.30f, 0.22f}}};
const std::array<Rgb, 5> kStoneColors = {{{0.80f, 0.77f, 0.70f},
                                          {0.68f, 0.66f, 0.62f},
                                          {0.78f, 0.70f, 0.58f},
                                          {0.60f, 0.58f, 0.56f},
                                          {0.86f, 0.84f, 0.80f}}};
const std::array<Rgb, 6> kFrameColors = {{{0.93f, 0.93f, 0.90f},
                                          {0.18f, 0.30f, 0.22f},
                                          {0.36f, 0.24f, 0.16f},
                                          {0.22f, 0.23f, 0.25f},
                                          {0.86f, 0.80f, 0.66f},
                                          {0.45f, 0.12f, 0.10f}}};
const std::array<Rgb, 6> kDoorColors = {{{0.40f, 0.25f, 0.15f},
                                         {0.20f, 0.35f, 0.25f},
                                         {0.50f, 0.15f, 0.12f},
                                         {0.20f, 0.25f, 0.42f},
                                         {0.30f, 0.20f, 0.12f},
                                         {0.55f, 0.42f, 0.25f}}};
const std::array<Rgb, 6> kSignColors = {{{0.55f, 0.08f, 0.08f},
                                         {0.08f, 0.25f, 0.45f},
                                         {0.10f, 0.35f, 0.20f},
                                         {0.15f, 0.15f, 0.15f},
                                         {0.85f, 0.65f, 0.15f},
                                         {0.45f, 0.15f, 0.40f}}};

// The procedural facade: wall materials, painted window and door contents,
// surrounds, shutters, shop signs and weathering, in facade coordinates
// (surface x = offset + s, y = h).
class FacadePainter : public SurfacePainter {
 public:
  FacadePainter(const BuildingSpec& spec, int facade, float offset)
      : openings_(spec.openings[facade]),
        wall_(spec.wall),
        ground_floor_(spec.ground_floor),
        trim_(spec.trim),
        frame_(spec.frame_material),
        glass_(spec.glass),
        door_(spec.door),
        shutter_color_(spec.shutter_color),
        sign_color_(spec.sign_color),
        offset_(offset),
        length_(spec.FacadeLength(facade)),
        ground_floor_m_(spec.ground_floor_m),
        weathering_(spec.weathering),
        shutters_(spec.shutters),
        sign_(spec.shops && facade == 0),
        seed_(Hash(spec.seed, facade, 4242)) {}

  Rgb Paint(float x, float y) const override {
    const float s = x - offset_;
    const float h = y;
    for (const Opening& o : openings_) {
      if (s >= o.s0 && s <= o.s1 && h >= o.h0 && h <= o.h1) return OpeningColor(o, s - o.s0, h - o.h0, x, y);
    }
    Rgb c = Base(x, y, s, h);
    for (const Opening& o : openings_) {
      const float w = o.s1 - o.s0;
      if (o.kind == Opening::Kind::kWindow && shutters_ && h >= o.h0 && h <= o.h1 &&
          ((s >= o.s0 - 0.5f * w && s < o.s0) || (s > o.s1 && s <= o.s1 + 0.5f * w))) {
        return Shutter(o, s, h, x, y);
      }
      // Stone surround on the sides and the top (the sill sits below).
      constexpr float kSurround = 0.12f;
      if (s >= o.s0 - kSurround && s <= o.s1 + kSurround && h >= o.h0 && h <= o.h1 + 1.4f * kSurround &&
          o.kind != Opening::Kind::kShop) {
        c = trim_.Eval(x, y);
        if (h > o.h1 + 1.2f * kSurround || s < o.s0 - 0.9f * kSurround || s > o.s1 + 0.9f * kSurround) c *= 0.8f;
      }
      // Rain runs off the sill and leaves a stain below it.
      if (o.h0 > 0.5f && s > o.s0 + 0.05f && s < o.s1 - 0.05f && h < o.h0 && h > o.h0 - 1.8f) {
        const float fade = 1.0f - (o.h0 - h) / 1.8f;
        const float streak = std::max(0.0f, 0.5f + Fbm(o.seed, x * 7.0f, y * 0.6f, 2));
        c *= 1.0f - weathering_ * 0.35f * fade * streak;
      }
    }
    return c;
  }

 private:
  Rgb Base(float x, float y, float s, float h) const {
    if (sign_ && h > ground_floor_m_ - 0.85f && h < ground_floor_m_ - 0.25f && s > 0.4f && s < length_ - 0.4f) {
      return Sign(s - 0.4f, h - (ground_floor_m_ - 0.85f), x, y);
    }
    Rgb c;
    if (h < ground_floor_m_) {
      c = ground_floor_.Eval(x, y);
      if (h < 0.55f) c *= 0.78f;  // plinth
    } else {
      c = wall_.Eval(x, y);
    }
    // Splashes and dirt near the ground.
    if (h < 1.2f) c *= 1.0f - 0.3f * weathering_ * (1.2f - h) * (0.6f + 0.4f * Fbm(seed_ + 1, x * 3.0f, y * 3.0f, 3));
    return c;
  }

  Rgb OpeningColor(const Opening& o, float a, float b, float x, float y) const {
    const float w = o.s1 - o.s0;
    const float hgt = o.h1 - o.h0;
    const uint64_t h = o.seed;
    if (o.kind == Opening::Kind::kDoor) {
      constexpr float kFrame = 0.08f;
      if (a < kFrame || a > w - kFrame || b > hgt - kFrame) return frame_.Eval(x, y) * 0.9f;
      // Panels: 2 columns x 3 rows with darker borders; a glass light on top.
      const float pa = (a - kFrame) / (w - 2 * kFrame);
      const float pb = b / (hgt - kFrame);
      if (pb > 0.78f && pb < 0.96f && pa > 0.1f && pa < 0.9f) return glass_.Eval(x, y) * 0.8f;
      Rgb c = door_.Eval(x, y);
      const float fa = std::fmod(pa * 2.0f, 1.0f);
      const float fb = std::fmod(pb * 3.0f / 0.78f, 1.0f);
      if (pb < 0.78f && (fa < 0.12f || fa > 0.88f || fb < 0.08f || fb > 0.92f)) c *= 0.75f;
      if (std::abs(pa - (HashToUnit(h) < 0.5f ? 0.1f : 0.9f)) < 0.02f && std::abs(pb - 0.42f) < 0.03f) {
        return Rgb(0.75f, 0.65f, 0.35f);  // brass handle
      }
      return c;
    }
    const float frame_w = o.kind == Opening::Kind::kShop ? 0.1f : 0.07f;
    if (a < frame_w || a > w - frame_w || b < frame_w || b > hgt - frame_w) return frame_.Eval(x, y);
    if (o.kind == Opening::Kind::kWindow) {
      if (std::abs(a - 0.5f * w) < 0.5f * frame_w) return frame_.Eval(x, y);
      if (std::abs(b - 0.7f * hgt) < 0.5f * frame_w) return frame_.Eval(x, y);
    }
    Rgb c = glass_.Eval(x, y);
    // What is behind the glass: curtains, blinds or shop goods.
    const float kind = HashToUnit(h);
    if (o.kind == Opening::Kind::kShop) {
      if (b < 0.45f * hgt) {
        const int64_t gx = static_cast<int64_t>(std::floor(a / 0.22f));
        const int64_t gy = static_cast<int64_t>(std::floor(b / 0.3f));
        const uint64_t g = Hash(h, gx, gy);
        if (HashToUnit(g) < 0.7f) {
          const Rgb goods(HashToUnit(Mix64(g)), HashToUnit(Mix64(g + 1)), HashToUnit(Mix64(g + 2)));
          c = 0.35f * c + 0.5f * goods;
        }
      }
      return c;
    }
    const Rgb fabric(0.5f + 0.45f * HashToUnit(Mix64(h)),
                     0.45f + 0.45f * HashToUnit(Mix64(h + 1)),
                     0.4f + 0.45f * HashToUnit(Mix64(h + 2)));
    if (kind < 0.35f && (a < 0.25f * w || a > 0.75f * w)) {
      return fabric * (0.75f + 0.25f * std::sin(a * 70.0f));  // side curtains with folds
    }
    if (kind > 0.7f && b > (0.35f + 0.5f * HashToUnit(Mix64(h + 3))) * hgt) {
      return Rgb(0.85f, 0.83f, 0.78f) * (std::fmod(b, 0.04f) < 0.006f ? 0.7f : 1.0f);  // blind
    }
    return c;
  }

  Rgb Shutter(const Opening& o, float s, float h, float x, float y) const {
    const float w = o.s1 - o.s0;
    const float left = s < o.s0 ? o.s0 - 0.5f * w : o.s1;
    const float a = s - left;
    if (a < 0.04f || a > 0.5f * w - 0.04f || h - o.h0 < 0.04f || o.h1 - h < 0.04f) return shutter_color_ * 0.8f;
    const float slat = std::fmod(h - o.h0, 0.045f) / 0.045f;
    Rgb c = shutter_color_ * (0.75f + 0.35f * slat);
    c *= 1.0f + 0.1f * Fbm(o.seed + 5, x * 10.0f, y * 10.0f, 2);
    return c;
  }

  // A painted shop sign with blocky letters (5 x 7 glyphs from a hash).
  Rgb Sign(float a, float b, float x, float y) const {
    Rgb c = sign_color_ * (1.0f + 0.08f * Fbm(seed_ + 2, x * 4.0f, y * 4.0f, 2));
    constexpr float kCharW = 0.32f, kCharH = 0.42f;
    const float b0 = 0.09f;
    if (b < b0 || b > b0 + kCharH) return c;
    const int64_t ch = static_cast<int64_t>(std::floor(a / kCharW));
    const float ca = a / kCharW - static_cast<float>(ch);
    const int col = static_cast<int>(ca * 6.0f);
    const int row = static_cast<int>((b - b0) / kCharH * 7.0f);
    if (col >= 5 || row >= 7) return c;
    const uint64_t glyph = Hash(seed_ + 3, ch / 7, ch);
    if (ch % 7 == 6) return c;  // word gaps
    if (((glyph >> (row * 5 + col)) & 1u) != 0 && HashToUnit(Mix64(glyph)) < 0.97f) return Rgb(0.95f, 0.88f, 0.6f);
    return c;
  }

  std::vector<Opening> openings_;
  Material wall_, ground_floor_, trim_, frame_, glass_, door_;
  Rgb shutter_color_, sign_color_;
  float offset_, length_, ground_floor_m_, weathering_;
  bool shutters_, sign_;
  uint64_t seed_;
};

struct RoofPlane {
  std::vector<Vector3f> corners;  // local, counter-clockwise from above; edge 0 is the eave
  bool verges = false;            // edges 1 and 3 are gable verges
};

}  // namespace

float BuildingSpec::RoofHeight(float x, float y) const {
  float d;
  if (roof == RoofKind::kHipped) {
    d = std::min(std::min(x, width - x), std::min(y, depth - y));
  } else if (ridge_along_x) {
    d = std::min(y, depth - y);
  } else {
    d = std::min(x, width - x);
  }
  return wall_height_m + d * roof_slope;
}

BuildingSpec RandomBuilding(uint64_t seed, uint64_t stream, const Frame& frame, float width, float depth) {
  SceneRng rng(seed, stream);
  BuildingSpec b;
  b.seed = Hash(seed, static_cast<int64_t>(stream), 99);
  b.frame = frame;
  b.width = width;
  b.depth = depth;
  b.ground_floor_m = rng.Uniform(3.6f, 4.6f);
  b.storey_m = rng.Uniform(2.9f, 3.5f);
  b.upper_storeys = rng.Int(1, 4);
  b.wall_height_m = b.ground_floor_m + static_cast<float>(b.upper_storeys) * b.storey_m + rng.Uniform(0.7f, 1.1f);
  b.roof = rng.Bernoulli(0.6f) ? RoofKind::kGabled : RoofKind::kHipped;
  b.ridge_along_x = b.roof == RoofKind::kGabled ? rng.Bernoulli(0.7f) : width >= depth;
  const float span = b.roof == RoofKind::kHipped ? std::min(width, depth) : (b.ridge_along_x ? depth : width);
  b.roof_slope = std::tan(rng.Uniform(28.0f, 48.0f) * std::numbers::pi_v<float> / 180.0f);
  b.roof_slope = std::min(b.roof_slope, 6.5f / (0.5f * span));
  b.overhang_m = rng.Uniform(0.35f, 0.6f);
  b.string_courses = rng.Bernoulli(0.5f);
  b.weathering = rng.Uniform(0.2f, 0.9f);
  b.shops = rng.Bernoulli(0.45f);

  auto material = [&](MaterialKind kind, const Rgb& a, const Rgb& c, float scale) {
    Material m;
    m.kind = kind;
    m.color_a = a;
    m.color_b = c;
    m.scale = scale;
    m.weathering = b.weathering;
    m.seed = Mix64(b.seed + static_cast<uint64_t>(rng.Int(0, 1 << 30)));
    return m;
  };
  const Rgb mortar = JitterColor(rng, Rgb(0.72f, 0.70f, 0.65f), 0.08f);
  const Rgb stone = JitterColor(rng, Pick(rng, kStoneColors), 0.05f);
  const float wall_kind = rng.Uniform();
  if (wall_kind < 0.35f) {
    b.wall = material(
        MaterialKind::kBrick, JitterColor(rng, Pick(rng, kBrickColors), 0.06f), mortar, rng.Uniform(0.9f, 1.1f));
  } else if (wall_kind < 0.85f) {
    b.wall = material(MaterialKind::kPlaster,
                      JitterColor(rng, Pick(rng, kPlasterColors), 0.05f),
                      JitterColor(rng, Pick(rng, kBrickColors), 0.05f),
                      1.0f);
    b.shutters = rng.Bernoulli(0.45f);
  } else {
    b.wall = material(MaterialKind::kAshlar, stone, stone * 0.7f, rng.Uniform(0.8f, 1.2f));
  }
  b.ground_floor = rng.Bernoulli(0.5f)
                       ? material(MaterialKind::kAshlar, stone * 0.92f, stone * 0.6f, rng.Uniform(0.9f, 1.3f))
                       : b.wall;
  b.trim = material(MaterialKind::kStone, JitterColor(rng, Pick(rng, kStoneColors), 0.04f), stone * 0.8f, 1.0f);
  b.roof_material = rng.Bernoulli(0.7f) ? material(MaterialKind::kRoofTiles,
                                                   JitterColor(rng, Rgb(0.58f, 0.28f, 0.18f), 0.12f),
                                                   Rgb(0.33f, 0.38f, 0.2f),
                                                   rng.Uniform(0.9f, 1.1f))
                                        : material(MaterialKind::kSlate,
                                                   JitterColor(rng, Rgb(0.30f, 0.32f, 0.37f), 0.1f),
                                                   Rgb(0.3f, 0.36f, 0.22f),
                                                   rng.Uniform(0.9f, 1.1f));
  b.frame_material = material(MaterialKind::kWood, Pick(rng, kFrameColors), Pick(rng, kFrameColors) * 0.7f, 1.0f);
  b.frame_material.weathering *= 0.3f;
  b.glass = material(MaterialKind::kGlass, JitterColor(rng, Rgb(0.22f, 0.27f, 0.32f), 0.15f), Rgb::Zero(), 1.0f);
  b.door =
      material(MaterialKind::kWood, JitterColor(rng, Pick(rng, kDoorColors), 0.08f), Rgb(0.1f, 0.08f, 0.06f), 1.0f);
  b.chimney = rng.Bernoulli(0.6f)
                  ? material(MaterialKind::kBrick, JitterColor(rng, Pick(rng, kBrickColors), 0.05f), mortar, 1.0f)
                  : b.wall;
  b.shutter_color = JitterColor(rng, Pick(rng, kFrameColors), 0.05f);
  b.sign_color = Pick(rng, kSignColors);

  // Openings: bays of equal width, windows centred in them, aligned
  // across the storeys.
  const float bay = rng.Uniform(2.4f, 3.4f);
  const float window_w = rng.Uniform(0.9f, std::min(1.4f, bay - 0.9f));
  const float sill = rng.Uniform(0.8f, 1.0f);
  const float window_h = rng.Uniform(1.3f, std::min(1.9f, b.storey_m - sill - 0.45f));
  const float recess = rng.Uniform(0.12f, 0.28f);
  for (int f = 0; f < 4; ++f) {
    const float length = b.FacadeLength(f);
    const int bays = std::max(1, static_cast<int>(std::floor((length - 0.8f) / bay)));
    const float margin = 0.5f * (length - static_cast<float>(bays) * bay);
    const int door_bay = f == 0 || rng.Bernoulli(0.3f) ? rng.Int(0, bays - 1) : -1;
    std::vector<Opening>& list = b.openings[f];
    for (int i = 0; i < bays; ++i) {
      const float center = margin + (static_cast<float>(i) + 0.5f) * bay;
      Opening o;
      o.seed = Hash(b.seed, f, i, 1);
      o.depth = recess;
      if (i == door_bay) {
        const float w = rng.Uniform(1.1f, std::min(1.8f, bay - 0.5f));
        o.kind = Opening::Kind::kDoor;
        o.s0 = center - 0.5f * w;
        o.s1 = center + 0.5f * w;
        o.h0 = 0.0f;
        o.h1 = std::min(rng.Uniform(2.3f, 2.8f), b.ground_floor_m - 0.45f);
        o.depth = recess + 0.1f;
      } else if (b.shops && f == 0) {
        const float w = bay - rng.Uniform(0.5f, 0.9f);
        o.kind = Opening::Kind::kShop;
        o.s0 = center - 0.5f * w;
        o.s1 = center + 0.5f * w;
        o.h0 = rng.Uniform(0.4f, 0.6f);
        o.h1 = b.ground_floor_m - 1.0f;
      } else {
        o.s0 = center - 0.5f * window_w;
        o.s1 = center + 0.5f * window_w;
        o.h0 = rng.Uniform(0.95f, 1.1f);
        o.h1 = std::min(o.h0 + window_h + 0.2f, b.ground_floor_m - 1.0f);
      }
      list.push_back(o);
      for (int k = 0; k < b.upper_storeys; ++k) {
        const float floor = b.ground_floor_m + static_cast<float>(k) * b.storey_m;
        if (rng.Bernoulli(0.04f)) continue;  // a blind window
        Opening w;
        w.seed = Hash(b.seed, f, i, 2 + k);
        w.depth = recess;
        w.s0 = center - 0.5f * window_w;
        w.s1 = center + 0.5f * window_w;
        w.h0 = floor + sill;
        w.h1 = w.h0 + window_h;
        list.push_back(w);
      }
    }
  }
  const int chimneys = rng.Int(1, 3);
  for (int k = 0; k < chimneys; ++k) {
    const float side = rng.Uniform(0.5f, 0.85f);
    b.chimneys.emplace_back(
        rng.Uniform(1.0f, width - 1.0f), rng.Uniform(1.0f, depth - 1.0f), side, rng.Uniform(0.8f, 1.6f));
  }
  return b;
}

void EmitBuilding(const BuildingSpec& b, int texture, float texel_m, MeshBuilder* builder) {
  TextureAtlas& atlas = builder->atlas();
  const Frame& F = b.frame;
  const float W = b.width, D = b.depth, H = b.wall_height_m, k = b.roof_slope, o = b.overhang_m;
  const float offset_base = static_cast<float>(b.seed % 997) * 1.7f;
  auto trim_painter = std::make_shared<MaterialPainter>(b.trim);
  auto wall_painter = std::make_shared<MaterialPainter>(b.wall);
  // Shared charts for the small repeated parts: window reveals and sills.
  const int reveal_chart =
      atlas.AddChart(texture, Vector2f(offset_base + 900.0f, 0.0f), Vector2f(3.6f, 3.6f), texel_m, wall_painter);
  const int sill_chart =
      atlas.AddChart(texture, Vector2f(offset_base + 950.0f, 0.0f), Vector2f(2.0f, 2.0f), texel_m, trim_painter);

  const std::array<Vector2f, 4> start = {Vector2f(0, 0), Vector2f(W, 0), Vector2f(W, D), Vector2f(0, D)};
  const std::array<Vector2f, 4> dir = {Vector2f(1, 0), Vector2f(0, 1), Vector2f(-1, 0), Vector2f(0, -1)};
  // Ledges: (bottom, top, protrusion, only on eave facades).
  struct Ledge {
    float h0, h1, protrusion;
    bool eaves_only;
  };
  std::vector<Ledge> ledges = {{b.ground_floor_m - 0.05f, b.ground_floor_m + 0.17f, 0.09f, false}};
  if (b.string_courses) {
    for (int s = 1; s < b.upper_storeys; ++s) {
      const float floor = b.ground_floor_m + static_cast<float>(s) * b.storey_m;
      ledges.push_back({floor - 0.04f, floor + 0.12f, 0.06f, false});
    }
  }
  // A two-tier cornice just below the eave's soffit.
  const float p2 = std::min(0.25f, o - 0.08f);
  const float c0 = H - p2 * k - kRoofThickness - 0.42f;
  ledges.push_back({c0, c0 + 0.2f, 0.1f, true});
  ledges.push_back({c0 + 0.2f, c0 + 0.38f, p2, true});

  for (int f = 0; f < 4; ++f) {
    const float L = b.FacadeLength(f);
    const bool gable = b.IsGable(f);
    const float apex = gable ? 0.5f * L * k : 0.0f;
    // The front faces the square at full resolution; the sides are mostly
    // seen at an angle or hidden by a neighbour, the back only through gaps.
    const float texel = f == 0 ? texel_m : (f == 2 ? 3.0f * texel_m : 1.5f * texel_m);
    const Vector3f origin = F(start[f].x(), start[f].y(), 0.0f);
    const Vector3f axis_s = F.x * dir[f].x() + F.y * dir[f].y();
    const Vector3f up = F.z;
    const Vector3f normal = axis_s.cross(up);
    const float offset = offset_base + 173.0f * static_cast<float>(f);
    const auto painter = std::make_shared<FacadePainter>(b, f, offset);
    const int chart = atlas.AddChart(texture, Vector2f(offset, 0.0f), Vector2f(L, H + apex), texel, painter);
    const std::vector<Opening>& openings = b.openings[f];

    std::vector<float> s_breaks = {0.0f, L}, t_breaks = {0.0f, H};
    for (const Opening& op : openings) {
      s_breaks.insert(s_breaks.end(), {op.s0, op.s1});
      t_breaks.insert(t_breaks.end(), {op.h0, op.h1});
    }
    std::sort(s_breaks.begin(), s_breaks.end());
    s_breaks.erase(std::unique(s_breaks.begin(), s_breaks.end()), s_breaks.end());
    std::sort(t_breaks.begin(), t_breaks.end());
    t_breaks.erase(std::unique(t_breaks.begin(), t_breaks.end()), t_breaks.end());
    builder->AddGrid(
        origin,
        axis_s,
        up,
        s_breaks,
        t_breaks,
        [&](int i, int j) {
          const float s = 0.5f * (s_breaks[i] + s_breaks[i + 1]);
          const float h = 0.5f * (t_breaks[j] + t_breaks[j + 1]);
          for (const Opening& op : openings) {
            if (s > op.s0 && s < op.s1 && h > op.h0 && h < op.h1) return false;
          }
          return true;
        },
        chart,
        Vector2f(offset, 0.0f));
    if (gable) {
      builder->AddTriangle(
          {origin + H * up, origin + L * axis_s + H * up, origin + 0.5f * L * axis_s + (H + apex) * up},
          {Vector2f(offset, H), Vector2f(offset + L, H), Vector2f(offset + 0.5f * L, H + apex)},
          chart);
    }

    // Openings: the pane (or door) recessed behind the wall, four reveals,
    // and a sill under every window.
    auto P = [&](float s, float h, float d) { return Vector3f(origin + s * axis_s + h * up - d * normal); };
    const Vector2f rv = atlas.chart(reveal_chart).origin_m;
    for (const Opening& op : openings) {
      const float d = op.depth;
      builder->AddQuad({P(op.s0, op.h0, d), P(op.s1, op.h0, d), P(op.s1, op.h1, d), P(op.s0, op.h1, d)},
                       {Vector2f(offset + op.s0, op.h0),
                        Vector2f(offset + op.s1, op.h0),
                        Vector2f(offset + op.s1, op.h1),
                        Vector2f(offset + op.s0, op.h1)},
                       chart);
      const float w = op.s1 - op.s0, h = op.h1 - op.h0;
      auto reveal = [&](const std::array<Vector3f, 4>& q, float len, float shift) {
        const Vector2f a = rv + Vector2f(0.0f, shift);
        builder->AddQuad(q, {a, a + Vector2f(len, 0), a + Vector2f(len, d), a + Vector2f(0, d)}, reveal_chart);
      };
      if (op.h0 > 0.0f)
        reveal({P(op.s0, op.h0, 0), P(op.s1, op.h0, 0), P(op.s1, op.h0, d), P(op.s0, op.h0, d)}, w, 0.0f);
      reveal({P(op.s0, op.h1, d), P(op.s1, op.h1, d), P(op.s1, op.h1, 0), P(op.s0, op.h1, 0)}, w, 0.5f);
      reveal({P(op.s0, op.h0, 0), P(op.s0, op.h0, d), P(op.s0, op.h1, d), P(op.s0, op.h1, 0)}, h, 1.0f);
      reveal({P(op.s1, op.h0, d), P(op.s1, op.h0, 0), P(op.s1, op.h1, 0), P(op.s1, op.h1, d)}, h, 1.5f);
      if (op.kind == Opening::Kind::kWindow && op.h0 > 0.3f) {
        const Frame facade_frame{origin, axis_s, -normal, up};
        builder->AddBoxOnChart(facade_frame,
                               Vector3f(op.s0 - 0.06f, -0.07f, op.h0 - 0.07f),
                               Vector3f(op.s1 + 0.06f, 0.0f, op.h0),
                               0x37u,
                               sill_chart);
      }
    }

    // Ledges along the facade, each extended past the facade's end corner
    // so that the corner is filled by exactly one of the two facades; where
    // the previous facade has no such ledge it also starts past the corner.
    const Frame facade_frame{origin, axis_s, -normal, up};
    const int prev = (f + 3) % 4;
    for (size_t i = 0; i < ledges.size(); ++i) {
      const Ledge& l = ledges[i];
      if (l.eaves_only && gable) continue;
      const bool prev_has = !(l.eaves_only && b.IsGable(prev));
      const float p = l.protrusion;
      const float s_start = prev_has ? 0.0f : -p;
      const unsigned mask = 0x36u | (prev_has ? 0u : 0x01u);
      builder->AddBox(facade_frame,
                      Vector3f(s_start, -p, l.h0),
                      Vector3f(L + p, 0.0f, l.h1),
                      mask,
                      texture,
                      texel,
                      trim_painter,
                      Vector2f(offset + 60.0f * static_cast<float>(i), 500.0f));
    }
  }

  // Roof: planes of the top surface (edge 0 of each is an eave), a slab
  // underside, fascia boards along the eaves and verges, and a ridge cap.
  const float ze = H - o * k;
  std::vector<RoofPlane> planes;
  Vector3f ridge_lo, ridge_hi;
  if (b.roof == RoofKind::kGabled && b.ridge_along_x) {
    const float zr = H + 0.5f * D * k;
    planes.push_back(
        {{Vector3f(-o, -o, ze), Vector3f(W + o, -o, ze), Vector3f(W + o, 0.5f * D, zr), Vector3f(-o, 0.5f * D, zr)},
         true});
    planes.push_back({{Vector3f(W + o, D + o, ze),
                       Vector3f(-o, D + o, ze),
                       Vector3f(-o, 0.5f * D, zr),
                       Vector3f(W + o, 0.5f * D, zr)},
                      true});
    ridge_lo = Vector3f(-o, 0.5f * D - 0.12f, zr - 0.1f);
    ridge_hi = Vector3f(W + o, 0.5f * D + 0.12f, zr + 0.1f);
  } else if (b.roof == RoofKind::kGabled) {
    const float zr = H + 0.5f * W * k;
    planes.push_back({{Vector3f(W + o, -o, ze),
                       Vector3f(W + o, D + o, ze),
                       Vector3f(0.5f * W, D + o, zr),
                       Vector3f(0.5f * W, -o, zr)},
                      true});
    planes.push_back(
        {{Vector3f(-o, D + o, ze), Vector3f(-o, -o, ze), Vector3f(0.5f * W, -o, zr), Vector3f(0.5f * W, D + o, zr)},
         true});
    ridge_lo = Vector3f(0.5f * W - 0.12f, -o, zr - 0.1f);
    ridge_hi = Vector3f(0.5f * W + 0.12f, D + o, zr + 0.1f);
  } else {
    const Vector3f e0(-o, -o, ze), e1(W + o, -o, ze), e2(W + o, D + o, ze), e3(-o, D + o, ze);
    if (W >= D) {
      const float zr = H + 0.5f * D * k;
      const Vector3f r0(0.5f * D, 0.5f * D, zr), r1(W - 0.5f * D, 0.5f * D, zr);
      planes = {{{e0, e1, r1, r0}, false}, {{e1, e2, r1}, false}, {{e2, e3, r0, r1}, false}, {{e3, e0, r0}, false}};
      ridge_lo = Vector3f(r0.x(), r0.y() - 0.12f, zr - 0.1f);
      ridge_hi = Vector3f(r1.x(), r1.y() + 0.12f, zr + 0.1f);
    } else {
      const float zr = H + 0.5f * W * k;
      const Vector3f r0(0.5f * W, 0.5f * W, zr), r1(0.5f * W, D - 0.5f * W, zr);
      planes = {{{e0, e1, r0}, false}, {{e1, e2, r1, r0}, false}, {{e2, e3, r1}, false}, {{e3, e0, r0, r1}, false}};
      ridge_lo = Vector3f(r0.x() - 0.12f, r0.y(), zr - 0.1f);
      ridge_hi = Vector3f(r1.x() + 0.12f, r1.y(), zr + 0.1f);
    }
  }
  auto roof_painter = std::make_shared<MaterialPainter>(b.roof_material);
  auto fascia_painter = std::make_shared<MaterialPainter>(b.frame_material);
  const float roof_texel = 2.0f * texel_m;  // seen from below at grazing angles
  const Vector3f down(0.0f, 0.0f, -kRoofThickness);
  for (size_t i = 0; i < planes.size(); ++i) {
    const std::vector<Vector3f>& c = planes[i].corners;
    const Vector3f ex = (c[1] - c[0]).normalized();
    const Vector3f n = (c[1] - c[0]).cross(c.back() - c[0]).normalized();
    const Vector3f ey = n.cross(ex);
    std::vector<Vector2f> m;
    Vector2f lo(1e9f, 1e9f), hi(-1e9f, -1e9f);
    for (const Vector3f& p : c) {
      m.emplace_back((p - c[0]).dot(ex), (p - c[0]).dot(ey));
      lo = lo.cwiseMin(m.back());
      hi = hi.cwiseMax(m.back());
    }
    const Vector2f shift = Vector2f(offset_base + 300.0f * static_cast<float>(i), 2000.0f) - lo;
    for (Vector2f& v : m) v += shift;
    const int chart =
        atlas.AddChart(texture, lo + shift, (hi - lo).cwiseMax(Vector2f(0.01f, 0.01f)), roof_texel, roof_painter);
    const int under_chart = atlas.AddChart(texture,
                                           lo + shift + Vector2f(0.0f, 100.0f),
                                           (hi - lo).cwiseMax(Vector2f(0.01f, 0.01f)),
                                           4.0f * texel_m,
                                           fascia_painter);
    std::vector<Vector3f> w;
    for (const Vector3f& p : c) w.push_back(F(p.x(), p.y(), p.z()));
    const Vector2f under(0.0f, 100.0f);
    if (c.size() == 4) {
      builder->AddQuad({w[0], w[1], w[2], w[3]}, {m[0], m[1], m[2], m[3]}, chart);
      builder->AddQuad({w[3] + F.z * down.z(), w[2] + F.z * down.z(), w[1] + F.z * down.z(), w[0] + F.z * down.z()},
                       {m[3] + under, m[2] + under, m[1] + under, m[0] + under},
                       under_chart,
                       false);
    } else {
      builder->AddTriangle({w[0], w[1], w[2]}, {m[0], m[1], m[2]}, chart);
      builder->AddTriangle({w[2] + F.z * down.z(), w[1] + F.z * down.z(), w[0] + F.z * down.z()},
                           {m[2] + under, m[1] + under, m[0] + under},
                           under_chart);
    }
    // Fascia boards under the eave and, on gables, the verges.
    auto board = [&](const Vector3f& a, const Vector3f& bb, float shift_y) {
      const float len = (bb - a).norm();
      const Vector2f base(offset_base + 300.0f * static_cast<float>(i), 3000.0f + shift_y);
      const int board_chart = atlas.AddChart(texture, base, Vector2f(len, kRoofThickness), texel_m, fascia_painter);
      builder->AddQuad(
          {a + F.z * down.z(), bb + F.z * down.z(), bb, a},
          {base, base + Vector2f(len, 0), base + Vector2f(len, kRoofThickness), base + Vector2f(0, kRoofThickness)},
          board_chart);
    };
    board(w[0], w[1], 0.0f);
    if (planes[i].verges) {
      board(w[1], w[2], 1.0f);
      board(w[3], w[0], 2.0f);
    }
  }
  builder->AddBox(
      F, ridge_lo, ridge_hi, 0x3Fu, texture, roof_texel, roof_painter, Vector2f(offset_base + 1500.0f, 0.0f));

  auto chimney_painter = std::make_shared<MaterialPainter>(b.chimney);
  for (size_t i = 0; i < b.chimneys.size(); ++i) {
    const Eigen::Vector4f& c = b.chimneys[i];
    const float half = 0.5f * c.z();
    float top = 0.0f;
    for (float dx : {-half, half}) {
      for (float dy : {-half, half}) top = std::max(top, b.RoofHeight(c.x() + dx, c.y() + dy));
    }
    top += c.w();
    const Vector2f mo(offset_base + 1600.0f + 20.0f * static_cast<float>(i), 0.0f);
    builder->AddBox(F,
                    Vector3f(c.x() - half, c.y() - half, H - 0.3f),
                    Vector3f(c.x() + half, c.y() + half, top),
                    0x2Fu,
                    texture,
                    texel_m,
                    chimney_painter,
                    mo);
    builder->AddBox(F,
                    Vector3f(c.x() - half - 0.06f, c.y() - half - 0.06f, top),
                    Vector3f(c.x() + half + 0.06f, c.y() + half + 0.06f, top + 0.1f),
                    0x3Fu,
                    texture,
                    texel_m,
                    trim_painter,
                    mo + Vector2f(0.0f, 10.0f));
  }
}

}  // namespace meshloc::synth
