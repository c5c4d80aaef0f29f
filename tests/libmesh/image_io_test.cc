#include "libmesh/image_io.h"

#include <OpenImageIO/imageio.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::meshloc::testing::ReadTextFile;
using ::meshloc::testing::ScratchDir;
using ::meshloc::testing::WriteTextFile;
using ::testing::HasSubstr;

// Every value 0..255 appears, neighbours differ (so that a channel or row
// mix-up changes the result).
ImageU8 Pattern(int width, int height, int channels) {
  ImageU8 image(width, height, channels);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < channels; ++c) image.at(x, y, c) = uint8_t((x * 7 + y * 13 + c * 101 + x * y) % 256);
    }
  }
  return image;
}

// Smooth content, as JPEG is meant for.
ImageU8 Gradient(int width, int height) {
  ImageU8 image(width, height, 3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at(x, y, 0) = uint8_t(255 * x / (width - 1));
      image.at(x, y, 1) = uint8_t(255 * y / (height - 1));
      image.at(x, y, 2) = uint8_t(128 + 100 * std::sin(0.05 * (x + y)));
    }
  }
  return image;
}

std::vector<std::string> FilesIn(const std::filesystem::path& folder) {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) names.push_back(entry.path().filename());
  return names;
}

void ExpectSameImage(const ImageU8& a, const ImageU8& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.channels, b.channels);
  EXPECT_TRUE(a.pixels == b.pixels);
}

TEST(ImageIo, LosslessFormatsRoundTripExactly) {
  ScratchDir dir;
  struct Case {
    std::string name;
    int channels;
  };
  for (const Case& c : std::vector<Case>{{"gray.png", 1},
                                         {"rgb.png", 3},
                                         {"rgba.png", 4},
                                         {"gray.pgm", 1},
                                         {"rgb.ppm", 3},
                                         {"gray.tif", 1},
                                         {"rgb.tiff", 3},
                                         {"rgba.tif", 4}}) {
    SCOPED_TRACE(c.name);
    const ImageU8 image = Pattern(37, 23, c.channels);  // odd sizes catch row padding bugs
    const std::string path = dir.File(c.name);
    WriteImage(image, path);
    ExpectSameImage(ReadImageU8(path), image);
    int width = 0, height = 0, channels = 0;
    ReadImageSize(path, &width, &height, &channels);
    EXPECT_EQ(width, 37);
    EXPECT_EQ(height, 23);
    EXPECT_EQ(channels, c.channels);
  }
  // Only the destinations: no temporary files left behind.
  EXPECT_EQ(FilesIn(dir.path()).size(), 8u);
}

TEST(ImageIo, FormatFollowsTheExtension) {
  ScratchDir dir;
  const ImageU8 image = Pattern(16, 8, 3);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"a.png", "png"}, {"a.jpg", "jpeg"}, {"a.ppm", "pnm"}, {"a.tif", "tiff"}, {"a.exr", "openexr"}};
  for (const auto& [name, format] : cases) {
    WriteImage(image, dir.File(name));
    auto in = OIIO::ImageInput::open(dir.File(name));
    ASSERT_TRUE(in) << name;
    EXPECT_EQ(std::string(in->format_name()), format) << name;
  }
}

// JPEG at quality 95 on smooth content: measured mean |error| 0.68 and max 7
// levels (libjpeg-turbo 2.1, Debian 12); the bounds leave a 2x margin for
// other encoder versions, and quality 20 (mean 3.8, max 22) would fail them.
TEST(ImageIo, JpegRoundTripWithinTolerance) {
  ScratchDir dir;
  const ImageU8 image = Gradient(96, 64);
  const std::string path = dir.File("photo.jpg");
  WriteImage(image, path, 95);
  const ImageU8 back = ReadImageU8(path);
  ASSERT_EQ(back.width, 96);
  ASSERT_EQ(back.height, 64);
  ASSERT_EQ(back.channels, 3);
  double sum = 0;
  int max_error = 0;
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    const int error = std::abs(int(back.pixels[i]) - int(image.pixels[i]));
    sum += error;
    max_error = std::max(max_error, error);
  }
  EXPECT_LT(sum / double(image.pixels.size()), 1.5);
  EXPECT_LE(max_error, 14);
  // A lower quality gives a smaller file.
  WriteImage(image, dir.File("small.jpg"), 20);
  EXPECT_LT(std::filesystem::file_size(dir.File("small.jpg")), std::filesystem::file_size(path));
}

TEST(ImageIo, SixteenBitPngReadsAsEightBit) {
  ScratchDir dir;
  const std::string path = dir.File("deep.png");
  const std::vector<uint16_t> values = {0, 257, 1000, 32768, 65535, 65535 / 3};
  {
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out);
    ASSERT_TRUE(out->open(path, OIIO::ImageSpec(int(values.size()), 1, 1, OIIO::TypeDesc::UINT16)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT16, values.data()));
    ASSERT_TRUE(out->close());
  }
  const ImageU8 image = ReadImageU8(path);
  ASSERT_EQ(image.pixels.size(), values.size());
  // v * 255 / 65535 rounded: 257 -> 1, 1000 -> 3.89 -> 4, 32768 -> 127.5 -> 128.
  EXPECT_EQ(image.pixels, (std::vector<uint8_t>{0, 1, 4, 128, 255, 85}));
  // The float read keeps the 16-bit precision.
  const ImageF precise = ReadImageF(path);
  for (size_t i = 0; i < values.size(); ++i) EXPECT_FLOAT_EQ(precise.pixels[i], values[i] / 65535.0f);
}

TEST(ImageIo, FloatExrRoundTripsExactly) {
  ScratchDir dir;
  for (int channels : {1, 3, 4}) {
    ImageF image(5, 3, channels);
    const std::vector<float> specials = {0.0f, -0.0f, 1e-38f, 1e-45f, 3.4e38f, -5.5f, 0.1f, 1.0f / 3, 12345.678f};
    for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = specials[i % specials.size()] * (1 + i);
    const std::string path = dir.File("float" + std::to_string(channels) + ".exr");
    WriteImage(image, path);
    const ImageF back = ReadImageF(path);
    ASSERT_EQ(back.width, 5);
    ASSERT_EQ(back.height, 3);
    ASSERT_EQ(back.channels, channels);
    for (size_t i = 0; i < image.pixels.size(); ++i) {
      EXPECT_EQ(std::signbit(back.pixels[i]), std::signbit(image.pixels[i]));
      EXPECT_EQ(back.pixels[i], image.pixels[i]) << i;
    }
  }
}

TEST(ImageIo, ConversionsBetweenEightBitAndFloat) {
  ScratchDir dir;
  // Float to 8 bit clamps to [0,1] and scales by 255.
  ImageF hdr(4, 1, 1);
  hdr.pixels = {-1.0f, 0.5f, 1.0f, 2.0f};
  WriteImage(hdr, dir.File("hdr.exr"));
  EXPECT_EQ(ReadImageU8(dir.File("hdr.exr")).pixels, (std::vector<uint8_t>{0, 128, 255, 255}));
  // 8 bit to float maps to [0,1].
  ImageU8 ldr(3, 1, 1);
  ldr.pixels = {0, 51, 255};
  WriteImage(ldr, dir.File("ldr.png"));
  const ImageF as_float = ReadImageF(dir.File("ldr.png"));
  ASSERT_EQ(as_float.pixels.size(), 3u);
  EXPECT_EQ(as_float.pixels[0], 0.0f);
  // 51 * (1/255) may round to a neighbour of the float nearest 0.2.
  EXPECT_FLOAT_EQ(as_float.pixels[1], 0.2f);
  EXPECT_EQ(as_float.pixels[2], 1.0f);
  // A float image written to PNG is quantized to the PNG's integer type.
  WriteImage(as_float, dir.File("from_float.png"));
  EXPECT_EQ(ReadImageU8(dir.File("from_float.png")).pixels, ldr.pixels);
}

TEST(ImageIo, ReadErrorsNameTheFile) {
  ScratchDir dir;
  const auto expect_error = [](const std::string& path, const std::string& why) {
    for (int which = 0; which < 3; ++which) {
      try {
        if (which == 0) ReadImageU8(path);
        if (which == 1) ReadImageF(path);
        if (which == 2) {
          int w, h, c;
          ReadImageSize(path, &w, &h, &c);
        }
        ADD_FAILURE() << "accepted " << path << " (reader " << which << ")";
      } catch (const Error& e) {
        EXPECT_THAT(e.what(), HasSubstr(path));
        EXPECT_THAT(e.what(), HasSubstr(why));
      }
    }
  };
  expect_error(dir.File("missing.png"), "no such image file");
  WriteTextFile(dir.File("text.png"), "this is not a PNG\n");
  expect_error(dir.File("text.png"), "cannot read image: Not a PNG file");
  WriteTextFile(dir.File("empty.jpg"), "");
  expect_error(dir.File("empty.jpg"), "cannot read image");
  std::filesystem::create_directory(dir.File("folder.png"));
  expect_error(dir.File("folder.png"), "no such image file");

  // A PNG cut off in the middle of its pixel data: the header still reads,
  // decoding must fail (not return a half-black image).
  WriteImage(Pattern(64, 64, 3), dir.File("full.png"));
  const std::string bytes = ReadTextFile(dir.File("full.png"));
  WriteTextFile(dir.File("truncated.png"), bytes.substr(0, bytes.size() / 2));
  for (int which = 0; which < 2; ++which) {
    try {
      if (which == 0) ReadImageU8(dir.File("truncated.png"));
      if (which == 1) ReadImageF(dir.File("truncated.png"));
      ADD_FAILURE() << "accepted a truncated PNG";
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr(dir.File("truncated.png")));
      EXPECT_THAT(e.what(), HasSubstr("cannot decode image"));
      // One line, for the tool's one-line error report.
      EXPECT_THAT(e.what(), ::testing::Not(HasSubstr("\n")));
    }
  }
}

TEST(ImageIo, WriteErrorsNameTheFileAndLeaveNothingBehind) {
  ScratchDir dir;
  const ImageU8 image = Pattern(8, 8, 3);
  try {
    WriteImage(image, dir.File("image.xyz"));
    ADD_FAILURE() << "wrote an unknown format";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(dir.File("image.xyz")));
    EXPECT_THAT(e.what(), HasSubstr("no image format for extension '.xyz'"));
  }
  try {
    WriteImage(image, dir.File("no_extension"));
    ADD_FAILURE() << "wrote without an extension";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(dir.File("no_extension")));
  }
  EXPECT_THAT([&] { WriteImage(image, dir.File("q.jpg"), 0); },
              ::testing::ThrowsMessage<Error>(HasSubstr("JPEG quality 0 is outside 1..100")));
  ImageU8 inconsistent = image;
  inconsistent.pixels.pop_back();
  EXPECT_THAT([&] { WriteImage(inconsistent, dir.File("bad.png")); },
              ::testing::ThrowsMessage<Error>(AllOf(HasSubstr(dir.File("bad.png")), HasSubstr("191 values"))));
  EXPECT_THAT([&] { WriteImage(ImageF(), dir.File("empty.exr")); },
              ::testing::ThrowsMessage<Error>(HasSubstr("cannot write an empty image")));
  EXPECT_THAT([&] { WriteImage(image, dir.File("missing_folder/a.png")); },
              ::testing::ThrowsMessage<Error>(HasSubstr(dir.File("missing_folder/a.png"))));
  EXPECT_TRUE(FilesIn(dir.path()).empty()) << ::testing::PrintToString(FilesIn(dir.path()));

  // A failed write over an existing file keeps the old file intact.
  WriteImage(image, dir.File("keep.png"));
  const std::string before = ReadTextFile(dir.File("keep.png"));
  EXPECT_THROW(WriteImage(inconsistent, dir.File("keep.png")), Error);
  EXPECT_EQ(ReadTextFile(dir.File("keep.png")), before);
  EXPECT_EQ(FilesIn(dir.path()), (std::vector<std::string>{"keep.png"}));
}

}  // namespace
}  // namespace meshloc::mesh
