#include "libmesh/colmap_model.h"

#include <cmath>
#include <filesystem>
#include <string_view>
#include <system_error>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/io_internal.h"

namespace meshloc::mesh {
namespace {

using io::BinaryReader;
using io::ChunkedWriter;
using io::ElementName;
using io::IsSpace;
using io::LineFields;
using io::ParseNumber;
using io::Split;
using io::TextLineReader;

// Smallest possible record sizes in bytes, used to reject counts that cannot
// fit in the rest of the file before anything is allocated for them.
constexpr uint64_t kMinCameraBytes = 4 + 4 + 8 + 8 + 3 * 8;   // 3 params: SIMPLE_PINHOLE
constexpr uint64_t kMinImageBytes = 4 + 7 * 8 + 4 + 1 + 8;    // empty name, no points2D
constexpr uint64_t kPoint2DBytes = 8 + 8 + 8;                 // x, y, point3D id
constexpr uint64_t kMinPoint3DBytes = 8 + 3 * 8 + 3 + 8 + 8;  // empty track
constexpr uint64_t kTrackElementBytes = 4 + 4;                // image id, point2D index

std::string JoinPath(const std::string& folder, const std::string& file) {
  return (std::filesystem::path(folder.empty() ? "." : folder) / file).string();
}

// COLMAP's NormalizeQuaternion applied to the vector (qw, qx, qy, qz): Eigen's
// Vector4d::norm(), which with SSE2 (every x86-64 build of COLMAP) sums the
// squares as (qw² + qy²) + (qx² + qz²), then a division of each component by
// the norm. Doing the same operations in the same order gives the same bits,
// so a model converted here is byte-identical to one converted by COLMAP
// (tested against the real program). Precondition: the norm is non-zero.
Eigen::Quaterniond NormalizeLikeColmap(const Eigen::Quaterniond& q) {
  const double norm = std::sqrt((q.w() * q.w() + q.y() * q.y()) + (q.x() * q.x() + q.z() * q.z()));
  return Eigen::Quaterniond(q.w() / norm, q.x() / norm, q.y() / norm, q.z() / norm);
}

// Empty when the pose can be stored, else why not.
std::string PoseProblem(const Rigid3& pose) {
  const Eigen::Quaterniond& q = pose.rotation;
  if (!q.coeffs().allFinite()) return "rotation quaternion is not finite";
  if (q.coeffs().isZero(0.0)) return "rotation quaternion is zero";
  if (!pose.translation.allFinite()) return "translation is not finite";
  return "";
}

// ---------------------------------------------------------------- binary in

std::map<uint32_t, Camera> ReadCamerasBinary(const std::string& path) {
  BinaryReader in(path);
  in.set_element(ElementName{"header"});
  const uint64_t count = in.Read<uint64_t>("the number of cameras");
  in.CheckCount(count, kMinCameraBytes, "cameras");
  std::map<uint32_t, Camera> cameras;
  std::unordered_map<uint32_t, uint64_t> record_of_id;
  for (uint64_t record = 0; record < count; ++record) {
    in.set_element(ElementName::Record("camera", record));
    const uint32_t camera_id = in.Read<uint32_t>("the camera id");
    in.set_element(ElementName::Id("camera", camera_id));
    const auto [previous, inserted] = record_of_id.emplace(camera_id, record);
    if (!inserted) {
      in.Fail("duplicate camera id (records " + std::to_string(previous->second) + " and " + std::to_string(record) +
              ")");
    }
    const int32_t model_id = in.Read<int32_t>("the camera model id");
    CameraModelId model{};
    try {
      model = CameraModelFromId(model_id);
    } catch (const Error& e) {
      in.Fail(e.message());
    }
    const uint64_t width = in.Read<uint64_t>("the width");
    const uint64_t height = in.Read<uint64_t>("the height");
    std::vector<double> params(CameraModelNumParams(model));
    for (double& param : params) param = in.Read<double>("the camera params");
    Camera camera = Camera::Create(model, width, height, std::move(params), camera_id);
    try {
      camera.Check();
    } catch (const Error& e) {
      in.Fail(e.message());
    }
    cameras.emplace_hint(cameras.end(), camera_id, std::move(camera));
  }
  in.ExpectEnd();
  return cameras;
}

std::map<uint32_t, ColmapImage> ReadImagesBinary(const std::string& path) {
  BinaryReader in(path);
  in.set_element(ElementName{"header"});
  const uint64_t count = in.Read<uint64_t>("the number of images");
  in.CheckCount(count, kMinImageBytes, "images");
  std::map<uint32_t, ColmapImage> images;
  std::unordered_map<uint32_t, uint64_t> record_of_id;
  record_of_id.reserve(count);
  for (uint64_t record = 0; record < count; ++record) {
    in.set_element(ElementName::Record("image", record));
    ColmapImage image;
    image.image_id = in.Read<uint32_t>("the image id");
    in.set_element(ElementName::Id("image", image.image_id));
    const auto [previous, inserted] = record_of_id.emplace(image.image_id, record);
    if (!inserted) {
      in.Fail("duplicate image id (records " + std::to_string(previous->second) + " and " + std::to_string(record) +
              ")");
    }
    double q[4];
    for (double& value : q) value = in.Read<double>("the rotation quaternion");
    for (int i = 0; i < 3; ++i) image.cam_from_world.translation[i] = in.Read<double>("the translation");
    image.cam_from_world.rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    if (const std::string problem = PoseProblem(image.cam_from_world); !problem.empty()) in.Fail(problem);
    image.cam_from_world.rotation = NormalizeLikeColmap(image.cam_from_world.rotation);
    image.camera_id = in.Read<uint32_t>("the camera id");
    image.name = in.ReadCString("the image name");
    const uint64_t num_points2D = in.Read<uint64_t>("the number of points2D");
    in.CheckCount(num_points2D, kPoint2DBytes, "points2D");
    image.points2D.resize(num_points2D);
    image.point3D_ids.resize(num_points2D);
    for (uint64_t i = 0; i < num_points2D; ++i) {
      image.points2D[i].x() = in.Read<double>("a point2D");
      image.points2D[i].y() = in.Read<double>("a point2D");
      image.point3D_ids[i] = in.Read<uint64_t>("a point2D's point3D id");
    }
    images.emplace(image.image_id, std::move(image));
  }
  in.ExpectEnd();
  return images;
}

// Inserts in O(1) when ids arrive in ascending or descending order (as our
// writer and COLMAP's small hash tables produce them), O(log n) otherwise.
template <typename Map, typename Value>
bool InsertById(Map* map, typename Map::key_type id, Value&& value) {
  if (map->empty() || id > map->rbegin()->first) {
    map->emplace_hint(map->end(), id, std::forward<Value>(value));
    return true;
  }
  if (id < map->begin()->first) {
    map->emplace_hint(map->begin(), id, std::forward<Value>(value));
    return true;
  }
  return map->try_emplace(id, std::forward<Value>(value)).second;
}

std::map<uint64_t, ColmapPoint3D> ReadPoints3DBinary(const std::string& path) {
  BinaryReader in(path);
  in.set_element(ElementName{"header"});
  const uint64_t count = in.Read<uint64_t>("the number of points3D");
  in.CheckCount(count, kMinPoint3DBytes, "points3D");
  std::map<uint64_t, ColmapPoint3D> points;
  for (uint64_t record = 0; record < count; ++record) {
    in.set_element(ElementName::Record("point3D", record));
    ColmapPoint3D point;
    point.point3D_id = in.Read<uint64_t>("the point3D id");
    in.set_element(ElementName::Id("point3D", point.point3D_id));
    for (int i = 0; i < 3; ++i) point.xyz[i] = in.Read<double>("the position");
    for (uint8_t& channel : point.color) channel = in.Read<uint8_t>("the color");
    point.error = in.Read<double>("the error");
    const uint64_t track_length = in.Read<uint64_t>("the track length");
    in.CheckCount(track_length, kTrackElementBytes, "track elements");
    point.track.resize(track_length);
    for (TrackElement& element : point.track) {
      element.image_id = in.Read<uint32_t>("a track element");
      element.point2D_idx = in.Read<uint32_t>("a track element");
    }
    if (!InsertById(&points, point.point3D_id, std::move(point))) {
      in.Fail("duplicate point3D id (record " + std::to_string(record) + " repeats an earlier record's id)");
    }
  }
  in.ExpectEnd();
  return points;
}

// ------------------------------------------------------------------ text in

std::map<uint32_t, Camera> ReadCamerasText(const std::string& path) {
  TextLineReader in(path);
  LineFields fields;
  std::map<uint32_t, Camera> cameras;
  std::unordered_map<uint32_t, int64_t> line_of_id;
  std::string_view line;
  while (in.NextDataLine(&line)) {
    fields.Reset(in, line);
    if (fields.size() < 4) fields.Fail("expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS..., got " + std::string(line));
    const auto camera_id = fields.Integer<uint32_t>(0, "camera id");
    fields.set_element(ElementName::Id("camera", camera_id));
    const auto [previous, inserted] = line_of_id.emplace(camera_id, in.line_number());
    if (!inserted) fields.Fail("duplicate camera id (first defined on line " + std::to_string(previous->second) + ")");
    CameraModelId model{};
    try {
      model = CameraModelFromString(std::string(fields[1]));
    } catch (const Error& e) {
      fields.Fail(e.message());
    }
    const auto width = fields.Integer<uint64_t>(2, "width");
    const auto height = fields.Integer<uint64_t>(3, "height");
    const size_t num_params = CameraModelNumParams(model);
    if (fields.size() != 4 + num_params) {
      fields.Fail(std::string(fields[1]) + " takes " + std::to_string(num_params) + " params, got " +
                  std::to_string(fields.size() - 4));
    }
    std::vector<double> params(num_params);
    for (size_t i = 0; i < num_params; ++i) params[i] = fields.Double(4 + i, "camera param");
    Camera camera = Camera::Create(model, width, height, std::move(params), camera_id);
    try {
      camera.Check();
    } catch (const Error& e) {
      fields.Fail(e.message());
    }
    cameras.emplace(camera_id, std::move(camera));
  }
  return cameras;
}

void ParsePoints2DLine(const LineFields& fields, ColmapImage* image) {
  if (fields.size() % 3 != 0) {
    fields.Fail("POINTS2D line has " + std::to_string(fields.size()) +
                " fields, not a multiple of 3 (X Y POINT3D_ID per point)");
  }
  const size_t count = fields.size() / 3;
  image->points2D.resize(count);
  image->point3D_ids.resize(count);
  for (size_t i = 0; i < count; ++i) {
    image->points2D[i].x() = fields.FiniteDouble(3 * i, "point2D x");
    image->points2D[i].y() = fields.FiniteDouble(3 * i + 1, "point2D y");
    image->point3D_ids[i] =
        fields[3 * i + 2] == "-1" ? kInvalidPoint3DId : fields.Integer<uint64_t>(3 * i + 2, "point3D id");
  }
}

std::map<uint32_t, ColmapImage> ReadImagesText(const std::string& path) {
  TextLineReader in(path);
  LineFields fields;
  std::map<uint32_t, ColmapImage> images;
  std::unordered_map<uint32_t, int64_t> line_of_id;
  std::string_view line;
  while (in.NextDataLine(&line)) {
    fields.Reset(in, line);
    if (fields.size() != 10) {
      fields.Fail("expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME (10 fields), got " +
                  std::to_string(fields.size()) + (fields.size() > 10 ? " (names cannot contain spaces)" : ""));
    }
    ColmapImage image;
    image.image_id = fields.Integer<uint32_t>(0, "image id");
    fields.set_element(ElementName::Id("image", image.image_id));
    const auto [previous, inserted] = line_of_id.emplace(image.image_id, in.line_number());
    if (!inserted) fields.Fail("duplicate image id (first defined on line " + std::to_string(previous->second) + ")");
    const double qw = fields.Double(1, "qw");
    const double qx = fields.Double(2, "qx");
    const double qy = fields.Double(3, "qy");
    const double qz = fields.Double(4, "qz");
    image.cam_from_world.rotation = Eigen::Quaterniond(qw, qx, qy, qz);
    for (int i = 0; i < 3; ++i) image.cam_from_world.translation[i] = fields.Double(5 + i, "translation");
    if (const std::string problem = PoseProblem(image.cam_from_world); !problem.empty()) fields.Fail(problem);
    image.cam_from_world.rotation = NormalizeLikeColmap(image.cam_from_world.rotation);
    image.camera_id = fields.Integer<uint32_t>(8, "camera id");
    image.name = std::string(fields[9]);
    const ElementName element = fields.element();
    // The POINTS2D line follows directly, whatever it holds (COLMAP reads
    // the next line unconditionally; it may be empty).
    if (!in.NextLine(&line)) fields.Fail("the file ends before this image's POINTS2D line");
    fields.Reset(in, line, element);
    ParsePoints2DLine(fields, &image);
    images.emplace(image.image_id, std::move(image));
  }
  return images;
}

// The line of the first data line whose first field is `id`; only used to
// name both lines of a duplicate point3D id, so the map of every id's line
// need not be kept for millions of points.
int64_t FindPointLine(const std::string& path, uint64_t id) {
  TextLineReader in(path);
  std::string_view line;
  std::vector<std::string_view> fields;
  while (in.NextDataLine(&line)) {
    Split(line, &fields);
    uint64_t value = 0;
    if (!fields.empty() && ParseNumber(fields[0], &value) && value == id) return in.line_number();
  }
  return -1;
}

std::map<uint64_t, ColmapPoint3D> ReadPoints3DText(const std::string& path) {
  TextLineReader in(path);
  LineFields fields;
  std::map<uint64_t, ColmapPoint3D> points;
  std::string_view line;
  while (in.NextDataLine(&line)) {
    fields.Reset(in, line);
    if (fields.size() < 8 || fields.size() % 2 != 0) {
      fields.Fail("expected POINT3D_ID X Y Z R G B ERROR followed by (IMAGE_ID POINT2D_IDX) pairs, got " +
                  std::to_string(fields.size()) + " fields");
    }
    ColmapPoint3D point;
    point.point3D_id = fields.Integer<uint64_t>(0, "point3D id");
    fields.set_element(ElementName::Id("point3D", point.point3D_id));
    for (int i = 0; i < 3; ++i) point.xyz[i] = fields.FiniteDouble(1 + i, "coordinate");
    for (int i = 0; i < 3; ++i) point.color[i] = fields.Integer<uint8_t>(4 + i, "color channel");
    point.error = fields.Double(7, "error");
    point.track.resize((fields.size() - 8) / 2);
    for (size_t i = 0; i < point.track.size(); ++i) {
      point.track[i].image_id = fields.Integer<uint32_t>(8 + 2 * i, "track image id");
      point.track[i].point2D_idx = fields.Integer<uint32_t>(9 + 2 * i, "track point2D index");
    }
    const uint64_t point3D_id = point.point3D_id;
    if (!InsertById(&points, point3D_id, std::move(point))) {
      fields.Fail("duplicate point3D id (first defined on line " + std::to_string(FindPointLine(path, point3D_id)) +
                  ")");
    }
  }
  return points;
}

// ---------------------------------------------------------------- validation

struct Sources {
  std::string cameras;
  std::string images;
  std::string points3D;
};

void ValidateModel(const ColmapModel& model, const Sources& sources) {
  // Messages are only built on failure: this runs over every observation of
  // models with tens of millions of them.
  const auto fail = [](const std::string& file, const char* kind, uint64_t id, const std::string& message) {
    throw Error({file, -1, std::string(kind) + " " + std::to_string(id)}, message);
  };
  for (const auto& [camera_id, camera] : model.cameras) {
    if (camera.camera_id != camera_id) {
      fail(sources.cameras,
           "camera",
           camera_id,
           "the record's camera_id " + std::to_string(camera.camera_id) + " differs from its key");
    }
    camera.Check(sources.cameras);
  }

  // Where each image's points2D start in one flat array of "seen in a track"
  // flags, so that checking tracks against points2D is linear.
  struct ImageSlot {
    const ColmapImage* image;
    size_t first_point2D;
  };
  std::unordered_map<uint32_t, ImageSlot> slots;
  slots.reserve(model.images.size());
  std::unordered_map<std::string_view, uint32_t> image_of_name;
  image_of_name.reserve(model.images.size());
  size_t num_points2D = 0;
  for (const auto& [image_id, image] : model.images) {
    const auto fail_image = [&, id = image_id](const std::string& message) {
      fail(sources.images, "image", id, message);
    };
    if (image.image_id != image_id) {
      fail_image("the record's image_id " + std::to_string(image.image_id) + " differs from its key");
    }
    if (image.name.empty()) fail_image("the name is empty");
    if (image.name.find('\0') != std::string::npos) fail_image("the name contains a NUL character");
    if (image.name.size() >= BinaryReader::kMaxCStringBytes) fail_image("the name is longer than 64 KiB");
    const auto [other, unique] = image_of_name.emplace(image.name, image_id);
    if (!unique) fail_image("the name '" + image.name + "' is also used by image " + std::to_string(other->second));
    if (model.cameras.count(image.camera_id) == 0) {
      fail_image("camera " + std::to_string(image.camera_id) + " does not exist");
    }
    if (const std::string problem = PoseProblem(image.cam_from_world); !problem.empty()) fail_image(problem);
    if (image.points2D.size() != image.point3D_ids.size()) {
      fail_image(std::to_string(image.points2D.size()) + " points2D but " + std::to_string(image.point3D_ids.size()) +
                 " point3D ids");
    }
    for (size_t i = 0; i < image.points2D.size(); ++i) {
      if (!image.points2D[i].allFinite()) fail_image("point2D " + std::to_string(i) + " is not finite");
    }
    slots.emplace(image_id, ImageSlot{&image, num_points2D});
    num_points2D += image.points2D.size();
  }

  std::vector<uint8_t> in_track(num_points2D, 0);
  for (const auto& [point3D_id, point] : model.points3D) {
    const auto fail_point = [&, id = point3D_id](const std::string& message) {
      fail(sources.points3D, "point3D", id, message);
    };
    if (point.point3D_id != point3D_id) {
      fail_point("the record's point3D_id " + std::to_string(point.point3D_id) + " differs from its key");
    }
    if (point3D_id == kInvalidPoint3DId) fail_point("the id 2^64-1 is reserved for 'no point3D'");
    if (!point.xyz.allFinite()) fail_point("the position is not finite");
    for (size_t k = 0; k < point.track.size(); ++k) {
      const TrackElement& element = point.track[k];
      const auto fail_element = [&](const std::string& message) {
        fail_point("track element " + std::to_string(k) + " (image " + std::to_string(element.image_id) + ", point2D " +
                   std::to_string(element.point2D_idx) + ")" + message);
      };
      const auto slot = slots.find(element.image_id);
      if (slot == slots.end()) fail_element(": the image does not exist");
      const ColmapImage& image = *slot->second.image;
      if (element.point2D_idx >= image.points2D.size()) {
        fail_element(": the image has only " + std::to_string(image.points2D.size()) + " points2D");
      }
      const uint64_t observed = image.point3D_ids[element.point2D_idx];
      if (observed != point3D_id) {
        fail_element(": that point2D names " + (observed == kInvalidPoint3DId ? std::string("no point3D")
                                                                              : "point3D " + std::to_string(observed)));
      }
      uint8_t& seen = in_track[slot->second.first_point2D + element.point2D_idx];
      if (seen != 0) fail_element(" appears twice in the track");
      seen = 1;
    }
  }

  for (const auto& [image_id, image] : model.images) {
    const size_t first = slots.at(image_id).first_point2D;
    for (size_t i = 0; i < image.point3D_ids.size(); ++i) {
      const uint64_t point3D_id = image.point3D_ids[i];
      if (point3D_id == kInvalidPoint3DId || in_track[first + i] != 0) continue;
      const std::string what = "point2D " + std::to_string(i) + " names point3D " + std::to_string(point3D_id);
      if (model.points3D.count(point3D_id) == 0)
        fail(sources.images, "image", image_id, what + ", which does not exist");
      fail(sources.images,
           "image",
           image_id,
           what + ", whose track does not contain (image " + std::to_string(image_id) + ", point2D " +
               std::to_string(i) + ")");
    }
  }
}

// ------------------------------------------------------------------- output

// COLMAP writes doubles through a stream with precision(17), i.e. like
// printf("%.17g").
constexpr int kColmapPrecision = 17;

void WriteCamerasBinary(const ColmapModel& model, ChunkedWriter* out) {
  ChunkedWriter& w = *out;
  w.PutBinary<uint64_t>(model.cameras.size());
  for (const auto& [camera_id, camera] : model.cameras) {
    w.PutBinary<uint32_t>(camera_id);
    w.PutBinary<int32_t>(static_cast<int32_t>(camera.model));
    w.PutBinary<uint64_t>(camera.width);
    w.PutBinary<uint64_t>(camera.height);
    for (const double param : camera.params) w.PutBinary<double>(param);
  }
  out->Flush();
}

void WriteImagesBinary(const ColmapModel& model, ChunkedWriter* out) {
  ChunkedWriter& w = *out;
  w.PutBinary<uint64_t>(model.images.size());
  for (const auto& [image_id, image] : model.images) {
    w.PutBinary<uint32_t>(image_id);
    const Eigen::Quaterniond q = NormalizeLikeColmap(image.cam_from_world.rotation);
    for (const double value : {q.w(), q.x(), q.y(), q.z()}) w.PutBinary<double>(value);
    for (int i = 0; i < 3; ++i) w.PutBinary<double>(image.cam_from_world.translation[i]);
    w.PutBinary<uint32_t>(image.camera_id);
    w.Put(image.name).Put('\0');
    w.PutBinary<uint64_t>(image.points2D.size());
    for (size_t i = 0; i < image.points2D.size(); ++i) {
      w.PutBinary<double>(image.points2D[i].x());
      w.PutBinary<double>(image.points2D[i].y());
      w.PutBinary<uint64_t>(image.point3D_ids[i]);
    }
  }
  out->Flush();
}

void WritePoints3DBinary(const ColmapModel& model, ChunkedWriter* out) {
  ChunkedWriter& w = *out;
  w.PutBinary<uint64_t>(model.points3D.size());
  for (const auto& [point3D_id, point] : model.points3D) {
    w.PutBinary<uint64_t>(point3D_id);
    for (int i = 0; i < 3; ++i) w.PutBinary<double>(point.xyz[i]);
    for (const uint8_t channel : point.color) w.PutBinary<uint8_t>(channel);
    w.PutBinary<double>(point.error);
    w.PutBinary<uint64_t>(point.track.size());
    for (const TrackElement& element : point.track) {
      w.PutBinary<uint32_t>(element.image_id);
      w.PutBinary<uint32_t>(element.point2D_idx);
    }
  }
  out->Flush();
}

// The header comments are COLMAP 3.8's, character for character, including
// its statistics: "mean observations per image" and "mean track length" are
// both the number of observations in the images divided by the number of
// images and of points3D respectively (0 when there are none).
double MeanOrZero(size_t total, size_t count) {
  return count == 0 ? 0.0 : static_cast<double>(total) / static_cast<double>(count);
}

void WriteCamerasText(const ColmapModel& model, ChunkedWriter* out) {
  ChunkedWriter& w = *out;
  w.Put("# Camera list with one line of data per camera:\n")
      .Put("#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n")
      .Put("# Number of cameras: ")
      .PutInt(model.cameras.size())
      .Put('\n');
  for (const auto& [camera_id, camera] : model.cameras) {
    w.PutInt(camera_id)
        .Put(' ')
        .Put(CameraModelToString(camera.model))
        .Put(' ')
        .PutInt(camera.width)
        .Put(' ')
        .PutInt(camera.height);
    for (const double param : camera.params) {
      w.Put(' ').Put(param, kColmapPrecision);
    }
    w.Put('\n');
  }
  out->Flush();
}

void WriteImagesText(const ColmapModel& model, ChunkedWriter* out) {
  ChunkedWriter& w = *out;
  w.Put("# Image list with two lines of data per image:\n")
      .Put("#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n")
      .Put("#   POINTS2D[] as (X, Y, POINT3D_ID)\n")
      .Put("# Number of images: ")
      .PutInt(model.images.size())
      .Put(", mean observations per image: ")
      .Put(MeanOrZero(model.NumObservations(), model.images.size()), kColmapPrecision)
      .Put('\n');
  for (const auto& [image_id, image] : model.images) {
    w.PutInt(image_id);
    const Eigen::Quaterniond q = NormalizeLikeColmap(image.cam_from_world.rotation);
    for (const double value : {q.w(), q.x(), q.y(), q.z()}) {
      w.Put(' ').Put(value, kColmapPrecision);
    }
    for (int i = 0; i < 3; ++i) {
      w.Put(' ').Put(image.cam_from_world.translation[i], kColmapPrecision);
    }
    w.Put(' ').PutInt(image.camera_id).Put(' ').Put(image.name).Put('\n');
    for (size_t i = 0; i < image.points2D.size(); ++i) {
      if (i > 0) w.Put(' ');
      w.Put(image.points2D[i].x(), kColmapPrecision).Put(' ').Put(image.points2D[i].y(), kColmapPrecision).Put(' ');
      if (image.point3D_ids[i] == kInvalidPoint3DId) {
        w.Put("-1");
      } else {
        w.PutInt(image.point3D_ids[i]);
      }
    }
    w.Put('\n');
  }
  out->Flush();
}

void WritePoints3DText(const ColmapModel& model, ChunkedWriter* out) {
  ChunkedWriter& w = *out;
  w.Put("# 3D point list with one line of data per point:\n")
      .Put("#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n")
      .Put("# Number of points: ")
      .PutInt(model.points3D.size())
      .Put(", mean track length: ")
      .Put(MeanOrZero(model.NumObservations(), model.points3D.size()), kColmapPrecision)
      .Put('\n');
  for (const auto& [point3D_id, point] : model.points3D) {
    w.PutInt(point3D_id);
    for (int i = 0; i < 3; ++i) {
      w.Put(' ').Put(point.xyz[i], kColmapPrecision);
    }
    for (const uint8_t channel : point.color) {
      w.Put(' ').PutInt(static_cast<int>(channel));
    }
    w.Put(' ').Put(point.error, kColmapPrecision);
    // COLMAP writes "ERROR " and then the track without its trailing space,
    // so a point with an empty track ends in a space.
    w.Put(' ');
    for (size_t k = 0; k < point.track.size(); ++k) {
      if (k > 0) w.Put(' ');
      w.PutInt(point.track[k].image_id).Put(' ').PutInt(point.track[k].point2D_idx);
    }
    w.Put('\n');
  }
  out->Flush();
}

}  // namespace

size_t ColmapImage::NumObservations() const {
  size_t count = 0;
  for (const uint64_t id : point3D_ids) count += id != kInvalidPoint3DId ? 1 : 0;
  return count;
}

const ColmapImage* ColmapModel::FindImageByName(const std::string& name) const {
  for (const auto& [image_id, image] : images) {
    if (image.name == name) return &image;
  }
  return nullptr;
}

const ColmapImage& ColmapModel::ImageByName(const std::string& name) const {
  const ColmapImage* image = FindImageByName(name);
  if (image == nullptr) throw Error({}, "no image named '" + name + "' in the COLMAP model");
  return *image;
}

std::unordered_map<std::string, uint32_t> ColmapModel::ImageIdsByName() const {
  std::unordered_map<std::string, uint32_t> ids;
  ids.reserve(images.size());
  for (const auto& [image_id, image] : images) ids.emplace(image.name, image_id);
  return ids;
}

size_t ColmapModel::NumObservations() const {
  size_t count = 0;
  for (const auto& [image_id, image] : images) count += image.NumObservations();
  return count;
}

void ColmapModel::Validate(const std::string& source) const {
  ValidateModel(*this, Sources{source, source, source});
}

std::string ColmapModelFormatToString(ColmapModelFormat format) {
  return format == ColmapModelFormat::kText ? "text" : "binary";
}

ColmapModelFormat ColmapModelFormatFromString(const std::string& name) {
  if (name == "text" || name == "TXT") return ColmapModelFormat::kText;
  if (name == "binary" || name == "BIN") return ColmapModelFormat::kBinary;
  throw Error({}, "unknown COLMAP model format '" + name + "' (expected text, binary, TXT or BIN)");
}

ColmapModel ReadColmapModelBinary(const std::string& folder) {
  const Sources sources{
      JoinPath(folder, "cameras.bin"), JoinPath(folder, "images.bin"), JoinPath(folder, "points3D.bin")};
  ColmapModel model;
  model.cameras = ReadCamerasBinary(sources.cameras);
  model.images = ReadImagesBinary(sources.images);
  model.points3D = ReadPoints3DBinary(sources.points3D);
  ValidateModel(model, sources);
  return model;
}

ColmapModel ReadColmapModelText(const std::string& folder) {
  const Sources sources{
      JoinPath(folder, "cameras.txt"), JoinPath(folder, "images.txt"), JoinPath(folder, "points3D.txt")};
  ColmapModel model;
  model.cameras = ReadCamerasText(sources.cameras);
  model.images = ReadImagesText(sources.images);
  model.points3D = ReadPoints3DText(sources.points3D);
  ValidateModel(model, sources);
  return model;
}

ColmapModel ReadColmapModel(const std::string& folder) {
  std::error_code ec;
  if (!std::filesystem::is_directory(folder.empty() ? "." : folder, ec)) {
    throw Error({folder}, "COLMAP model folder does not exist");
  }
  const auto count_existing = [&](const char* extension) {
    int count = 0;
    for (const char* stem : {"cameras", "images", "points3D"}) {
      count += std::filesystem::exists(JoinPath(folder, std::string(stem) + extension), ec) ? 1 : 0;
    }
    return count;
  };
  const int num_binary = count_existing(".bin");
  if (num_binary == 3) return ReadColmapModelBinary(folder);
  if (count_existing(".txt") > 0) return ReadColmapModelText(folder);
  if (num_binary > 0) return ReadColmapModelBinary(folder);  // names the missing .bin file
  throw Error({folder}, "no COLMAP model: expected cameras, images and points3D as .bin or .txt files");
}

void WriteColmapModel(const ColmapModel& model, const std::string& folder, ColmapModelFormat format) {
  std::error_code ec;
  if (!std::filesystem::is_directory(folder.empty() ? "." : folder, ec)) {
    throw Error({folder}, "output folder does not exist");
  }
  const bool text = format == ColmapModelFormat::kText;
  const std::string extension = text ? ".txt" : ".bin";
  const Sources paths{JoinPath(folder, "cameras" + extension),
                      JoinPath(folder, "images" + extension),
                      JoinPath(folder, "points3D" + extension)};
  ValidateModel(model, paths);
  if (text) {
    for (const auto& [image_id, image] : model.images) {
      for (const char c : image.name) {
        ThrowUnless(!IsSpace(c),
                    {paths.images, -1, "image " + std::to_string(image_id)},
                    "the name '" + image.name +
                        "' contains whitespace, which COLMAP's text format cannot store (write binary instead)");
      }
    }
    // COLMAP 3.8 parses text point3D ids with std::stoll and aborts on larger
    // ones (its binary format holds any uint64).
    if (!model.points3D.empty() && model.points3D.rbegin()->first > uint64_t(std::numeric_limits<int64_t>::max())) {
      throw Error({paths.points3D, -1, "point3D " + std::to_string(model.points3D.rbegin()->first)},
                  "ids above 2^63-1 cannot be read back from COLMAP's text format by COLMAP (write binary instead)");
    }
  }
  // All three files are complete before any is renamed into place.
  AtomicOutputFile cameras(paths.cameras);
  AtomicOutputFile images(paths.images);
  AtomicOutputFile points3D(paths.points3D);
  ChunkedWriter cameras_out(cameras.stream());
  ChunkedWriter images_out(images.stream());
  ChunkedWriter points3D_out(points3D.stream());
  if (text) {
    WriteCamerasText(model, &cameras_out);
    WriteImagesText(model, &images_out);
    WritePoints3DText(model, &points3D_out);
  } else {
    WriteCamerasBinary(model, &cameras_out);
    WriteImagesBinary(model, &images_out);
    WritePoints3DBinary(model, &points3D_out);
  }
  cameras.Commit();
  images.Commit();
  points3D.Commit();
}

}  // namespace meshloc::mesh
