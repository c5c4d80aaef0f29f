// Images through OpenImageIO (PNG, JPEG, PGM/PPM, EXR, TIFF, ...).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace meshloc::mesh {

// Interleaved pixels, row-major from the top-left, `channels` per pixel.
template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<T> pixels;  // width * height * channels

  Image() = default;
  Image(int w, int h, int c, T fill = T{}) : width(w), height(h), channels(c), pixels(size_t(w) * h * c, fill) {}
  T& at(int x, int y, int c) { return pixels[(size_t(y) * width + x) * channels + c]; }
  const T& at(int x, int y, int c) const { return pixels[(size_t(y) * width + x) * channels + c]; }
};

using ImageU8 = Image<uint8_t>;
using ImageF = Image<float>;

// 8-bit read converts from the file's type (16-bit PNG, float EXR clamped);
// float read keeps values as stored (8-bit files map to [0,1]).
ImageU8 ReadImageU8(const std::string& path);
ImageF ReadImageF(const std::string& path);
// Just the size and channel count, without decoding the pixels.
void ReadImageSize(const std::string& path, int* width, int* height, int* channels);

// Format chosen by extension; written atomically. `jpeg_quality` in 1..100.
void WriteImage(const ImageU8& image, const std::string& path, int jpeg_quality = 95);
void WriteImage(const ImageF& image, const std::string& path);

}  // namespace meshloc::mesh
