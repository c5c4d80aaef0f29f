#include "librender/texture.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "libmesh/error.h"

namespace meshloc::render {
namespace {

mesh::ImageU8 ToRgb(const mesh::ImageU8& image, const std::string& source) {
  ThrowUnless(image.width > 0 && image.height > 0, {source}, "texture image is empty");
  ThrowUnless(image.channels >= 1 && image.channels <= 4,
              {source},
              "texture has " + std::to_string(image.channels) + " channels, expected 1 to 4");
  mesh::ImageU8 rgb(image.width, image.height, 3);
  const bool gray = image.channels <= 2;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      for (int c = 0; c < 3; ++c) rgb.at(x, y, c) = image.at(x, y, gray ? 0 : c);
    }
  }
  return rgb;
}

// One level down: each texel averages the (up to) 2x2 texels above it; an odd
// last row / column is clamped, so every source texel contributes.
mesh::ImageU8 Downsample(const mesh::ImageU8& src) {
  const int w = std::max(1, src.width / 2);
  const int h = std::max(1, src.height / 2);
  mesh::ImageU8 dst(w, h, 3);
  for (int y = 0; y < h; ++y) {
    const int y0 = std::min(2 * y, src.height - 1);
    const int y1 = std::min(2 * y + 1, src.height - 1);
    for (int x = 0; x < w; ++x) {
      const int x0 = std::min(2 * x, src.width - 1);
      const int x1 = std::min(2 * x + 1, src.width - 1);
      for (int c = 0; c < 3; ++c) {
        const int sum = src.at(x0, y0, c) + src.at(x1, y0, c) + src.at(x0, y1, c) + src.at(x1, y1, c);
        dst.at(x, y, c) = static_cast<uint8_t>((sum + 2) / 4);
      }
    }
  }
  return dst;
}

int Wrap(int i, int n) {
  const int r = i % n;
  return r < 0 ? r + n : r;
}

}  // namespace

MipTexture MipTexture::FromImage(const mesh::ImageU8& image, const std::string& source) {
  MipTexture texture;
  texture.levels_.push_back(ToRgb(image, source));
  while (texture.levels_.back().width > 1 || texture.levels_.back().height > 1) {
    texture.levels_.push_back(Downsample(texture.levels_.back()));
  }
  return texture;
}

Eigen::Vector3f MipTexture::SampleLevel(int level, float u, float v) const {
  const mesh::ImageU8& img = levels_[level];
  // Texel centres sit at half-integers; v is up, rows go down.
  const float x = u * img.width - 0.5f;
  const float y = (1.0f - v) * img.height - 0.5f;
  const float fx0 = std::floor(x);
  const float fy0 = std::floor(y);
  const float ax = x - fx0;
  const float ay = y - fy0;
  const int x0 = Wrap(static_cast<int>(fx0), img.width);
  const int y0 = Wrap(static_cast<int>(fy0), img.height);
  const int x1 = x0 + 1 == img.width ? 0 : x0 + 1;
  const int y1 = y0 + 1 == img.height ? 0 : y0 + 1;
  const uint8_t* p00 = &img.at(x0, y0, 0);
  const uint8_t* p10 = &img.at(x1, y0, 0);
  const uint8_t* p01 = &img.at(x0, y1, 0);
  const uint8_t* p11 = &img.at(x1, y1, 0);
  Eigen::Vector3f out;
  for (int c = 0; c < 3; ++c) {
    const float top = p00[c] + ax * (p10[c] - p00[c]);
    const float bottom = p01[c] + ax * (p11[c] - p01[c]);
    out[c] = top + ay * (bottom - top);
  }
  return out;
}

Eigen::Vector3f MipTexture::Sample(float u, float v, float footprint_texels) const {
  if (!std::isfinite(u) || !std::isfinite(v)) return Eigen::Vector3f::Zero();
  const float lod = footprint_texels > 1.0f ? std::log2(footprint_texels) : 0.0f;
  const float max_level = static_cast<float>(levels_.size() - 1);
  if (!(lod > 0.0f)) return SampleLevel(0, u, v);
  if (lod >= max_level) return SampleLevel(static_cast<int>(max_level), u, v);
  const int l0 = static_cast<int>(lod);
  const float a = lod - static_cast<float>(l0);
  return (1.0f - a) * SampleLevel(l0, u, v) + a * SampleLevel(l0 + 1, u, v);
}

size_t MipTexture::MemoryBytes() const {
  size_t bytes = 0;
  for (const auto& level : levels_) bytes += level.pixels.size();
  return bytes;
}

std::vector<MipTexture> LoadTextures(const mesh::Mesh& mesh, const std::string& base_dir) {
  std::vector<MipTexture> textures;
  textures.reserve(mesh.textures.size());
  for (const mesh::TextureRef& ref : mesh.textures) {
    std::filesystem::path path(ref.path);
    if (path.is_relative()) path = std::filesystem::path(base_dir) / path;
    textures.push_back(MipTexture::FromImage(mesh::ReadImageU8(path.string()), path.string()));
  }
  return textures;
}

}  // namespace meshloc::render
