// COLMAP sparse models (cameras, images, points3D) in text and binary form,
// byte-compatible with what COLMAP 3.8's `colmap model_converter` reads and
// writes:
//
//  - Binary (little-endian): cameras.bin = uint64 count, then per camera
//    uint32 id, int32 model id, uint64 width, uint64 height, double params[n];
//    images.bin = uint64 count, then per image uint32 id, double qw qx qy qz,
//    double tx ty tz, uint32 camera id, NUL-terminated name, uint64 number of
//    points2D, then per point2D double x, double y, uint64 point3D id
//    (2^64-1 = none); points3D.bin = uint64 count, then per point uint64 id,
//    double x y z, uint8 r g b, double error, uint64 track length, then per
//    track element uint32 image id, uint32 point2D index.
//  - Text: '#' comment lines (COLMAP writes a three- or four-line header with
//    counts), one line per camera "ID MODEL WIDTH HEIGHT PARAMS...", two lines
//    per image ("ID QW QX QY QZ TX TY TZ CAMERA_ID NAME" and "X Y POINT3D_ID
//    ..." with -1 for none; that line may be empty), one line per point
//    "ID X Y Z R G B ERROR IMAGE_ID POINT2D_IDX ...". Doubles are written
//    like C's "%.17g" (COLMAP's stream precision 17), so they round-trip.
//    COLMAP splits text lines at spaces and parses point3D ids with
//    std::stoll, so text models cannot hold image names with whitespace or
//    point3D ids above 2^63-1; binary models can.
//
// Quaternions: COLMAP normalizes image rotations when it reads and again when
// it writes; meshloc does the same with the same floating-point operations,
// so a model converted by meshloc has the same bytes as one converted by
// COLMAP. Records are written in ascending id order; COLMAP writes them in the
// iteration order of its hash tables, so files written by the two programs
// hold the same records, byte for byte, but possibly in a different order.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/rigid3.h"

namespace meshloc::mesh {

inline constexpr uint64_t kInvalidPoint3DId = std::numeric_limits<uint64_t>::max();

struct ColmapImage {
  uint32_t image_id = 0;
  uint32_t camera_id = 0;
  std::string name;  // relative to the dataset's images/ folder
  Rigid3 cam_from_world;
  std::vector<Eigen::Vector2d> points2D;  // pixels (COLMAP convention)
  std::vector<uint64_t> point3D_ids;      // kInvalidPoint3DId where untriangulated

  // Number of points2D with a 3D point (COLMAP's "observations").
  size_t NumObservations() const;
};

struct TrackElement {
  uint32_t image_id = 0;
  uint32_t point2D_idx = 0;

  bool operator==(const TrackElement&) const = default;
};

struct ColmapPoint3D {
  uint64_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::array<uint8_t, 3> color{0, 0, 0};
  double error = -1.0;  // mean reprojection error in pixels; -1 if unknown
  std::vector<TrackElement> track;
};

// Ordered maps so that writing is deterministic (ascending ids). The map keys
// must equal the records' own ids (Validate checks).
struct ColmapModel {
  std::map<uint32_t, Camera> cameras;
  std::map<uint32_t, ColmapImage> images;
  std::map<uint64_t, ColmapPoint3D> points3D;

  // Image by name; throws meshloc::Error if absent. Linear in the number of
  // images: callers that look up many names build ImageIdsByName() once.
  const ColmapImage& ImageByName(const std::string& name) const;
  const ColmapImage* FindImageByName(const std::string& name) const;
  std::unordered_map<std::string, uint32_t> ImageIdsByName() const;

  // Sum of NumObservations() over all images.
  size_t NumObservations() const;

  // Checks that the model is what COLMAP would accept and means what it says:
  // map keys equal record ids; every camera passes Camera::Check; every image
  // has a non-empty name shorter than 64 KiB without NUL characters, unique
  // among the images, an
  // existing camera, a finite pose with a non-zero quaternion, finite points2D
  // and as many point3D ids as points2D; every point3D has a valid id, a
  // finite position, and track elements that name an existing image and one
  // of its points2D whose point3D id is this point, each at most once; and
  // every point2D that names a point3D is in that point's track. Throws
  // meshloc::Error naming `source` and the offending element ("image 12",
  // "point3D 7"). Linear in the model size.
  void Validate(const std::string& source) const;
};

enum class ColmapModelFormat { kText, kBinary };

// "text" / "binary"; FromString also takes COLMAP's "TXT" / "BIN" and throws
// meshloc::Error for anything else.
std::string ColmapModelFormatToString(ColmapModelFormat format);
ColmapModelFormat ColmapModelFormatFromString(const std::string& name);

// Reads cameras/images/points3D.{txt,bin} from `folder`; picks binary when
// all three .bin files exist, else text (each missing file is then an
// error). Quaternions are normalized as COLMAP does. The result passes
// Validate(); any problem throws meshloc::Error naming the file and the line
// (text) or the element (binary, e.g. "image 12") and byte offset.
ColmapModel ReadColmapModel(const std::string& folder);
ColmapModel ReadColmapModelText(const std::string& folder);
ColmapModel ReadColmapModelBinary(const std::string& folder);

// Writes the three files into `folder`, which must exist. The model is
// validated first (see Validate); for text, an image name with whitespace or
// a point3D id above 2^63-1 is an error naming the element (see above).
// The three files are written to temporary names and renamed into place
// only after all three are complete (AtomicOutputFile).
void WriteColmapModel(const ColmapModel& model, const std::string& folder, ColmapModelFormat format);

}  // namespace meshloc::mesh
