#include "libmesh/depth_map_io.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenImageIO/imageio.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "libmesh/error.h"
#include "libmesh/image_io.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::meshloc::testing::ReadTextFile;
using ::meshloc::testing::ScratchDir;
using ::meshloc::testing::WriteTextFile;
using ::testing::AllOf;
using ::testing::HasSubstr;

DepthMap MakeDepthMap() {
  DepthMap depth;
  depth.camera = Camera::Create(CameraModelId::kSimpleRadial, 13, 7, {1469.2 / 3, 6.5, 3.5, -0.0353});
  depth.cam_from_world = Rigid3(Eigen::Quaterniond(0.1, -0.7, 0.3, 1.0 / 3).normalized(),
                                Eigen::Vector3d(1.0 / 7, -123.456789012345678, 1e-17));
  depth.mesh_hash = "xxh3-64:0123456789abcdef";
  depth.options_json = R"({"max_side":1024,"style":"depth","mesh":"AC13_colored.ply"})";
  // Every kind of value a depth map holds: 0 (no hit), denormals, the
  // smallest and largest normal floats, values that are not short decimals.
  const std::vector<float> specials = {0.0f, 1e-45f, FLT_MIN, FLT_MAX, 1.0f / 3, 2.5f, 1234.5678f, 0.0f, 7e-20f};
  depth.z.resize(13 * 7);
  for (size_t i = 0; i < depth.z.size(); ++i) {
    const float value = specials[i % specials.size()];
    depth.z[i] = i % 2 == 0 ? value : std::nextafter(value, 0.0f);
  }
  return depth;
}

std::vector<std::string> FilesIn(const std::filesystem::path& folder) {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) names.push_back(entry.path().filename());
  return names;
}

// The attributes a meshloc depth map carries, for crafting files by hand.
std::map<std::string, std::string> Attributes(const DepthMap& depth) {
  return {{"meshloc:camera", depth.camera.ToString()},
          {"meshloc:cam_from_world", depth.cam_from_world.ToString()},
          {"meshloc:mesh_hash", depth.mesh_hash},
          {"meshloc:options", depth.options_json}};
}

// Writes an EXR directly with OpenEXR: one channel of the given name and
// type, string attributes, and a data window starting at `origin`.
void WriteRawExr(const std::string& path,
                 int width,
                 int height,
                 const std::string& channel,
                 Imf::PixelType type,
                 const std::map<std::string, std::string>& attributes,
                 Imath::V2i origin = Imath::V2i(0, 0)) {
  const Imath::Box2i window(origin, origin + Imath::V2i(width - 1, height - 1));
  Imf::Header header(window, window);
  header.channels().insert(channel, Imf::Channel(type));
  for (const auto& [name, value] : attributes) header.insert(name, Imf::StringAttribute(value));
  std::vector<float> pixels(size_t(width) * height, 2.0f);
  std::vector<uint32_t> uints(size_t(width) * height, 2);
  std::vector<uint16_t> halves(size_t(width) * height, 0x4000);  // 2.0 as half
  void* data = type == Imf::FLOAT  ? static_cast<void*>(pixels.data())
               : type == Imf::UINT ? static_cast<void*>(uints.data())
                                   : static_cast<void*>(halves.data());
  const size_t bytes = type == Imf::HALF ? 2 : 4;
  Imf::OutputFile file(path.c_str(), header);
  Imf::FrameBuffer frame_buffer;
  frame_buffer.insert(channel, Imf::Slice::Make(type, data, window, bytes, bytes * width));
  file.setFrameBuffer(frame_buffer);
  file.writePixels(height);
}

void ExpectSameDepthMap(const DepthMap& read, const DepthMap& written) {
  EXPECT_EQ(read.camera.model, written.camera.model);
  EXPECT_EQ(read.camera.width, written.camera.width);
  EXPECT_EQ(read.camera.height, written.camera.height);
  EXPECT_EQ(read.camera.params, written.camera.params);  // exact
  EXPECT_EQ(read.cam_from_world.rotation.coeffs(), written.cam_from_world.rotation.coeffs());
  EXPECT_EQ(read.cam_from_world.translation, written.cam_from_world.translation);
  EXPECT_EQ(read.mesh_hash, written.mesh_hash);
  EXPECT_EQ(read.options_json, written.options_json);
  ASSERT_EQ(read.z.size(), written.z.size());
  EXPECT_EQ(std::memcmp(read.z.data(), written.z.data(), written.z.size() * sizeof(float)), 0);
}

TEST(DepthMapIo, RoundTripIsBitExact) {
  ScratchDir dir;
  const DepthMap depth = MakeDepthMap();
  const std::string path = dir.File("db_0001.exr");
  WriteDepthMap(depth, path);
  EXPECT_EQ(FilesIn(dir.path()), (std::vector<std::string>{"db_0001.exr"}));
  const DepthMap read = ReadDepthMap(path);
  ExpectSameDepthMap(read, depth);
  EXPECT_EQ(read.At(0, 0), 0.0f);
  EXPECT_EQ(read.At(3, 0), std::nextafter(FLT_MAX, 0.0f));
  EXPECT_EQ(read.At(12, 6), depth.z[6 * 13 + 12]);
  EXPECT_EQ(read.At(1, 1), depth.z[13 + 1]);
}

TEST(DepthMapIo, FileLayout) {
  ScratchDir dir;
  const DepthMap depth = MakeDepthMap();
  const std::string path = dir.File("d.exr");
  WriteDepthMap(depth, path);
  Imf::InputFile file(path.c_str());
  const Imf::Header& header = file.header();
  EXPECT_EQ(header.compression(), Imf::ZIP_COMPRESSION);
  const Imf::Channel* z = header.channels().findChannel("Z");
  ASSERT_NE(z, nullptr);
  EXPECT_EQ(z->type, Imf::FLOAT);
  int num_channels = 0;
  for (auto it = header.channels().begin(); it != header.channels().end(); ++it) ++num_channels;
  EXPECT_EQ(num_channels, 1);
  EXPECT_EQ(header.dataWindow().min, Imath::V2i(0, 0));
  EXPECT_EQ(header.dataWindow().max, Imath::V2i(12, 6));
  const auto* camera = header.findTypedAttribute<Imf::StringAttribute>("meshloc:camera");
  ASSERT_NE(camera, nullptr);
  EXPECT_EQ(camera->value(), depth.camera.ToString());
  const auto* pose = header.findTypedAttribute<Imf::StringAttribute>("meshloc:cam_from_world");
  ASSERT_NE(pose, nullptr);
  EXPECT_EQ(pose->value(), depth.cam_from_world.ToString());
  // Also readable as a plain float image.
  const ImageF image = ReadImageF(path);
  EXPECT_EQ(image.channels, 1);
  EXPECT_EQ(std::memcmp(image.pixels.data(), depth.z.data(), depth.z.size() * sizeof(float)), 0);
}

TEST(DepthMapIo, EmptyOptionsAreWrittenAsEmptyObject) {
  ScratchDir dir;
  DepthMap depth = MakeDepthMap();
  depth.options_json.clear();
  depth.mesh_hash.clear();
  WriteDepthMap(depth, dir.File("d.exr"));
  const DepthMap read = ReadDepthMap(dir.File("d.exr"));
  EXPECT_EQ(read.options_json, "{}");
  EXPECT_EQ(read.mesh_hash, "");
}

// Another producer (OpenImageIO, as Python tools use it) writing a float "Z"
// channel and the attributes as string metadata.
TEST(DepthMapIo, ReadsFilesWrittenByOpenImageIo) {
  ScratchDir dir;
  const DepthMap depth = MakeDepthMap();
  const std::string path = dir.File("oiio.exr");
  {
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(13, 7, 1, OIIO::TypeDesc::FLOAT);
    spec.channelnames = {"Z"};
    for (const auto& [name, value] : Attributes(depth)) spec.attribute(name, value);
    ASSERT_TRUE(out->open(path, spec)) << out->geterror();
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, depth.z.data()));
    ASSERT_TRUE(out->close());
  }
  ExpectSameDepthMap(ReadDepthMap(path), depth);
}

TEST(DepthMapIo, DataWindowNotAtTheOrigin) {
  ScratchDir dir;
  const DepthMap depth = MakeDepthMap();
  WriteRawExr(dir.File("offset.exr"), 13, 7, "Z", Imf::FLOAT, Attributes(depth), Imath::V2i(-4, 10));
  const DepthMap read = ReadDepthMap(dir.File("offset.exr"));
  EXPECT_EQ(read.z, std::vector<float>(13 * 7, 2.0f));
}

TEST(DepthMapIo, ReadErrorsNameTheFileAndTheProblem) {
  ScratchDir dir;
  const DepthMap depth = MakeDepthMap();
  const auto expect_error = [](const std::string& path, const std::vector<std::string>& parts) {
    try {
      ReadDepthMap(path);
      ADD_FAILURE() << "accepted " << path;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr(path));
      for (const std::string& part : parts) EXPECT_THAT(e.what(), HasSubstr(part)) << path;
    }
  };
  expect_error(dir.File("missing.exr"), {"no such depth map file"});
  WriteTextFile(dir.File("text.exr"), "not an exr\n");
  expect_error(dir.File("text.exr"), {"not an OpenEXR file"});
  ImageU8 png(4, 4, 1);
  WriteImage(png, dir.File("image.png"));
  std::filesystem::copy_file(dir.File("image.png"), dir.File("png.exr"));
  expect_error(dir.File("png.exr"), {"not an OpenEXR file"});

  // Valid EXRs that are not meshloc depth maps.
  WriteRawExr(dir.File("red.exr"), 13, 7, "R", Imf::FLOAT, Attributes(depth));
  expect_error(dir.File("red.exr"), {"channel 'Z'", "missing", "channels: R"});
  WriteRawExr(dir.File("half.exr"), 13, 7, "Z", Imf::HALF, Attributes(depth));
  expect_error(dir.File("half.exr"), {"channel 'Z'", "not 32-bit float"});
  WriteRawExr(dir.File("uint.exr"), 13, 7, "Z", Imf::UINT, Attributes(depth));
  expect_error(dir.File("uint.exr"), {"channel 'Z'", "not 32-bit float"});
  WriteRawExr(dir.File("size.exr"), 12, 7, "Z", Imf::FLOAT, Attributes(depth));
  expect_error(dir.File("size.exr"), {"data window", "12x7 differs from the camera's 13x7"});

  const auto with = [&](const std::string& name, const std::string& value) {
    std::map<std::string, std::string> attributes = Attributes(depth);
    if (value.empty()) {
      attributes.erase(name);
    } else {
      attributes[name] = value;
    }
    return attributes;
  };
  WriteRawExr(dir.File("no_camera.exr"), 13, 7, "Z", Imf::FLOAT, with("meshloc:camera", ""));
  expect_error(dir.File("no_camera.exr"), {"attribute 'meshloc:camera'", "missing"});
  WriteRawExr(dir.File("no_pose.exr"), 13, 7, "Z", Imf::FLOAT, with("meshloc:cam_from_world", ""));
  expect_error(dir.File("no_pose.exr"), {"attribute 'meshloc:cam_from_world'", "missing"});
  const std::vector<std::pair<std::string, std::pair<std::string, std::string>>> malformed = {
      {"meshloc:camera", {"SIMPLE_RADIAL 13 7 489 6.5 x -0.03", "camera param 2 'x' is not a number"}},
      {"meshloc:camera", {"SIMPLE_RADIAL 13 7 489 6.5", "SIMPLE_RADIAL takes 4 params, got 2"}},
      {"meshloc:camera", {"FISHEYE 13 7 489 6.5 3.5", "unknown camera model 'FISHEYE'"}},
      {"meshloc:camera", {"PINHOLE 0 7 489 489 6.5 3.5", "camera width '0'"}},
      {"meshloc:cam_from_world", {"1 0 0 0 1 2", "expected 7 numbers"}},
      {"meshloc:cam_from_world", {"1 0 0 0 1 2 z", "value 6 'z' is not a finite number"}},
      {"meshloc:cam_from_world", {"1 0 0 0 1 2 inf", "value 6 'inf' is not a finite number"}},
      {"meshloc:cam_from_world", {"2 0 0 0 1 2 3", "is not of unit length"}},
      {"meshloc:options", {"{\"max_side\": ", "is not valid JSON"}},
  };
  for (size_t i = 0; i < malformed.size(); ++i) {
    const auto& [name, value_and_why] = malformed[i];
    const std::string path = dir.File("malformed" + std::to_string(i) + ".exr");
    WriteRawExr(path, 13, 7, "Z", Imf::FLOAT, with(name, value_and_why.first));
    expect_error(path, {"attribute '" + name + "'", value_and_why.second});
  }

  // An attribute of the wrong type.
  {
    const std::string path = dir.File("int_camera.exr");
    Imf::Header header(13, 7);
    header.channels().insert("Z", Imf::Channel(Imf::FLOAT));
    header.insert("meshloc:camera", Imf::IntAttribute(3));
    header.insert("meshloc:cam_from_world", Imf::StringAttribute(depth.cam_from_world.ToString()));
    std::vector<float> z(13 * 7, 1.0f);
    Imf::OutputFile file(path.c_str(), header);
    Imf::FrameBuffer frame_buffer;
    frame_buffer.insert("Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(z.data()), 4, 4 * 13));
    file.setFrameBuffer(frame_buffer);
    file.writePixels(7);
  }
  expect_error(dir.File("int_camera.exr"), {"attribute 'meshloc:camera'", "has type 'int'"});

  // A depth map cut short: OpenEXR's exception becomes a meshloc::Error.
  WriteDepthMap(depth, dir.File("full.exr"));
  const std::string bytes = ReadTextFile(dir.File("full.exr"));
  WriteTextFile(dir.File("truncated.exr"), bytes.substr(0, bytes.size() - 40));
  expect_error(dir.File("truncated.exr"), {"cannot read EXR"});
  WriteTextFile(dir.File("header_only.exr"), bytes.substr(0, 200));
  expect_error(dir.File("header_only.exr"), {"EXR"});
}

TEST(DepthMapIo, WriteErrorsLeaveNothingBehind) {
  ScratchDir dir;
  const auto expect_error = [&](const DepthMap& depth, const std::string& why) {
    const std::string path = dir.File("out.exr");
    try {
      WriteDepthMap(depth, path);
      ADD_FAILURE() << "wrote a bad depth map: " << why;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr(path));
      EXPECT_THAT(e.what(), HasSubstr(why));
    }
    EXPECT_TRUE(FilesIn(dir.path()).empty()) << ::testing::PrintToString(FilesIn(dir.path()));
  };
  DepthMap bad = MakeDepthMap();
  bad.z.pop_back();
  expect_error(bad, "depth map has 90 values, expected width * height = 91");
  bad = MakeDepthMap();
  bad.camera.params[0] = -1;
  expect_error(bad, "focal length");
  bad = MakeDepthMap();
  bad.cam_from_world.translation.x() = NAN;
  expect_error(bad, "cam_from_world is not finite");
  bad = MakeDepthMap();
  bad.options_json = "{not json";
  expect_error(bad, "attribute 'meshloc:options': is not valid JSON");

  // An unwritable destination: OpenEXR's exception becomes a meshloc::Error
  // (or AtomicOutputFile's) naming the file.
  const std::string nowhere = dir.File("missing_folder/d.exr");
  EXPECT_THAT([&] { WriteDepthMap(MakeDepthMap(), nowhere); }, ::testing::ThrowsMessage<Error>(HasSubstr(nowhere)));
  EXPECT_TRUE(FilesIn(dir.path()).empty());

  // A failed write over an existing map keeps the old one.
  WriteDepthMap(MakeDepthMap(), dir.File("out.exr"));
  const std::string before = ReadTextFile(dir.File("out.exr"));
  bad = MakeDepthMap();
  bad.z.clear();
  EXPECT_THROW(WriteDepthMap(bad, dir.File("out.exr")), Error);
  EXPECT_EQ(ReadTextFile(dir.File("out.exr")), before);
  EXPECT_EQ(FilesIn(dir.path()), (std::vector<std::string>{"out.exr"}));
}

}  // namespace
}  // namespace meshloc::mesh
