#include "libloc/feature_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/test_support.h"

namespace meshloc::loc {
namespace {

using ::testing::ElementsAre;
using testing::ErrorOf;
using ::testing::HasSubstr;
using testing::ScratchDir;

size_t CountEntries(const std::filesystem::path& dir) {
  size_t n = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir)) ++n;
  return n;
}

ImageFeatures MakeFeatures(size_t n, int d, float offset) {
  ImageFeatures f;
  f.image_width = 640;
  f.image_height = 480;
  f.descriptor_dim = d;
  for (size_t i = 0; i < n; ++i) {
    // Quarter-pixel values: exact in float16 too (below 1024, 10 mantissa bits).
    f.keypoints.emplace_back(offset + 0.25f * static_cast<float>(i), 100.5f + 0.75f * static_cast<float>(i));
    f.scores.push_back(0.125f * static_cast<float>(i + 1));
    for (int k = 0; k < d; ++k) f.descriptors.push_back(static_cast<float>((i * 7 + k) % 16) / 16.0f);
  }
  return f;
}

// ---------------------------------------------------------------------------
// Fixtures written with the HDF5 C API the way h5py writes hloc's files:
// nested groups for names with '/', numpy float16 as HDF5's IEEE half layout.

class H5Fixture {
 public:
  explicit H5Fixture(const std::string& path)
      : file_(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT)) {
    EXPECT_GE(file_, 0);
    H5Pset_create_intermediate_group(lcpl_, 1);
  }
  ~H5Fixture() {
    H5Pclose(lcpl_);
    H5Fclose(file_);
  }
  H5Fixture(const H5Fixture&) = delete;
  H5Fixture& operator=(const H5Fixture&) = delete;

  // numpy float16 as h5py stores it.
  static hid_t Float16() {
    const hid_t type = H5Tcopy(H5T_IEEE_F32LE);
    H5Tset_fields(type, 15, 10, 5, 0, 10);
    H5Tset_size(type, 2);
    H5Tset_ebias(type, 15);
    return type;
  }

  void Group(const std::string& name) { H5Gclose(H5Gcreate2(file_, name.c_str(), lcpl_, H5P_DEFAULT, H5P_DEFAULT)); }

  // Writes `data` (native `memory_type`) as `file_type` under the full path
  // `name` ("db/0001.jpg/keypoints").
  template <typename T>
  void Dataset(const std::string& name,
               std::vector<hsize_t> dims,
               hid_t file_type,
               hid_t memory_type,
               const std::vector<T>& data) {
    const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    const hid_t dataset = H5Dcreate2(file_, name.c_str(), file_type, space, lcpl_, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(dataset, 0) << name;
    if (!data.empty()) {
      ASSERT_GE(H5Dwrite(dataset, memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), 0);
    }
    H5Dclose(dataset);
    H5Sclose(space);
  }

 private:
  hid_t file_;
  hid_t lcpl_ = H5Pcreate(H5P_LINK_CREATE);
};

// An hloc features.h5 as extract_features.py writes it with as_half=True for
// a SuperPoint-like extractor (float16 keypoints, descriptors, scores; int64
// image_size), plus a SIFT-like image with uint8 descriptors.
void WriteHlocFeatures(const std::string& path) {
  H5Fixture h5(path);
  const hid_t f16 = H5Fixture::Float16();
  // db/0001.jpg: 3 keypoints, D = 4, float16 everywhere.
  h5.Dataset<float>(
      "db/0001.jpg/keypoints", {3, 2}, f16, H5T_NATIVE_FLOAT, {0.0f, 0.0f, 10.5f, 20.25f, 639.0f, 479.0f});
  std::vector<float> descriptors(4 * 3);  // D x N: row k holds component k of every keypoint
  for (int k = 0; k < 4; ++k) {
    for (int i = 0; i < 3; ++i) descriptors[k * 3 + i] = 0.25f * static_cast<float>(k) + static_cast<float>(i);
  }
  h5.Dataset<float>("db/0001.jpg/descriptors", {4, 3}, f16, H5T_NATIVE_FLOAT, descriptors);
  h5.Dataset<float>("db/0001.jpg/scores", {3}, f16, H5T_NATIVE_FLOAT, {0.5f, 0.25f, 1.0f});
  h5.Dataset<int64_t>("db/0001.jpg/image_size", {2}, H5T_STD_I64LE, H5T_NATIVE_INT64, {640, 480});
  // query/night/q1.jpg: 2 keypoints, uint8 descriptors (D = 3), float32
  // keypoints, no scores.
  h5.Dataset<float>("query/night/q1.jpg/keypoints", {2, 2}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {1.5f, 2.5f, 3.5f, 4.5f});
  h5.Dataset<uint8_t>("query/night/q1.jpg/descriptors", {3, 2}, H5T_STD_U8LE, H5T_NATIVE_UINT8, {0, 255, 1, 2, 3, 4});
  h5.Dataset<int64_t>("query/night/q1.jpg/image_size", {2}, H5T_STD_I64LE, H5T_NATIVE_INT64, {1024, 768});
  H5Tclose(f16);
}

TEST(FeatureIo, RoundTripFloat32Exact) {
  ScratchDir dir;
  const std::string path = dir.File("features.h5");
  const ImageFeatures a = MakeFeatures(5, 8, 3.0f), b = MakeFeatures(2, 8, 50.0f);
  WriteFeatureFile({{"a.jpg", a}, {"db/sub/b.png", b}}, path);
  const FeatureFile file(path);
  EXPECT_THAT(file.ImageNames(), ElementsAre("a.jpg", "db/sub/b.png"));
  EXPECT_TRUE(file.Contains("db/sub/b.png"));
  EXPECT_FALSE(file.Contains("db/sub"));
  EXPECT_FALSE(file.Contains("db"));
  EXPECT_FALSE(file.Contains("nope/b.png"));
  EXPECT_EQ(file.NumKeypoints("a.jpg"), 5u);
  for (const auto& [name, expected] : {std::pair{"a.jpg", a}, std::pair{"db/sub/b.png", b}}) {
    const ImageFeatures back = file.Read(name);
    // Exact: float32 stored, the -0.5 / +0.5 shift is exact on these values.
    EXPECT_EQ(back.keypoints, expected.keypoints) << name;
    EXPECT_EQ(back.scores, expected.scores);
    EXPECT_EQ(back.descriptor_dim, 8);
    EXPECT_EQ(back.descriptors, expected.descriptors);
    EXPECT_EQ(back.image_width, 640);
    EXPECT_EQ(back.image_height, 480);
  }
  const ImageFeatures no_descriptors = file.Read("a.jpg", /*with_descriptors=*/false);
  EXPECT_EQ(no_descriptors.descriptor_dim, 0);
  EXPECT_TRUE(no_descriptors.descriptors.empty());
  EXPECT_EQ(no_descriptors.keypoints.size(), 5u);
}

TEST(FeatureIo, EqualContentsGiveEqualBytes) {
  // HDF5 stamps objects with their creation time (1 s resolution) unless
  // told not to; the pipeline compares its outputs across runs byte for byte.
  ScratchDir dir;
  const ImageFeatures a = MakeFeatures(5, 8, 3.0f);
  PairMatches m{{1, -1, 0}, {0.5f, 0.0f, 0.25f}};
  WriteFeatureFile({{"db/a.jpg", a}}, dir.File("f1.h5"));
  WriteMatchFile({{"q/a.jpg", "db/b.jpg", m}}, dir.File("m1.h5"));
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  WriteFeatureFile({{"db/a.jpg", a}}, dir.File("f2.h5"));
  WriteMatchFile({{"q/a.jpg", "db/b.jpg", m}}, dir.File("m2.h5"));
  const auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_FALSE(bytes(dir.File("f1.h5")).empty());
  EXPECT_EQ(bytes(dir.File("f1.h5")), bytes(dir.File("f2.h5")));
  EXPECT_EQ(bytes(dir.File("m1.h5")), bytes(dir.File("m2.h5")));
}

TEST(FeatureIo, WriterStoresHlocCoordinatesAndDxN) {
  // Reads the written file with the raw C API: what hloc sees.
  ScratchDir dir;
  const std::string path = dir.File("features.h5");
  WriteFeatureFile({{"x/y.jpg", MakeFeatures(3, 2, 10.0f)}}, path);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  EXPECT_GT(H5Lexists(file, "x", H5P_DEFAULT), 0);
  const hid_t kp = H5Dopen2(file, "x/y.jpg/keypoints", H5P_DEFAULT);
  ASSERT_GE(kp, 0);
  std::vector<float> xy(6);
  H5Dread(kp, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, xy.data());
  EXPECT_THAT(xy, ElementsAre(9.5f, 100.0f, 9.75f, 100.75f, 10.0f, 101.5f));
  const hid_t desc = H5Dopen2(file, "x/y.jpg/descriptors", H5P_DEFAULT);
  const hid_t space = H5Dget_space(desc);
  hsize_t dims[2];
  H5Sget_simple_extent_dims(space, dims, nullptr);
  EXPECT_EQ(dims[0], 2u);  // D
  EXPECT_EQ(dims[1], 3u);  // N
  H5Sclose(space);
  H5Dclose(desc);
  H5Dclose(kp);
  H5Fclose(file);
}

TEST(FeatureIo, RoundTripFloat16WithinHalfPrecision) {
  ScratchDir dir;
  const std::string path = dir.File("features.h5");
  ImageFeatures f = MakeFeatures(4, 3, 7.0f);
  f.keypoints[0] = {1000.3f, 1.7f};  // not exact in float16
  WriteFeatureFile({{"a.jpg", f}}, path, /*float16=*/true);
  const ImageFeatures back = FeatureFile(path).Read("a.jpg");
  ASSERT_EQ(back.keypoints.size(), 4u);
  // float16 has an 11-bit significand: relative error <= 2^-11 of the stored
  // (hloc) value; at 1000 that is 0.49 px, so 0.5 px bounds it.
  EXPECT_NEAR(back.keypoints[0].x(), 1000.3f, 0.5f);
  EXPECT_NEAR(back.keypoints[0].y(), 1.7f, 1e-3f);
  for (size_t i = 1; i < 4; ++i) EXPECT_EQ(back.keypoints[i], f.keypoints[i]);  // quarter pixels: exact
  EXPECT_EQ(back.descriptors, f.descriptors);                                   // k/16: exact in float16
  EXPECT_EQ(back.scores, f.scores);
}

TEST(FeatureIo, ReadsHlocLayoutWithFloat16AndUint8) {
  ScratchDir dir;
  const std::string path = dir.File("hloc_features.h5");
  WriteHlocFeatures(path);
  const FeatureFile file(path);
  EXPECT_THAT(file.ImageNames(), ElementsAre("db/0001.jpg", "query/night/q1.jpg"));

  const ImageFeatures db = file.Read("db/0001.jpg");
  // hloc's (0, 0) is the centre of the top-left pixel: +0.5 gives COLMAP's.
  // All values are exact in float16.
  ASSERT_EQ(db.keypoints.size(), 3u);
  EXPECT_EQ(db.keypoints[0], Eigen::Vector2f(0.5f, 0.5f));
  EXPECT_EQ(db.keypoints[1], Eigen::Vector2f(11.0f, 20.75f));
  EXPECT_EQ(db.keypoints[2], Eigen::Vector2f(639.5f, 479.5f));
  EXPECT_THAT(db.scores, ElementsAre(0.5f, 0.25f, 1.0f));
  EXPECT_EQ(db.image_width, 640);
  EXPECT_EQ(db.image_height, 480);
  ASSERT_EQ(db.descriptor_dim, 4);
  // Transposed to N x D: keypoint i, component k = 0.25 k + i.
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 4; ++k) EXPECT_EQ(db.Descriptor(i)[k], 0.25f * k + i) << i << " " << k;
  }

  const ImageFeatures q = file.Read("query/night/q1.jpg");
  EXPECT_EQ(q.keypoints[0], Eigen::Vector2f(2.0f, 3.0f));
  EXPECT_TRUE(q.scores.empty());
  ASSERT_EQ(q.descriptor_dim, 3);
  // D x N = [[0, 255], [1, 2], [3, 4]] -> keypoint 0: (0, 1, 3), 1: (255, 2, 4).
  EXPECT_THAT(q.descriptors, ElementsAre(0.0f, 1.0f, 3.0f, 255.0f, 2.0f, 4.0f));
  EXPECT_EQ(q.image_width, 1024);
}

TEST(FeatureIo, ConcurrentReadsAgree) {
  ScratchDir dir;
  const std::string path = dir.File("features.h5");
  std::vector<std::pair<std::string, ImageFeatures>> images;
  for (int i = 0; i < 8; ++i) images.emplace_back("img" + std::to_string(i), MakeFeatures(50 + i, 16, float(i)));
  WriteFeatureFile(images, path);
  const FeatureFile file(path);
  std::vector<int> ok(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int repeat = 0; repeat < 20; ++repeat) {
        for (const auto& [name, expected] : images) {
          const ImageFeatures back = file.Read(name);
          ok[t] += back.keypoints == expected.keypoints && back.descriptors == expected.descriptors;
        }
      }
    });
  }
  for (auto& thread : threads) thread.join();
  EXPECT_THAT(ok, ElementsAre(160, 160, 160, 160));
}

// ---------------------------------------------------------------------------
// Bad feature files

TEST(FeatureIoErrors, MissingImageNamesFileAndImage) {
  ScratchDir dir;
  const std::string path = dir.File("features.h5");
  WriteHlocFeatures(path);
  const FeatureFile file(path);
  const std::string message = ErrorOf([&] { file.Read("db/0002.jpg"); });
  EXPECT_THAT(message, HasSubstr(path));
  EXPECT_THAT(message, HasSubstr("image 'db/0002.jpg'"));
  EXPECT_THAT(ErrorOf([&] { file.Read("db"); }), HasSubstr("image 'db'"));
}

TEST(FeatureIoErrors, WrongKeypointShape) {
  ScratchDir dir;
  const std::string path = dir.File("bad.h5");
  {
    H5Fixture h5(path);
    h5.Dataset<float>("a.jpg/keypoints", {2, 3}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, std::vector<float>(6, 1.0f));
  }
  const std::string message = ErrorOf([&] { FeatureFile(path).Read("a.jpg"); });
  EXPECT_THAT(message, HasSubstr(path));
  EXPECT_THAT(message, HasSubstr("image 'a.jpg'"));
  EXPECT_THAT(message, HasSubstr("'keypoints' has shape 2 x 3, expected N x 2"));
}

TEST(FeatureIoErrors, NanKeypointNamesItsIndex) {
  ScratchDir dir;
  const std::string path = dir.File("bad.h5");
  {
    H5Fixture h5(path);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    h5.Dataset<float>("a.jpg/keypoints", {2, 2}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {1.0f, 2.0f, nan, 3.0f});
  }
  const std::string message = ErrorOf([&] { FeatureFile(path).Read("a.jpg"); });
  EXPECT_THAT(message, HasSubstr(path));
  EXPECT_THAT(message, HasSubstr("image 'a.jpg' keypoint 1"));
  EXPECT_THAT(message, HasSubstr("non-finite"));
}

TEST(FeatureIoErrors, DescriptorsNotDxNAndScoresWrongLength) {
  ScratchDir dir;
  const std::string path = dir.File("bad.h5");
  {
    H5Fixture h5(path);
    h5.Dataset<float>("a.jpg/keypoints", {2, 2}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {1, 2, 3, 4});
    h5.Dataset<float>("a.jpg/descriptors", {2, 5}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, std::vector<float>(10));
    h5.Dataset<float>("b.jpg/keypoints", {2, 2}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {1, 2, 3, 4});
    h5.Dataset<float>("b.jpg/scores", {3}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {1, 2, 3});
  }
  const FeatureFile file(path);
  EXPECT_THAT(ErrorOf([&] { file.Read("a.jpg"); }), HasSubstr("'descriptors' has shape 2 x 5, expected D x 2"));
  // Without descriptors the image reads.
  EXPECT_EQ(file.Read("a.jpg", false).keypoints.size(), 2u);
  EXPECT_THAT(ErrorOf([&] { file.Read("b.jpg"); }), HasSubstr("image 'b.jpg': 'scores' has shape 3"));
}

TEST(FeatureIoErrors, NotHdf5AndMissingFile) {
  ScratchDir dir;
  const std::string text = dir.File("features.h5");
  testing::WriteTextFile(text, "this is not an HDF5 file\n");
  const std::string message = ErrorOf([&] { FeatureFile{text}; });
  EXPECT_THAT(message, HasSubstr(text));
  EXPECT_THAT(message, HasSubstr("not an HDF5 file"));
  EXPECT_THAT(ErrorOf([&] { MatchFile{text}; }), HasSubstr("not an HDF5 file"));
  const std::string missing = dir.File("missing.h5");
  EXPECT_THAT(ErrorOf([&] { FeatureFile{missing}; }), HasSubstr(missing + ": feature file does not exist"));
}

TEST(FeatureIoErrors, FailedWritesLeaveNoFile) {
  ScratchDir dir;
  const std::string path = dir.File("features.h5");
  ImageFeatures nan_keypoint = MakeFeatures(3, 2, 0.0f);
  nan_keypoint.keypoints[2].x() = std::numeric_limits<float>::infinity();
  std::string message = ErrorOf([&] {
    WriteFeatureFile({{"a.jpg", MakeFeatures(3, 2, 0)}, {"b.jpg", nan_keypoint}}, path);
  });
  EXPECT_THAT(message, HasSubstr(path));
  EXPECT_THAT(message, HasSubstr("image 'b.jpg' keypoint 2"));
  message = ErrorOf([&] {
    WriteFeatureFile({{"a.jpg", MakeFeatures(3, 2, 0)}, {"a.jpg", MakeFeatures(1, 2, 0)}}, path);
  });
  EXPECT_THAT(message, HasSubstr("image 'a.jpg': the image is added twice"));
  ImageFeatures short_descriptors = MakeFeatures(3, 2, 0.0f);
  short_descriptors.descriptors.pop_back();
  EXPECT_THAT(ErrorOf([&] {
                WriteFeatureFile({{"c.jpg", short_descriptors}}, path);
              }),
              HasSubstr("descriptors hold 5 values, expected 3 x 2"));
  EXPECT_THAT(ErrorOf([&] {
                WriteFeatureFile({{"d//e.jpg", MakeFeatures(1, 2, 0)}}, path);
              }),
              HasSubstr("not a valid image name"));
  EXPECT_EQ(CountEntries(dir.path()), 0u);
  {
    FeatureFileWriter abandoned(path);
    abandoned.Add("a.jpg", MakeFeatures(2, 2, 0));
  }
  EXPECT_EQ(CountEntries(dir.path()), 0u);
}

// ---------------------------------------------------------------------------
// Matches

// hloc's match_features.py output: int16 matches0, float16 matching_scores0,
// key name0-with-dashes/name1-with-dashes as nested groups.
void WriteHlocMatches(const std::string& path) {
  H5Fixture h5(path);
  const hid_t f16 = H5Fixture::Float16();
  // query/q1.jpg (3 keypoints) x db/0001.jpg (4 keypoints).
  h5.Dataset<int16_t>("query-q1.jpg/db-0001.jpg/matches0", {3}, H5T_STD_I16LE, H5T_NATIVE_INT16, {2, -1, 0});
  h5.Dataset<float>("query-q1.jpg/db-0001.jpg/matching_scores0", {3}, f16, H5T_NATIVE_FLOAT, {0.5f, 0.0f, 0.75f});
  // Stored reversed: db/0002.jpg (2 keypoints) -> query/q1.jpg (3 keypoints).
  h5.Dataset<int64_t>("db-0002.jpg/query-q1.jpg/matches0", {2}, H5T_STD_I64LE, H5T_NATIVE_INT64, {2, 0});
  h5.Dataset<float>("db-0002.jpg/query-q1.jpg/matching_scores0", {2}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {0.25f, 1});
  // hloc's old flat key, int32, no scores.
  h5.Dataset<int32_t>("query-q1.jpg_db-0003.jpg/matches0", {3}, H5T_STD_I32LE, H5T_NATIVE_INT32, {-1, -1, 1});
  // Out-of-range index (db/0004.jpg has 2 keypoints).
  h5.Dataset<int16_t>("query-q1.jpg/db-0004.jpg/matches0", {3}, H5T_STD_I16LE, H5T_NATIVE_INT16, {0, 2, -1});
  H5Tclose(f16);
}

TEST(MatchIo, ReadsHlocInt16Float16Matches) {
  ScratchDir dir;
  const std::string path = dir.File("matches.h5");
  WriteHlocMatches(path);
  const MatchFile file(path);
  EXPECT_TRUE(file.Contains("query/q1.jpg", "db/0001.jpg"));
  EXPECT_TRUE(file.Contains("db/0001.jpg", "query/q1.jpg"));  // reversed
  EXPECT_FALSE(file.Contains("query/q1.jpg", "db/0009.jpg"));
  const PairMatches m = file.Read("query/q1.jpg", "db/0001.jpg", 3, 4);
  EXPECT_THAT(m.matches0, ElementsAre(2, -1, 0));
  EXPECT_THAT(m.scores0, ElementsAre(0.5f, 0.0f, 0.75f));
  EXPECT_EQ(m.NumMatches(), 2u);
}

TEST(MatchIo, InvertsReversedPairs) {
  ScratchDir dir;
  const std::string path = dir.File("matches.h5");
  WriteHlocMatches(path);
  const MatchFile file(path);
  // Stored db/0002 -> query: 0 -> 2, 1 -> 0. Read as query (3) -> db/0002 (2).
  const PairMatches m = file.Read("query/q1.jpg", "db/0002.jpg", 3, 2);
  EXPECT_THAT(m.matches0, ElementsAre(1, -1, 0));
  EXPECT_THAT(m.scores0, ElementsAre(1.0f, 0.0f, 0.25f));
  // The forward-stored pair read reversed.
  const PairMatches back = file.Read("db/0001.jpg", "query/q1.jpg", 4, 3);
  EXPECT_THAT(back.matches0, ElementsAre(2, -1, 0, -1));
}

TEST(MatchIo, ReadsOldFlatKeys) {
  ScratchDir dir;
  const std::string path = dir.File("matches.h5");
  WriteHlocMatches(path);
  const PairMatches m = MatchFile(path).Read("query/q1.jpg", "db/0003.jpg", 3, 2);
  EXPECT_THAT(m.matches0, ElementsAre(-1, -1, 1));
  EXPECT_TRUE(m.scores0.empty());
}

TEST(MatchIo, RoundTripAndHlocKeys) {
  ScratchDir dir;
  const std::string path = dir.File("matches.h5");
  PairMatches a{{1, -1, 0}, {0.5f, 0.0f, 0.25f}}, b{{-1, 3}, {}};
  WriteMatchFile({{"q/a.jpg", "db/b.jpg", a}, {"q/a.jpg", "db/c.jpg", b}}, path);
  EXPECT_EQ(PairKey("q/a.jpg", "db/b.jpg"), "q-a.jpg/db-b.jpg");
  {
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    EXPECT_GT(H5Lexists(file, "q-a.jpg", H5P_DEFAULT), 0);
    EXPECT_GT(H5Lexists(file, "q-a.jpg/db-b.jpg", H5P_DEFAULT), 0);
    H5Fclose(file);
  }
  const MatchFile file(path);
  const PairMatches a_back = file.Read("q/a.jpg", "db/b.jpg", 3, 2);
  EXPECT_EQ(a_back.matches0, a.matches0);
  EXPECT_EQ(a_back.scores0, a.scores0);
  EXPECT_EQ(file.Read("q/a.jpg", "db/c.jpg", 2, 4).matches0, b.matches0);
}

TEST(MatchIoErrors, OutOfRangeIndexNamesPairAndEntry) {
  ScratchDir dir;
  const std::string path = dir.File("matches.h5");
  WriteHlocMatches(path);
  const MatchFile file(path);
  const std::string message = ErrorOf([&] { file.Read("query/q1.jpg", "db/0004.jpg", 3, 2); });
  EXPECT_THAT(message, HasSubstr(path));
  EXPECT_THAT(message, HasSubstr("pair 'query/q1.jpg' 'db/0004.jpg' matches0[1]"));
  EXPECT_THAT(message, HasSubstr("index 2 is out of range (the other image has 2 keypoints)"));
  // A wrong keypoint count for image0 is caught through matches0's length.
  EXPECT_THAT(ErrorOf([&] { file.Read("query/q1.jpg", "db/0001.jpg", 5, 4); }),
              HasSubstr("'matches0' has shape 3, expected 5"));
}

TEST(MatchIoErrors, MissingPairNamesPair) {
  ScratchDir dir;
  const std::string path = dir.File("matches.h5");
  WriteHlocMatches(path);
  const std::string message = ErrorOf([&] { MatchFile(path).Read("query/q1.jpg", "db/0009.jpg", 3, 2); });
  EXPECT_THAT(message, HasSubstr(path));
  EXPECT_THAT(message, HasSubstr("pair 'query/q1.jpg' 'db/0009.jpg'"));
  EXPECT_THAT(message, HasSubstr("no matches for this pair"));
}

TEST(MatchIoErrors, FailedWritesLeaveNoFile) {
  ScratchDir dir;
  const std::string path = dir.File("matches.h5");
  const PairMatches m{{0, -1}, {}};
  EXPECT_THAT(ErrorOf([&] {
                WriteMatchFile({{"a", "b", m}, {"a", "b", m}}, path);
              }),
              HasSubstr("pair 'a' 'b': the pair is added twice"));
  EXPECT_THAT(ErrorOf([&] {
                WriteMatchFile({{"a", "b", PairMatches{{0, -2}, {}}}}, path);
              }),
              HasSubstr("matches0[1] is below -1"));
  EXPECT_THAT(ErrorOf([&] {
                WriteMatchFile({{"a", "b", PairMatches{{0, 1}, {0.5f}}}}, path);
              }),
              HasSubstr("scores0 holds 1 values, matches0 2"));
  EXPECT_EQ(CountEntries(dir.path()), 0u);
}

}  // namespace
}  // namespace meshloc::loc
