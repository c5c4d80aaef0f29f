#include "libmesh/depth_map_io.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfCompression.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfTestFile.h>

#include <charconv>
#include <climits>
#include <cmath>
#include <exception>
#include <filesystem>
#include <sstream>
#include <system_error>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/json_io.h"

namespace meshloc::mesh {
namespace {

constexpr const char* kChannel = "Z";
constexpr const char* kCameraAttribute = "meshloc:camera";
constexpr const char* kPoseAttribute = "meshloc:cam_from_world";
constexpr const char* kMeshHashAttribute = "meshloc:mesh_hash";
constexpr const char* kOptionsAttribute = "meshloc:options";

ErrorLocation AttributeLocation(const std::string& path, const char* name) {
  return {path, -1, std::string("attribute '") + name + "'"};
}

std::vector<std::string> Tokens(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> tokens;
  for (std::string token; in >> token;) tokens.push_back(token);
  return tokens;
}

// "qw qx qy qz tx ty tz" as written by Rigid3::ToString; kept bit-exact (no
// renormalization) so that a write/read round trip is the identity.
Rigid3 ParsePose(const std::string& text, const ErrorLocation& where) {
  const std::vector<std::string> tokens = Tokens(text);
  ThrowUnless(tokens.size() == 7,
              where,
              "expected 7 numbers 'qw qx qy qz tx ty tz', got " + std::to_string(tokens.size()) + " tokens");
  double values[7];
  for (size_t i = 0; i < 7; ++i) {
    const char* begin = tokens[i].data();
    const char* end = begin + tokens[i].size();
    if (*begin == '+') ++begin;
    const auto [ptr, ec] = std::from_chars(begin, end, values[i]);
    ThrowUnless(ec == std::errc() && ptr == end && begin != end && std::isfinite(values[i]),
                where,
                "value " + std::to_string(i) + " '" + tokens[i] + "' is not a finite number");
  }
  const Eigen::Quaterniond rotation(values[0], values[1], values[2], values[3]);
  // Written with 17 digits from a unit quaternion, the norm is 1 to ~1e-16;
  // anything far off is not a rotation.
  ThrowUnless(
      std::abs(rotation.norm() - 1.0) < 1e-6,
      where,
      "quaternion (" + tokens[0] + ", " + tokens[1] + ", " + tokens[2] + ", " + tokens[3] + ") is not of unit length");
  return Rigid3(rotation, Eigen::Vector3d(values[4], values[5], values[6]));
}

const std::string* FindString(const Imf::Header& header, const char* name, const std::string& path) {
  const Imf::Header::ConstIterator it = header.find(name);
  if (it == header.end()) return nullptr;
  const Imf::Attribute* attribute = &it.attribute();
  const auto* string_attribute = dynamic_cast<const Imf::StringAttribute*>(attribute);
  ThrowUnless(string_attribute != nullptr,
              AttributeLocation(path, name),
              std::string("has type '") + attribute->typeName() + "', expected 'string'");
  return &string_attribute->value();
}

const std::string& RequireString(const Imf::Header& header, const char* name, const std::string& path) {
  const std::string* value = FindString(header, name, path);
  ThrowUnless(value != nullptr, AttributeLocation(path, name), "missing from the EXR header");
  return *value;
}

void CheckOptionsJson(const std::string& options_json, const ErrorLocation& where) {
  ThrowUnless(Json::accept(options_json), where, "is not valid JSON: '" + options_json.substr(0, 80) + "'");
}

DepthMap ReadOpen(const std::string& path) {
  Imf::InputFile file(path.c_str());
  const Imf::Header& header = file.header();

  DepthMap depth;
  {
    const ErrorLocation where = AttributeLocation(path, kCameraAttribute);
    depth.camera = ParseCamera(Tokens(RequireString(header, kCameraAttribute, path)), 0, where);
  }
  depth.cam_from_world =
      ParsePose(RequireString(header, kPoseAttribute, path), AttributeLocation(path, kPoseAttribute));
  // Hash and options describe provenance; a map from another producer may
  // lack them.
  if (const std::string* hash = FindString(header, kMeshHashAttribute, path)) depth.mesh_hash = *hash;
  depth.options_json = "{}";
  if (const std::string* options = FindString(header, kOptionsAttribute, path)) {
    CheckOptionsJson(*options, AttributeLocation(path, kOptionsAttribute));
    depth.options_json = *options;
  }

  const Imf::Channel* channel = header.channels().findChannel(kChannel);
  const ErrorLocation channel_where{path, -1, "channel 'Z'"};
  if (channel == nullptr) {
    std::string names;
    for (auto it = header.channels().begin(); it != header.channels().end(); ++it) {
      names += std::string(names.empty() ? "" : ", ") + it.name();
    }
    throw Error(channel_where, "missing (the file has channels: " + (names.empty() ? "none" : names) + ")");
  }
  ThrowUnless(channel->type == Imf::FLOAT, channel_where, "is not 32-bit float (depth maps are float32)");
  ThrowUnless(channel->xSampling == 1 && channel->ySampling == 1, channel_where, "is subsampled");

  const Imath::Box2i window = header.dataWindow();
  const int64_t width = int64_t(window.max.x) - window.min.x + 1;
  const int64_t height = int64_t(window.max.y) - window.min.y + 1;
  ThrowUnless(uint64_t(width) == depth.camera.width && uint64_t(height) == depth.camera.height,
              {path, -1, "data window"},
              "size " + std::to_string(width) + "x" + std::to_string(height) + " differs from the camera's " +
                  std::to_string(depth.camera.width) + "x" + std::to_string(depth.camera.height));

  depth.z.assign(size_t(width) * size_t(height), 0.0f);
  Imf::FrameBuffer frame_buffer;
  frame_buffer.insert(kChannel,
                      Imf::Slice::Make(Imf::FLOAT, depth.z.data(), window, sizeof(float), sizeof(float) * width));
  file.setFrameBuffer(frame_buffer);
  file.readPixels(window.min.y, window.max.y);
  return depth;
}

}  // namespace

void WriteDepthMap(const DepthMap& depth, const std::string& path) {
  const ErrorLocation where{path};
  depth.camera.Check(path);
  ThrowUnless(depth.camera.width <= uint64_t(INT_MAX) && depth.camera.height <= uint64_t(INT_MAX),
              where,
              "depth map too large for EXR");
  ThrowUnless(depth.z.size() == depth.camera.width * depth.camera.height,
              where,
              "depth map has " + std::to_string(depth.z.size()) +
                  " values, expected width * height = " + std::to_string(depth.camera.width * depth.camera.height));
  ThrowUnless(depth.cam_from_world.rotation.coeffs().allFinite() && depth.cam_from_world.translation.allFinite(),
              where,
              "cam_from_world is not finite");
  const std::string options_json = depth.options_json.empty() ? "{}" : depth.options_json;
  CheckOptionsJson(options_json, AttributeLocation(path, kOptionsAttribute));

  const int width = int(depth.camera.width);
  const int height = int(depth.camera.height);
  Imf::Header header(width, height);
  // ZIP is lossless and compresses the large zero (no hit) regions well.
  header.compression() = Imf::ZIP_COMPRESSION;
  header.channels().insert(kChannel, Imf::Channel(Imf::FLOAT));
  // The camera id is not part of the format: the map's name identifies it.
  header.insert(kCameraAttribute, Imf::StringAttribute(depth.camera.ToString()));
  header.insert(kPoseAttribute, Imf::StringAttribute(depth.cam_from_world.ToString()));
  header.insert(kMeshHashAttribute, Imf::StringAttribute(depth.mesh_hash));
  header.insert(kOptionsAttribute, Imf::StringAttribute(options_json));

  try {
    WriteFileAtomicWith(path, [&](const std::filesystem::path& temp_path) {
      Imf::OutputFile file(temp_path.string().c_str(), header);
      Imf::FrameBuffer frame_buffer;
      frame_buffer.insert(kChannel,
                          Imf::Slice::Make(Imf::FLOAT,
                                           depth.z.data(),
                                           Imath::V2i(0, 0),
                                           width,
                                           height,
                                           sizeof(float),
                                           sizeof(float) * size_t(width)));
      file.setFrameBuffer(frame_buffer);
      file.writePixels(height);
    });
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    // OpenEXR's exceptions (Iex::BaseExc) derive from std::exception.
    throw Error(where, std::string("cannot write EXR: ") + e.what());
  }
}

DepthMap ReadDepthMap(const std::string& path) {
  const ErrorLocation where{path};
  std::error_code ec;
  ThrowUnless(std::filesystem::is_regular_file(path, ec), where, "no such depth map file");
  ThrowUnless(Imf::isOpenExrFile(path.c_str()), where, "not an OpenEXR file");
  try {
    return ReadOpen(path);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(where, std::string("cannot read EXR: ") + e.what());
  }
}

}  // namespace meshloc::mesh
