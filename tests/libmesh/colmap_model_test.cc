#include "libmesh/colmap_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <tuple>
#include <vector>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using meshloc::testing::ReadTextFile;
using meshloc::testing::RunCommand;
using meshloc::testing::ScratchDir;
using meshloc::testing::WriteTextFile;
using ::testing::HasSubstr;

namespace fs = std::filesystem;

// The reference implementation these tests compare against. Missing is a
// failure, not a skip: scripts/install_deps.sh installs Debian's colmap 3.8.
constexpr char kColmap[] = "/usr/bin/colmap";

void ColmapConvert(const fs::path& input, const fs::path& output, const char* type) {
  ASSERT_TRUE(fs::exists(kColmap)) << "COLMAP is required for these tests and was not found at " << kColmap
                                   << " (Debian package colmap, installed by scripts/install_deps.sh)";
  fs::create_directories(output);
  const auto result = RunCommand(std::string(kColmap) + " model_converter --input_path '" + input.string() +
                                 "' --output_path '" + output.string() + "' --output_type " + type);
  ASSERT_EQ(result.exit_code, 0) << "colmap model_converter failed:\n" << result.output;
}

uint64_t Bits(double value) {
  return std::bit_cast<uint64_t>(value);
}

// COLMAP's quaternion normalization, written out independently of the code
// under test: Eigen's SSE2 Vector4d norm sums (qw² + qy²) + (qx² + qz²).
Eigen::Quaterniond ColmapNormalized(const Eigen::Quaterniond& q) {
  const double norm = std::sqrt((q.w() * q.w() + q.y() * q.y()) + (q.x() * q.x() + q.z() * q.z()));
  return Eigen::Quaterniond(q.w() / norm, q.x() / norm, q.y() / norm, q.z() / norm);
}

// A random rotation that COLMAP's normalization maps to itself bit for bit.
// COLMAP normalizes on reading and again on writing, and floating-point
// normalization is not idempotent for about a third of unit quaternions, so
// only such fixed points come back unchanged from a write -> colmap -> read
// round trip. (ConvertsUnnormalizedQuaternionsLikeColmap covers the others.)
Eigen::Quaterniond FixedPointRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  for (;;) {
    const Eigen::Quaterniond q =
        ColmapNormalized(Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)));
    if (ColmapNormalized(q).coeffs() == q.coeffs()) return q;
  }
}

// Cameras of every supported model, images with subfolder and non-ASCII names
// (one without points2D, one without observations), points2D with and without
// 3D points, points3D with tracks of 1-5 elements and one with an empty
// track, ids that are neither contiguous nor small. Doubles use all 53 bits.
ColmapModel MakeModel(uint64_t seed = 7, int points2D_scale = 1) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const auto jitter = [&](double v) { return v * (1.0 + 1e-3 * (unit(rng) - 0.5)); };
  ColmapModel model;
  const auto add_camera = [&](uint32_t id, CameraModelId kind, uint64_t w, uint64_t h, std::vector<double> p) {
    for (size_t i = 0; i < p.size(); ++i) p[i] = jitter(p[i]);
    model.cameras[id] = Camera::Create(kind, w, h, p, id);
  };
  add_camera(1, CameraModelId::kSimplePinhole, 1600, 1200, {1469.2, 800, 600});
  add_camera(2, CameraModelId::kPinhole, 1024, 768, {868.99, 866.1, 525.94, 420.21});
  add_camera(3, CameraModelId::kSimpleRadial, 1600, 1200, {1469.2, 800, 600, -0.0353019});
  add_camera(7, CameraModelId::kRadial, 640, 480, {500.1, 320, 240, -0.05, 0.01});
  add_camera(9, CameraModelId::kOpenCV, 1920, 1080, {1500.5, 1498.25, 960.1, 540.2, -0.1, 0.05, 0.001, -0.0005});
  add_camera(12,
             CameraModelId::kFullOpenCV,
             800,
             600,
             {700, 701, 400, 300, -0.2, 0.1, 0.001, 0.002, -0.01, 0.03, 0.002, 0.0001});

  struct ImageSpec {
    uint32_t id, camera_id;
    const char* name;
    int num_points2D;
  };
  const ImageSpec specs[] = {
      {1, 1, "db/1.jpg", 40},
      {2, 2, "db/2.jpg", 25},
      {5, 3, "query/day/milestone/2010-10-30_17-47-25_73.jpg", 30},
      {40, 7, "query/night/nexus5x/IMG_20161227_173326.jpg", 12},
      {41,
       9,
       "sequence/\xc3\xbcnic\xc3\xb6"
       "de.png",
       20},
      {77, 1, "db/unobserved.jpg", 15},
      {1000, 12, "db/no_points.jpg", 0},
  };
  for (const ImageSpec& spec : specs) {
    ColmapImage image;
    image.image_id = spec.id;
    image.camera_id = spec.camera_id;
    image.name = spec.name;
    image.cam_from_world.rotation = FixedPointRotation(rng);
    image.cam_from_world.translation = Eigen::Vector3d(10 * unit(rng) - 5, 3 * unit(rng), -100 * unit(rng));
    const Camera& camera = model.cameras.at(spec.camera_id);
    for (int i = 0; i < spec.num_points2D * points2D_scale; ++i) {
      image.points2D.emplace_back(camera.width * unit(rng), camera.height * unit(rng));
    }
    image.point3D_ids.assign(image.points2D.size(), kInvalidPoint3DId);
    model.images[spec.id] = image;
  }
  // Values whose text forms need care: exact integers, negative zero, tiny
  // and huge magnitudes.
  model.images[1].points2D[0] = Eigen::Vector2d(0.5, 12);
  model.images[1].points2D[1] = Eigen::Vector2d(-0.0, 1e-7);
  model.images[2].cam_from_world.translation = Eigen::Vector3d(-0.0, 2e-300, 1e20);

  // Tracks over free observations of the images that get observations.
  std::vector<std::pair<uint32_t, uint32_t>> free;
  for (const auto& [id, image] : model.images) {
    if (id == 77) continue;
    for (uint32_t i = 0; i < image.points2D.size(); ++i) free.emplace_back(id, i);
  }
  std::shuffle(free.begin(), free.end(), rng);
  const uint64_t ids[] = {
      1, 2, 3, 10, 11, 500, 501, 502, (uint64_t{1} << 40) + 5, uint64_t(std::numeric_limits<int64_t>::max())};
  size_t next = 0;
  for (int k = 0; next + 5 < free.size(); ++k) {
    ColmapPoint3D point;
    point.point3D_id = k < 10 ? ids[k] : 1000 + 3 * k;
    point.xyz = Eigen::Vector3d(100 * unit(rng) - 50, 20 * unit(rng), 1e3 * unit(rng));
    point.color = {uint8_t(rng()), uint8_t(rng()), uint8_t(rng())};
    point.error = k % 7 == 0 ? -1.0 : 2 * unit(rng);
    const size_t length = 1 + rng() % 5;
    for (size_t j = 0; j < length; ++j, ++next) {
      const auto [image_id, idx] = free[next];
      point.track.push_back({image_id, idx});
      model.images[image_id].point3D_ids[idx] = point.point3D_id;
    }
    model.points3D[point.point3D_id] = point;
  }
  ColmapPoint3D lonely;
  lonely.point3D_id = 999999;
  lonely.xyz = Eigen::Vector3d(1, 2, 3);
  lonely.error = 0.25;
  model.points3D[lonely.point3D_id] = lonely;
  model.Validate("MakeModel");
  return model;
}

std::vector<uint64_t> BitsOf(const std::vector<double>& values) {
  std::vector<uint64_t> bits;
  for (const double value : values) bits.push_back(Bits(value));
  return bits;
}

std::vector<uint64_t> BitsOf(const Rigid3& pose) {
  const Eigen::Quaterniond& q = pose.rotation;
  const Eigen::Vector3d& t = pose.translation;
  return BitsOf({q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()});
}

std::vector<uint64_t> BitsOf(const std::vector<Eigen::Vector2d>& points) {
  std::vector<uint64_t> bits;
  for (const Eigen::Vector2d& p : points) bits.insert(bits.end(), {Bits(p.x()), Bits(p.y())});
  return bits;
}

// Exact equality, doubles compared bit for bit (so -0 differs from 0).
void ExpectModelsEqual(const ColmapModel& a, const ColmapModel& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (const auto& [id, camera] : a.cameras) {
    ASSERT_EQ(b.cameras.count(id), 1u) << "camera " << id;
    const Camera& other = b.cameras.at(id);
    EXPECT_EQ(std::tie(camera.camera_id, camera.model, camera.width, camera.height),
              std::tie(other.camera_id, other.model, other.width, other.height))
        << "camera " << id;
    EXPECT_EQ(BitsOf(camera.params), BitsOf(other.params)) << "camera " << id;
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, image] : a.images) {
    ASSERT_EQ(b.images.count(id), 1u) << "image " << id;
    const ColmapImage& other = b.images.at(id);
    EXPECT_EQ(std::tie(image.image_id, image.camera_id, image.name, image.point3D_ids),
              std::tie(other.image_id, other.camera_id, other.name, other.point3D_ids))
        << "image " << id;
    EXPECT_EQ(BitsOf(image.cam_from_world), BitsOf(other.cam_from_world)) << "image " << id;
    EXPECT_EQ(BitsOf(image.points2D), BitsOf(other.points2D)) << "image " << id;
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  for (const auto& [id, point] : a.points3D) {
    ASSERT_EQ(b.points3D.count(id), 1u) << "point3D " << id;
    const ColmapPoint3D& other = b.points3D.at(id);
    EXPECT_EQ(std::tie(point.point3D_id, point.color, point.track),
              std::tie(other.point3D_id, other.color, other.track))
        << "point3D " << id;
    EXPECT_EQ(BitsOf({point.xyz.x(), point.xyz.y(), point.xyz.z(), point.error}),
              BitsOf({other.xyz.x(), other.xyz.y(), other.xyz.z(), other.error}))
        << "point3D " << id;
  }
}

// ------------------------------------------------ record-level comparison
//
// COLMAP 3.8 writes records in the iteration order of its hash tables
// (std::unordered_map), which depends on insertion order and rehashing, not
// on the ids; meshloc writes ascending ids. The files are therefore compared
// as header + the set of records, each record byte for byte (binary) or
// character for character (text), split by the layout below, written here
// independently of the reader under test.

struct Records {
  std::string header;
  std::map<uint64_t, std::string> by_id;
  std::vector<uint64_t> order;  // ids in file order
};

template <typename T>
T Load(const std::string& bytes, size_t offset) {
  T value;
  EXPECT_LE(offset + sizeof(T), bytes.size());
  if (offset + sizeof(T) > bytes.size()) return T{};
  std::memcpy(&value, bytes.data() + offset, sizeof(T));
  return value;
}

// kind: "cameras", "images" or "points3D".
Records SplitBinary(const std::string& kind, const std::string& bytes) {
  static const std::map<int32_t, size_t> kNumParams = {{0, 3}, {1, 4}, {2, 4}, {3, 5}, {4, 8}, {6, 12}};
  Records records;
  records.header = bytes.substr(0, 8);
  const uint64_t count = Load<uint64_t>(bytes, 0);
  size_t pos = 8;
  for (uint64_t r = 0; r < count && pos < bytes.size(); ++r) {
    const size_t begin = pos;
    uint64_t id = 0;
    if (kind == "cameras") {
      id = Load<uint32_t>(bytes, pos);
      pos += 4 + 4 + 8 + 8 + 8 * kNumParams.at(Load<int32_t>(bytes, pos + 4));
    } else if (kind == "images") {
      id = Load<uint32_t>(bytes, pos);
      pos = bytes.find('\0', pos + 64) + 1;
      pos += 8 + 24 * Load<uint64_t>(bytes, pos);
    } else {
      id = Load<uint64_t>(bytes, pos);
      pos += 8 + 24 + 3 + 8;
      pos += 8 + 8 * Load<uint64_t>(bytes, pos);
    }
    EXPECT_LE(pos, bytes.size());
    records.by_id[id] = bytes.substr(begin, pos - begin);
    records.order.push_back(id);
  }
  EXPECT_EQ(records.order.size(), count);
  EXPECT_EQ(pos, bytes.size()) << kind;
  return records;
}

// Text: the '#' header lines, then records of one line (two for images).
Records SplitText(const std::string& kind, const std::string& text) {
  Records records;
  std::vector<std::string> lines;
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t end = text.find('\n', pos);
    EXPECT_NE(end, std::string::npos) << "last line without newline";
    if (end == std::string::npos) break;
    lines.push_back(text.substr(pos, end - pos + 1));
    pos = end + 1;
  }
  size_t i = 0;
  while (i < lines.size() && lines[i][0] == '#') records.header += lines[i++];
  const size_t per_record = kind == "images" ? 2 : 1;
  for (; i + per_record <= lines.size(); i += per_record) {
    const uint64_t id = std::stoull(lines[i].substr(0, lines[i].find(' ')));
    records.by_id[id] = lines[i] + (per_record == 2 ? lines[i + 1] : "");
    records.order.push_back(id);
  }
  EXPECT_EQ(i, lines.size()) << kind;
  return records;
}

void ExpectSameFiles(const fs::path& ours, const fs::path& colmaps, bool binary) {
  for (const std::string kind : {"cameras", "images", "points3D"}) {
    const std::string file = kind + (binary ? ".bin" : ".txt");
    const std::string a = ReadTextFile((ours / file).string());
    const std::string b = ReadTextFile((colmaps / file).string());
    EXPECT_EQ(a.size(), b.size()) << file;
    const Records ra = binary ? SplitBinary(kind, a) : SplitText(kind, a);
    const Records rb = binary ? SplitBinary(kind, b) : SplitText(kind, b);
    EXPECT_EQ(ra.header, rb.header) << file;
    ASSERT_EQ(ra.by_id.size(), rb.by_id.size()) << file;
    for (const auto& [id, bytes] : ra.by_id) {
      ASSERT_EQ(rb.by_id.count(id), 1u) << file << " lacks record " << id;
      EXPECT_TRUE(bytes == rb.by_id.at(id)) << file << ": record " << id << " differs"
                                            << (binary ? "" : ":\nours:   " + bytes + "colmap: " + rb.by_id.at(id));
    }
    EXPECT_TRUE(std::is_sorted(ra.order.begin(), ra.order.end())) << "meshloc writes ascending ids: " << file;
  }
}

TEST(ColmapProgram, IsVersion38) {
  ASSERT_TRUE(fs::exists(kColmap)) << "COLMAP is required for these tests and was not found at " << kColmap;
  const auto result = RunCommand(std::string(kColmap) + " help");
  EXPECT_THAT(result.output, HasSubstr("COLMAP 3.8")) << "these tests pin COLMAP 3.8's formats";
}

// (1) Our binary files are what COLMAP writes for the same model.
TEST(ColmapModelIo, BinaryMatchesColmapByteForByte) {
  ScratchDir dir;
  const ColmapModel model = MakeModel();
  fs::create_directories(dir.path() / "ours");
  WriteColmapModel(model, dir.File("ours"), ColmapModelFormat::kBinary);
  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "ours", dir.path() / "colmap", "BIN"));
  ExpectSameFiles(dir.path() / "ours", dir.path() / "colmap", /*binary=*/true);
}

// (2) COLMAP reads our text files as the model our binary files hold.
TEST(ColmapModelIo, TextConvertedByColmapMatchesOurBinary) {
  ScratchDir dir;
  const ColmapModel model = MakeModel();
  fs::create_directories(dir.path() / "text");
  fs::create_directories(dir.path() / "bin");
  WriteColmapModel(model, dir.File("text"), ColmapModelFormat::kText);
  WriteColmapModel(model, dir.File("bin"), ColmapModelFormat::kBinary);
  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "text", dir.path() / "colmap", "BIN"));
  ExpectSameFiles(dir.path() / "bin", dir.path() / "colmap", /*binary=*/true);
}

// (3) COLMAP's text output reads back to the original model exactly: COLMAP
// prints 17 significant digits, which round-trip every double.
TEST(ColmapModelIo, ColmapTextReadsBackExactly) {
  ScratchDir dir;
  const ColmapModel model = MakeModel();
  fs::create_directories(dir.path() / "bin");
  WriteColmapModel(model, dir.File("bin"), ColmapModelFormat::kBinary);
  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "bin", dir.path() / "colmap", "TXT"));
  ExpectModelsEqual(ReadColmapModelText(dir.File("colmap")), model);
  ExpectModelsEqual(ReadColmapModel(dir.File("colmap")), model);
}

// (4) Our text files are COLMAP's, header comments (with its statistics) and
// every record character for character; only the record order differs.
TEST(ColmapModelIo, TextMatchesColmapCharacterForCharacter) {
  ScratchDir dir;
  const ColmapModel model = MakeModel();
  fs::create_directories(dir.path() / "text");
  fs::create_directories(dir.path() / "bin");
  WriteColmapModel(model, dir.File("text"), ColmapModelFormat::kText);
  WriteColmapModel(model, dir.File("bin"), ColmapModelFormat::kBinary);
  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "bin", dir.path() / "colmap", "TXT"));
  ExpectSameFiles(dir.path() / "text", dir.path() / "colmap", /*binary=*/false);
  // The statistics are not trivial here (means with many digits).
  EXPECT_THAT(ReadTextFile(dir.File("text/images.txt")), HasSubstr("# Number of images: 7, mean observations"));
}

// Quaternions that are neither unit length nor fixed points of normalization
// (as other tools write them): meshloc's read + write produces COLMAP's bytes,
// in both formats, because it normalizes with the same operations.
TEST(ColmapModelIo, ConvertsUnnormalizedQuaternionsLikeColmap) {
  ScratchDir dir;
  ColmapModel model = MakeModel(11);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> scale(0.25, 4.0);
  for (uint32_t id = 2000; id < 3000; ++id) {
    ColmapImage image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = "extra/" + std::to_string(id) + ".jpg";
    const double s = scale(rng);
    image.cam_from_world.rotation =
        Eigen::Quaterniond(s * normal(rng), s * normal(rng), s * normal(rng), s * normal(rng));
    model.images[id] = image;
  }
  // The raw bytes, quaternions as they are: our writer would normalize them.
  fs::create_directories(dir.path() / "raw");
  WriteColmapModel(model, dir.File("raw"), ColmapModelFormat::kBinary);
  std::string raw = ReadTextFile(dir.File("raw/images.bin"));
  const Records records = SplitBinary("images", raw);
  size_t offset = 8;
  for (const uint64_t id : records.order) {
    const Eigen::Quaterniond& q = model.images.at(uint32_t(id)).cam_from_world.rotation;
    const double wxyz[4] = {q.w(), q.x(), q.y(), q.z()};
    std::memcpy(raw.data() + offset + 4, wxyz, sizeof(wxyz));
    offset += records.by_id.at(id).size();
  }
  WriteTextFile(dir.File("raw/images.bin"), raw);

  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "raw", dir.path() / "colmap_bin", "BIN"));
  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "raw", dir.path() / "colmap_txt", "TXT"));
  const ColmapModel read = ReadColmapModelBinary(dir.File("raw"));
  fs::create_directories(dir.path() / "ours_bin");
  fs::create_directories(dir.path() / "ours_txt");
  WriteColmapModel(read, dir.File("ours_bin"), ColmapModelFormat::kBinary);
  WriteColmapModel(read, dir.File("ours_txt"), ColmapModelFormat::kText);
  ExpectSameFiles(dir.path() / "ours_bin", dir.path() / "colmap_bin", /*binary=*/true);
  ExpectSameFiles(dir.path() / "ours_txt", dir.path() / "colmap_txt", /*binary=*/false);
  // And from COLMAP's text: the same model as COLMAP reads from it.
  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "colmap_txt", dir.path() / "colmap_bin2", "BIN"));
  fs::create_directories(dir.path() / "ours_bin2");
  WriteColmapModel(ReadColmapModelText(dir.File("colmap_txt")), dir.File("ours_bin2"), ColmapModelFormat::kBinary);
  ExpectSameFiles(dir.path() / "ours_bin2", dir.path() / "colmap_bin2", /*binary=*/true);
}

// More than one 1 MiB output chunk per file, against COLMAP in both formats.
TEST(ColmapModelIo, LargeModelMatchesColmap) {
  ScratchDir dir;
  const ColmapModel model = MakeModel(5, /*points2D_scale=*/1000);
  fs::create_directories(dir.path() / "text");
  fs::create_directories(dir.path() / "bin");
  WriteColmapModel(model, dir.File("text"), ColmapModelFormat::kText);
  WriteColmapModel(model, dir.File("bin"), ColmapModelFormat::kBinary);
  ASSERT_GT(fs::file_size(dir.path() / "bin/images.bin"), 2u << 20);
  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "text", dir.path() / "colmap_bin", "BIN"));
  ASSERT_NO_FATAL_FAILURE(ColmapConvert(dir.path() / "bin", dir.path() / "colmap_txt", "TXT"));
  ExpectSameFiles(dir.path() / "bin", dir.path() / "colmap_bin", /*binary=*/true);
  ExpectSameFiles(dir.path() / "text", dir.path() / "colmap_txt", /*binary=*/false);
  ExpectModelsEqual(ReadColmapModelText(dir.File("text")), model);
  ExpectModelsEqual(ReadColmapModelBinary(dir.File("bin")), model);
}

TEST(ColmapModelIo, OwnRoundTripsAreExact) {
  ScratchDir dir;
  const ColmapModel model = MakeModel();
  WriteColmapModel(model, dir.File(""), ColmapModelFormat::kText);
  ExpectModelsEqual(ReadColmapModelText(dir.File("")), model);
  WriteColmapModel(model, dir.File(""), ColmapModelFormat::kBinary);
  ExpectModelsEqual(ReadColmapModelBinary(dir.File("")), model);
  // No temporary files are left next to the model.
  int num_files = 0;
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    EXPECT_NE(entry.path().filename().string()[0], '.') << entry.path();
    ++num_files;
  }
  EXPECT_EQ(num_files, 6);
}

// A POINTS2D line of about 2.6 MB, longer than the readers' 1 MiB buffer.
TEST(ColmapModelIo, LinesLongerThanTheReadBuffer) {
  ScratchDir dir;
  ColmapModel model = MakeModel(3, /*points2D_scale=*/2500);  // image 5: 75000 points2D
  WriteColmapModel(model, dir.File(""), ColmapModelFormat::kText);
  ASSERT_GT(fs::file_size(dir.path() / "images.txt"), 3u << 20);
  ExpectModelsEqual(ReadColmapModelText(dir.File("")), model);
}

TEST(ColmapModelIo, EmptyModel) {
  ScratchDir dir;
  WriteColmapModel(ColmapModel{}, dir.File(""), ColmapModelFormat::kText);
  EXPECT_EQ(ReadTextFile(dir.File("points3D.txt")),
            "# 3D point list with one line of data per point:\n"
            "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
            "# Number of points: 0, mean track length: 0\n");
  EXPECT_TRUE(ReadColmapModelText(dir.File("")).images.empty());
  WriteColmapModel(ColmapModel{}, dir.File(""), ColmapModelFormat::kBinary);
  EXPECT_EQ(fs::file_size(dir.path() / "images.bin"), 8u);
  EXPECT_TRUE(ReadColmapModelBinary(dir.File("")).cameras.empty());
}

TEST(ColmapModelIo, ReadColmapModelPicksTheFormat) {
  ScratchDir dir;
  ColmapModel text_model = MakeModel();
  ColmapModel binary_model = text_model;
  binary_model.images.at(1).name = "db/binary.jpg";
  WriteColmapModel(text_model, dir.File(""), ColmapModelFormat::kText);
  EXPECT_EQ(ReadColmapModel(dir.File("")).images.at(1).name, "db/1.jpg");
  WriteColmapModel(binary_model, dir.File(""), ColmapModelFormat::kBinary);
  EXPECT_EQ(ReadColmapModel(dir.File("")).images.at(1).name, "db/binary.jpg");  // binary wins
  fs::remove(dir.path() / "points3D.bin");
  EXPECT_EQ(ReadColmapModel(dir.File("")).images.at(1).name, "db/1.jpg");  // incomplete binary: text
  fs::remove(dir.path() / "points3D.txt");
  try {
    ReadColmapModel(dir.File(""));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("points3D.txt: file does not exist"));
  }
  for (const char* name : {"cameras.txt", "images.txt", "cameras.bin"}) fs::remove(dir.path() / name);
  try {
    ReadColmapModel(dir.File(""));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("cameras.bin: file does not exist"));
  }
  fs::remove(dir.path() / "images.bin");
  EXPECT_THROW(ReadColmapModel(dir.File("")), Error);
  try {
    ReadColmapModel(dir.File("missing"));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing: COLMAP model folder does not exist"));
  }
}

TEST(ColmapModelIo, Lookups) {
  const ColmapModel model = MakeModel();
  EXPECT_EQ(model.ImageByName("db/2.jpg").image_id, 2u);
  EXPECT_EQ(model.FindImageByName("nope.jpg"), nullptr);
  EXPECT_THROW(model.ImageByName("nope.jpg"), Error);
  EXPECT_EQ(model.ImageIdsByName().at("query/night/nexus5x/IMG_20161227_173326.jpg"), 40u);
  size_t observations = 0;
  for (const auto& [id, point] : model.points3D) observations += point.track.size();
  EXPECT_EQ(model.NumObservations(), observations);
  EXPECT_EQ(model.images.at(1000).NumObservations(), 0u);
  EXPECT_EQ(ColmapModelFormatFromString("TXT"), ColmapModelFormat::kText);
  EXPECT_EQ(ColmapModelFormatFromString(ColmapModelFormatToString(ColmapModelFormat::kBinary)),
            ColmapModelFormat::kBinary);
  EXPECT_THROW(ColmapModelFormatFromString("nvm"), Error);
}

// ------------------------------------------------------------------ bad input

// Runs `f`, expecting a meshloc::Error whose message contains every piece.
template <typename F>
void ExpectError(F&& f, const std::vector<std::string>& pieces) {
  try {
    f();
    ADD_FAILURE() << "expected a meshloc::Error containing '" << pieces.front() << "'";
  } catch (const Error& e) {
    for (const std::string& piece : pieces) EXPECT_THAT(e.what(), HasSubstr(piece));
  }
}

size_t NumEntries(const fs::path& folder) {
  return size_t(std::distance(fs::directory_iterator(folder), fs::directory_iterator()));
}

// A binary model in a scratch folder whose files a test can corrupt.
class CorruptBinaryModel : public ::testing::Test {
 protected:
  void SetUp() override {
    WriteColmapModel(model_, dir_.File(""), ColmapModelFormat::kBinary);
    for (const std::string kind : {"cameras", "images", "points3D"}) {
      bytes_[kind] = ReadTextFile(Path(kind));
      records_[kind] = SplitBinary(kind, bytes_[kind]);
    }
  }
  std::string Path(const std::string& kind) const { return dir_.File(kind + ".bin"); }
  // Offset of the record with `id` in the file of `kind`.
  size_t RecordOffset(const std::string& kind, uint64_t id) const {
    size_t offset = 8;
    for (const uint64_t other : records_.at(kind).order) {
      if (other == id) return offset;
      offset += records_.at(kind).by_id.at(other).size();
    }
    ADD_FAILURE() << "no record " << id;
    return 0;
  }
  size_t RecordEnd(const std::string& kind, uint64_t id) const {
    return RecordOffset(kind, id) + records_.at(kind).by_id.at(id).size();
  }
  template <typename T>
  void Patch(const std::string& kind, size_t offset, T value) {
    std::string bytes = bytes_.at(kind);
    std::memcpy(bytes.data() + offset, &value, sizeof(T));
    fs::remove(Path(kind));
    WriteTextFile(Path(kind), bytes);
  }
  // Files are removed before they are rewritten: ext4 flushes a file that
  // is rewritten over its old contents when it is closed (auto_da_alloc),
  // which makes the thousands of rewrites below take half a minute.
  void Truncate(const std::string& kind, size_t length) {
    fs::remove(Path(kind));
    WriteTextFile(Path(kind), bytes_.at(kind).substr(0, length));
  }
  void ExpectReadError(const std::string& kind, const std::vector<std::string>& pieces) {
    std::vector<std::string> all = pieces;
    all.push_back(Path(kind) + ": ");
    ExpectError([&] { ReadColmapModelBinary(dir_.File("")); }, all);
    Truncate(kind, bytes_.at(kind).size());
  }

  ScratchDir dir_;
  ColmapModel model_ = MakeModel();
  std::map<std::string, std::string> bytes_;
  std::map<std::string, Records> records_;
};

TEST_F(CorruptBinaryModel, EveryTruncationIsAnError) {
  for (const std::string kind : {"cameras", "images", "points3D"}) {
    for (size_t length = 0; length < bytes_[kind].size(); ++length) {
      Truncate(kind, length);
      try {
        ReadColmapModelBinary(dir_.File(""));
        ADD_FAILURE() << kind << ".bin truncated to " << length << " bytes was accepted";
      } catch (const Error& e) {
        if (std::string(e.what()).find(Path(kind) + ": ") != 0 || e.message().find("truncated") == std::string::npos) {
          ADD_FAILURE() << "unclear error for " << kind << ".bin truncated to " << length << ": " << e.what();
        }
      }
    }
    Truncate(kind, bytes_[kind].size());
  }
  EXPECT_NO_THROW(ReadColmapModelBinary(dir_.File("")));
}

// Truncations late enough in the file that the counts still fit (an early
// one fails the header's count check instead, as EveryTruncationIsAnError
// accepts).
TEST_F(CorruptBinaryModel, TruncationsNameTheElement) {
  Truncate("cameras", 4);
  ExpectReadError("cameras", {"header: truncated file: the number of cameras needs 8 bytes, only 4 left"});
  Truncate("cameras", RecordOffset("cameras", 12) + 2);
  ExpectReadError("cameras", {"camera record 5: truncated file: the camera id needs 4 bytes, only 2 left"});
  Truncate("cameras", RecordOffset("cameras", 12) + 40);
  ExpectReadError("cameras", {"camera 12: truncated file: the camera params needs 8 bytes"});
  Truncate("images", RecordOffset("images", 5) + 70);
  ExpectReadError("images", {"image 5: truncated file: the image name has no NUL terminator"});
  Truncate("images", RecordEnd("images", 5) - 10);
  ExpectReadError("images", {"image 5: truncated or corrupt file: 30 points2D need at least 24 bytes each"});
  const std::vector<uint64_t>& points = records_["points3D"].order;
  const uint64_t last_with_track = points[points.size() - 2];  // the last is the one with an empty track
  Truncate("points3D", RecordEnd("points3D", last_with_track) - 3);
  ExpectReadError("points3D",
                  {"point3D " + std::to_string(last_with_track) + ": truncated or corrupt file:", "track elements"});
}

TEST_F(CorruptBinaryModel, AbsurdCountsAreErrorsNotAllocations) {
  Patch<uint64_t>("cameras", 0, uint64_t{1} << 62);
  ExpectReadError("cameras", {"header: truncated or corrupt file: 4611686018427387904 cameras need at least 48 bytes"});
  Patch<uint64_t>("images", 0, ~uint64_t{0});
  ExpectReadError("images", {"header", "18446744073709551615 images"});
  const size_t name_end = bytes_["images"].find('\0', RecordOffset("images", 1) + 64) + 1;
  Patch<uint64_t>("images", name_end, uint64_t{1} << 61);
  ExpectReadError("images", {"image 1: truncated or corrupt file: 2305843009213693952 points2D"});
  Patch<uint64_t>("points3D", RecordOffset("points3D", 1) + 43, uint64_t{1} << 60);
  ExpectReadError("points3D", {"point3D 1: truncated or corrupt file: 1152921504606846976 track elements"});
}

TEST_F(CorruptBinaryModel, BadValuesAreErrors) {
  Patch<int32_t>("cameras", RecordOffset("cameras", 3) + 4, 5);
  ExpectReadError("cameras", {"camera 3: camera model id 5 (OPENCV_FISHEYE) is not supported"});
  Patch<int32_t>("cameras", RecordOffset("cameras", 3) + 4, 99);
  ExpectReadError("cameras", {"camera 3: unknown camera model id 99"});
  Patch<double>("cameras", RecordOffset("cameras", 1) + 24, -5.0);
  ExpectReadError("cameras", {"camera 1: focal length"});
  Patch<uint32_t>("cameras", RecordOffset("cameras", 2), 1);
  ExpectReadError("cameras", {"camera 1: duplicate camera id (records 0 and 1)"});
  Patch<uint32_t>("images", RecordOffset("images", 2), 1);
  ExpectReadError("images", {"image 1: duplicate image id (records 0 and 1)"});
  Patch<uint64_t>("points3D", RecordOffset("points3D", 2), 1);
  ExpectReadError("points3D", {"point3D 1: duplicate point3D id"});
  std::string zero_rotation = bytes_["images"];
  std::memset(zero_rotation.data() + RecordOffset("images", 2) + 4, 0, 32);
  WriteTextFile(Path("images"), zero_rotation);
  ExpectReadError("images", {"image 2: rotation quaternion is zero"});
  Patch<uint32_t>("images", RecordOffset("images", 2) + 60, 4);
  ExpectReadError("images", {"image 2: camera 4 does not exist"});
  std::string long_name = bytes_["images"];
  long_name.insert(RecordOffset("images", 1) + 64, std::string(70000, 'x'));
  WriteTextFile(Path("images"), long_name);
  ExpectReadError("images", {"image 1: the image name is longer than 64 KiB"});
  WriteTextFile(Path("points3D"), bytes_["points3D"] + "abc");
  ExpectReadError("points3D", {"3 unexpected bytes after the last record"});
  fs::remove(Path("points3D"));
  ExpectError([&] { ReadColmapModelBinary(dir_.File("")); }, {Path("points3D") + ": file does not exist"});
}

// A small valid text model; each case replaces one file.
const char kCamerasTxt[] =
    "# Camera list\n"
    "1 PINHOLE 640 480 500 500 320 240\n"
    "2 SIMPLE_RADIAL 640 480 500 320 240 0.01\n";
const char kImagesTxt[] =
    "# Image list\n"
    "1 1 0 0 0 0 0 0 1 db/a.jpg\n"
    "10 20 7 30 40 -1\n"
    "2 1 0 0 0 1 0 0 2 db/b.jpg\n"
    "11 21 7\n";
const char kPointsTxt[] =
    "# 3D point list\n"
    "\n"
    "7 1 2 3 10 20 30 0.5 1 0 2 0\n";

struct TextCase {
  const char* file;
  const char* contents;
  std::vector<std::string> pieces;  // besides the file name
};

TEST(ColmapModelText, BadInputNamesFileLineAndElement) {
  const TextCase cases[] = {
      {"cameras", "1 PINHOLE 640 480 500 500 320\n", {":1: camera 1: PINHOLE takes 4 params, got 3"}},
      {"cameras", "#\n1 PINHOLE 640 480 500 abc 320 240\n", {":2: camera 1: camera param 'abc' is not a number"}},
      {"cameras", "1 FISHY 640 480 500\n", {":1: camera 1: unknown camera model 'FISHY'"}},
      {"cameras", "1 OPENCV_FISHEYE 640 480 1 1 1 1 0 0 0 0\n", {":1: camera 1: camera model OPENCV_FISHEYE"}},
      {"cameras", "x PINHOLE 640 480 500 500 320 240\n", {":1: camera id 'x' is not an integer"}},
      {"cameras", "1 PINHOLE 640 -480 500 500 320 240\n", {":1: camera 1: height '-480' is not an integer"}},
      {"cameras", "1 PINHOLE 640 480 0 500 320 240\n", {":1: camera 1: focal length"}},
      {"cameras",
       "1 PINHOLE 640 480 500 500 320 240\n\n1 PINHOLE 640 480 500 500 320 240\n",
       {":3: camera 1: duplicate camera id (first defined on line 1)"}},
      {"cameras", "1 PINHOLE\n", {":1: expected CAMERA_ID MODEL WIDTH HEIGHT"}},
      {"images", "1 1 0 0 0 0 0 0 1 db/a b.jpg\n\n", {":1: expected IMAGE_ID", "got 11 (names cannot contain spaces)"}},
      {"images", "1 one 0 0 0 0 0 0 1 a.jpg\n\n", {":1: image 1: qw 'one' is not a number"}},
      {"images", "1 0 0 0 0 0 0 0 1 a.jpg\n\n", {":1: image 1: rotation quaternion is zero"}},
      {"images", "1 1 0 0 0 0 nan 0 1 a.jpg\n\n", {":1: image 1: translation is not finite"}},
      {"images", "#\n1 1 0 0 0 0 0 0 1 a.jpg", {":2: image 1: the file ends before this image's POINTS2D line"}},
      {"images", "1 1 0 0 0 0 0 0 1 a.jpg\n1 2 3 4\n", {":2: image 1: POINTS2D line has 4 fields"}},
      {"images", "1 1 0 0 0 0 0 0 1 a.jpg\n1 2 -2\n", {":2: image 1: point3D id '-2' is not an integer"}},
      {"images", "1 1 0 0 0 0 0 0 1 a.jpg\n1 inf -1\n", {":2: image 1: point2D y 'inf' is not finite"}},
      {"images",
       "1 1 0 0 0 0 0 0 1 a.jpg\n\n1 1 0 0 0 0 0 0 1 b.jpg\n\n",
       {":3: image 1: duplicate image id (first defined on line 1)"}},
      {"images", "1 1 0 0 0 0 0 0 9 a.jpg\n\n", {": image 1: camera 9 does not exist"}},
      {"points3D",
       "7 1 2 3 300 20 30 0.5 1 0 2 0\n",
       {":1: point3D 7: color channel '300' is not an integer in [0, 255]"}},
      {"points3D", "7 1 2 3 10 20 30 0.5 1 0 2\n", {":1: expected POINT3D_ID X Y Z R G B ERROR", "got 11 fields"}},
      {"points3D", "7 1 2 nan 10 20 30 0.5 1 0 2 0\n", {":1: point3D 7: coordinate 'nan' is not finite"}},
      {"points3D",
       "7 1 2 3 10 20 30 0.5 1 0 2 0\n# c\n7 1 2 3 10 20 30 0.5\n",
       {":3: point3D 7: duplicate point3D id (first defined on line 1)"}},
      {"points3D",
       "7 1 2 3 10 20 30 0.5 1 0 2 0 3 0\n",
       {": point3D 7: track element 2 (image 3, point2D 0): the image does not exist"}},
      {"points3D",
       "7 1 2 3 10 20 30 0.5 1 0\n",
       {"images.txt: image 2: point2D 0 names point3D 7, whose track does not contain"}},
  };
  for (const TextCase& c : cases) {
    SCOPED_TRACE(std::string(c.file) + ": " + c.contents);
    ScratchDir dir;
    WriteTextFile(dir.File("cameras.txt"), kCamerasTxt);
    WriteTextFile(dir.File("images.txt"), kImagesTxt);
    WriteTextFile(dir.File("points3D.txt"), kPointsTxt);
    EXPECT_NO_THROW(ReadColmapModelText(dir.File("")));
    WriteTextFile(dir.File(std::string(c.file) + ".txt"), c.contents);
    std::vector<std::string> pieces = c.pieces;
    // The first piece names the file; those starting with ':' follow its name.
    const std::string file = std::string(c.file) + ".txt";
    if (pieces[0][0] == ':') pieces[0] = dir.File(file) + pieces[0];
    if (pieces[0].find(".txt") == std::string::npos) pieces[0] = file + pieces[0];
    ExpectError([&] { ReadColmapModelText(dir.File("")); }, pieces);
  }
}

TEST(ColmapModelText, AcceptsWhatColmapAccepts) {
  ScratchDir dir;
  // CRLF line ends, tabs and repeated spaces, comments anywhere but between
  // an image's two lines, no final newline.
  WriteTextFile(dir.File("cameras.txt"), "# c\r\n  1 PINHOLE\t640 480 500 500  320 240 \r\n");
  WriteTextFile(dir.File("images.txt"), "1 1 0 0 0 0 0 0 1 db/a.jpg\r\n10 20 7  30 40 -1\r\n# end\n");
  WriteTextFile(dir.File("points3D.txt"), "7 1 2 3 10 20 30 inf 1 0");
  const ColmapModel model = ReadColmapModelText(dir.File(""));
  EXPECT_EQ(model.cameras.at(1).params[3], 240.0);
  ASSERT_EQ(model.images.at(1).points2D.size(), 2u);
  EXPECT_EQ(model.images.at(1).point3D_ids[0], 7u);
  EXPECT_EQ(model.images.at(1).point3D_ids[1], kInvalidPoint3DId);
  EXPECT_TRUE(std::isinf(model.points3D.at(7).error));
}

TEST(ColmapModelValidate, InconsistenciesNameTheElement) {
  using Mutation = std::function<void(ColmapModel&)>;
  const std::pair<Mutation, std::string> cases[] = {
      {[](ColmapModel& m) { m.images[2].camera_id = 99; }, "src: image 2: camera 99 does not exist"},
      {[](ColmapModel& m) {
         m.points3D[1].track.push_back({12345, 0});
       },
       "(image 12345, point2D 0): the image does not exist"},
      {[](ColmapModel& m) {
         m.points3D[1].track.push_back({1, 999});
       },
       "(image 1, point2D 999): the image has only 40 points2D"},
      {[](ColmapModel& m) {
         m.points3D[1].track.push_back({77, 0});
       },
       "(image 77, point2D 0): that point2D names no point3D"},
      {[](ColmapModel& m) { m.points3D[1].track.push_back(m.points3D[2].track[0]); }, "that point2D names point3D 2"},
      {[](ColmapModel& m) { m.points3D[1].track.push_back(m.points3D[1].track[0]); }, "appears twice in the track"},
      {[](ColmapModel& m) { m.points3D[2].track.clear(); }, "names point3D 2, whose track does not contain"},
      {[](ColmapModel& m) { m.images[77].point3D_ids[3] = 424242; },
       "src: image 77: point2D 3 names point3D 424242, which does not exist"},
      {[](ColmapModel& m) { m.images[2].name = "db/1.jpg"; }, "image 2: the name 'db/1.jpg' is also used by image 1"},
      {[](ColmapModel& m) { m.images[2].name.clear(); }, "image 2: the name is empty"},
      {[](ColmapModel& m) { m.images[2].name.assign(70000, 'x'); }, "image 2: the name is longer than 64 KiB"},
      {[](ColmapModel& m) { m.images[2].image_id = 3; }, "image 2: the record's image_id 3 differs from its key"},
      {[](ColmapModel& m) { m.cameras[2].camera_id = 3; }, "camera 2: the record's camera_id 3 differs from its key"},
      {[](ColmapModel& m) { m.images[2].points2D.emplace_back(1, 1); }, "image 2: 26 points2D but 25 point3D ids"},
      {[](ColmapModel& m) { m.images[2].points2D[0].x() = NAN; }, "image 2: point2D 0 is not finite"},
      {[](ColmapModel& m) { m.images[2].cam_from_world.rotation.coeffs().setZero(); }, "rotation quaternion is zero"},
      {[](ColmapModel& m) { m.points3D[3].xyz.x() = INFINITY; }, "point3D 3: the position is not finite"},
      {[](ColmapModel& m) { m.cameras[1].params[0] = -1; }, "camera 1: focal length"},
  };
  for (const auto& [mutate, expected] : cases) {
    SCOPED_TRACE(expected);
    ColmapModel model = MakeModel();
    mutate(model);
    ExpectError([&] { model.Validate("src"); }, {expected});
  }
}

TEST(ColmapModelWrite, FailuresLeaveNoFiles) {
  ScratchDir dir;
  ColmapModel model = MakeModel();
  model.images[5].name = "query/day/a b.jpg";
  ExpectError([&] { WriteColmapModel(model, dir.File(""), ColmapModelFormat::kText); },
              {"images.txt: image 5: the name 'query/day/a b.jpg' contains whitespace"});
  EXPECT_EQ(NumEntries(dir.path()), 0u);
  // Binary holds any name without NUL.
  WriteColmapModel(model, dir.File(""), ColmapModelFormat::kBinary);
  EXPECT_EQ(ReadColmapModel(dir.File("")).images.at(5).name, "query/day/a b.jpg");
  fs::remove_all(dir.path());
  fs::create_directories(dir.path());

  ColmapModel big_id = MakeModel();
  ColmapPoint3D point;
  point.point3D_id = uint64_t(std::numeric_limits<int64_t>::max()) + 1;
  big_id.points3D[point.point3D_id] = point;
  ExpectError([&] { WriteColmapModel(big_id, dir.File(""), ColmapModelFormat::kText); },
              {"points3D.txt: point3D 9223372036854775808: ids above 2^63-1"});
  EXPECT_EQ(NumEntries(dir.path()), 0u);

  // A failed write keeps the previous model intact.
  WriteColmapModel(MakeModel(), dir.File(""), ColmapModelFormat::kText);
  const std::string before = ReadTextFile(dir.File("images.txt"));
  ColmapModel invalid = MakeModel(99);
  invalid.images[2].camera_id = 1234;
  ExpectError([&] { WriteColmapModel(invalid, dir.File(""), ColmapModelFormat::kText); },
              {"camera 1234 does not exist"});
  EXPECT_EQ(ReadTextFile(dir.File("images.txt")), before);
  EXPECT_EQ(NumEntries(dir.path()), 3u);

  ExpectError([&] { WriteColmapModel(MakeModel(), dir.File("missing"), ColmapModelFormat::kBinary); },
              {"missing: output folder does not exist"});
  EXPECT_FALSE(fs::exists(dir.path() / "missing"));
}

}  // namespace
}  // namespace meshloc::mesh
