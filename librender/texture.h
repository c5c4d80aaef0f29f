// Mip-mapped RGB textures for the `textured` renderer.
//
// Sampling is trilinear (bilinear within the two mip levels around the
// pixel's footprint, blended), so a minified texture is averaged instead of
// aliasing; the footprint comes from ray differentials (render.cc). Texture
// coordinates follow the Mesh convention (u right, v up) and wrap (repeat),
// like OpenGL's default GL_REPEAT.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "libmesh/image_io.h"
#include "libmesh/mesh.h"

namespace meshloc::render {

class MipTexture {
 public:
  // Gray, gray+alpha, RGB or RGBA (alpha ignored); throws meshloc::Error
  // naming `source` for an empty image or another channel count.
  static MipTexture FromImage(const mesh::ImageU8& image, const std::string& source = "");

  int width() const { return levels_.empty() ? 0 : levels_[0].width; }
  int height() const { return levels_.empty() ? 0 : levels_[0].height; }
  int num_levels() const { return static_cast<int>(levels_.size()); }
  const mesh::ImageU8& level(int i) const { return levels_[i]; }

  // RGB in [0, 255] at (u, v); `footprint_texels` is the side of a pixel's
  // footprint in level-0 texels (<= 1: magnified, plain bilinear).
  Eigen::Vector3f Sample(float u, float v, float footprint_texels) const;

  size_t MemoryBytes() const;

 private:
  Eigen::Vector3f SampleLevel(int level, float u, float v) const;

  std::vector<mesh::ImageU8> levels_;  // RGB, level 0 = full resolution, 2x2 box-filtered down to 1x1
};

// Loads every texture of `mesh` (TextureRef paths relative to `base_dir`
// unless absolute). Throws meshloc::Error naming the file that cannot be read.
std::vector<MipTexture> LoadTextures(const mesh::Mesh& mesh, const std::string& base_dir);

}  // namespace meshloc::render
