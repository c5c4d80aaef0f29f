#include "libmesh/image_io.h"

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <memory>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

// OpenImageIO reports errors as text, per object or (for open/create
// failures) per thread, often several lines (one per library layer); joined
// into one line so that a tool prints one line per error.
std::string Trimmed(const std::string& message) {
  std::string out;
  for (char c : message) {
    if (c == '\n') {
      if (!out.empty() && out.back() != ' ') out += "; ";
    } else {
      out += c;
    }
  }
  while (!out.empty() && (out.back() == ' ' || out.back() == ';')) out.pop_back();
  return out.empty() ? "unknown OpenImageIO error" : out;
}

std::unique_ptr<OIIO::ImageInput> OpenInput(const std::string& path) {
  const ErrorLocation where{path};
  std::error_code ec;
  ThrowUnless(std::filesystem::is_regular_file(path, ec), where, "no such image file");
  // Pixels stay as stored: without this OpenImageIO premultiplies color by
  // alpha on read (and divides on write), which is lossy for 8-bit data.
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path, &config);
  if (!in) throw Error(where, "cannot read image: " + Trimmed(OIIO::geterror()));
  const OIIO::ImageSpec& spec = in->spec();
  ThrowUnless(spec.width > 0 && spec.height > 0 && spec.nchannels > 0 && spec.depth == 1,
              where,
              "unsupported image layout " + std::to_string(spec.width) + "x" + std::to_string(spec.height) + "x" +
                  std::to_string(spec.depth) + " with " + std::to_string(spec.nchannels) + " channels");
  return in;
}

// Decodes subimage 0, converting to T's type on the fly (OpenImageIO scales
// integer types by their range: 65535 -> 255 -> 1.0, and clamps float to
// [0,1] when converting to uint8).
template <typename T>
Image<T> ReadImage(const std::string& path, OIIO::TypeDesc type) {
  auto in = OpenInput(path);
  const OIIO::ImageSpec& spec = in->spec();
  Image<T> image(spec.width, spec.height, spec.nchannels);
  const bool ok = in->read_image(/*subimage=*/0, /*miplevel=*/0, 0, spec.nchannels, type, image.pixels.data());
  if (!ok || in->has_error()) {
    throw Error({path}, "cannot decode image: " + Trimmed(in->geterror()));
  }
  in->close();
  return image;
}

template <typename T>
void CheckImage(const Image<T>& image, const std::string& path) {
  const ErrorLocation where{path};
  ThrowUnless(image.width > 0 && image.height > 0 && image.channels > 0,
              where,
              "cannot write an empty image (" + std::to_string(image.width) + "x" + std::to_string(image.height) + "x" +
                  std::to_string(image.channels) + ")");
  ThrowUnless(image.pixels.size() == size_t(image.width) * image.height * image.channels,
              where,
              "image has " + std::to_string(image.pixels.size()) + " values, expected width * height * channels = " +
                  std::to_string(size_t(image.width) * image.height * image.channels));
}

void WriteWithOiio(const std::string& path,
                   int width,
                   int height,
                   int channels,
                   OIIO::TypeDesc type,
                   const void* pixels,
                   int jpeg_quality) {
  const ErrorLocation where{path};
  WriteFileAtomicWith(path, [&](const std::filesystem::path& temp_path) {
    // The temporary name keeps the extension, so OpenImageIO picks the
    // destination's format from it.
    auto out = OIIO::ImageOutput::create(temp_path.string());
    if (!out) {
      throw Error(where,
                  "cannot write image: no image format for extension '" +
                      std::filesystem::path(path).extension().string() + "' (" + Trimmed(OIIO::geterror()) + ")");
    }
    OIIO::ImageSpec spec(width, height, channels, type);
    // The pixels are straight (unassociated) alpha, as read above.
    spec.attribute("oiio:UnassociatedAlpha", 1);
    // Only JPEG: for TIFF the same attribute would switch to lossy JPEG
    // compression.
    if (std::string(out->format_name()) == "jpeg")
      spec.attribute("Compression", "jpeg:" + std::to_string(jpeg_quality));
    if (!out->open(temp_path.string(), spec)) {
      throw Error(where, "cannot write image: " + Trimmed(out->geterror()));
    }
    const bool written = out->write_image(type, pixels);
    const bool closed = out->close();
    if (!written || !closed) throw Error(where, "cannot write image: " + Trimmed(out->geterror()));
  });
}

}  // namespace

ImageU8 ReadImageU8(const std::string& path) {
  return ReadImage<uint8_t>(path, OIIO::TypeDesc::UINT8);
}

ImageF ReadImageF(const std::string& path) {
  return ReadImage<float>(path, OIIO::TypeDesc::FLOAT);
}

void ReadImageSize(const std::string& path, int* width, int* height, int* channels) {
  auto in = OpenInput(path);
  *width = in->spec().width;
  *height = in->spec().height;
  *channels = in->spec().nchannels;
  in->close();
}

void WriteImage(const ImageU8& image, const std::string& path, int jpeg_quality) {
  ThrowUnless(jpeg_quality >= 1 && jpeg_quality <= 100,
              {path},
              "JPEG quality " + std::to_string(jpeg_quality) + " is outside 1..100");
  CheckImage(image, path);
  WriteWithOiio(
      path, image.width, image.height, image.channels, OIIO::TypeDesc::UINT8, image.pixels.data(), jpeg_quality);
}

void WriteImage(const ImageF& image, const std::string& path) {
  CheckImage(image, path);
  // Formats without float samples (PNG, JPEG) get OpenImageIO's conversion
  // to their integer type, [0,1] -> full range.
  WriteWithOiio(path, image.width, image.height, image.channels, OIIO::TypeDesc::FLOAT, image.pixels.data(), 95);
}

}  // namespace meshloc::mesh
