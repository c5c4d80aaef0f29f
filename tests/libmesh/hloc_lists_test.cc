#include "libmesh/hloc_lists.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <filesystem>
#include <random>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using meshloc::testing::ReadTextFile;
using meshloc::testing::ScratchDir;
using meshloc::testing::WriteTextFile;
using ::testing::HasSubstr;

namespace fs = std::filesystem;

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

TEST(QueryList, ReadsAachenLines) {
  ScratchDir dir;
  WriteTextFile(dir.File("queries.txt"),
                "# hloc query list\n"
                "query/night/nexus5x/IMG_20161227_173326.jpg SIMPLE_RADIAL 1600 1200 1469.2 800 600 -0.0353019\n"
                "\n"
                "query/day/milestone/2010-10-30_17-47-25_73.jpg  SIMPLE_RADIAL\t1024 768 869.15 512 384 -0.0207\r\n"
                "query/synthetic/p.png PINHOLE 640 480 500 501 320.5 240.5");
  const std::vector<QueryEntry> queries = ReadQueryList(dir.File("queries.txt"));
  ASSERT_EQ(queries.size(), 3u);
  EXPECT_EQ(queries[0].name, "query/night/nexus5x/IMG_20161227_173326.jpg");
  EXPECT_EQ(queries[0].camera.model, CameraModelId::kSimpleRadial);
  EXPECT_EQ(queries[0].camera.width, 1600u);
  EXPECT_EQ(queries[0].camera.height, 1200u);
  EXPECT_EQ(queries[0].camera.params, (std::vector<double>{1469.2, 800, 600, -0.0353019}));
  EXPECT_EQ(queries[1].name, "query/day/milestone/2010-10-30_17-47-25_73.jpg");
  EXPECT_EQ(queries[1].camera.params, (std::vector<double>{869.15, 512, 384, -0.0207}));
  EXPECT_EQ(queries[2].camera.model, CameraModelId::kPinhole);
  EXPECT_EQ(queries[2].camera.params[3], 240.5);
}

TEST(QueryList, RoundTripsExactly) {
  ScratchDir dir;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<QueryEntry> queries;
  const std::pair<CameraModelId, size_t> models[] = {{CameraModelId::kSimplePinhole, 3},
                                                     {CameraModelId::kPinhole, 4},
                                                     {CameraModelId::kSimpleRadial, 4},
                                                     {CameraModelId::kRadial, 5},
                                                     {CameraModelId::kOpenCV, 8},
                                                     {CameraModelId::kFullOpenCV, 12}};
  for (const auto& [model, num_params] : models) {
    std::vector<double> params(num_params);
    for (size_t i = 0; i < num_params; ++i) params[i] = i < 4 ? 100 + 1000 * unit(rng) : 0.1 * (unit(rng) - 0.5);
    queries.push_back({"query/" + CameraModelToString(model) + ".jpg", Camera::Create(model, 1600, 1200, params)});
  }
  WriteQueryList(queries, dir.File("q.txt"));
  const std::vector<QueryEntry> read = ReadQueryList(dir.File("q.txt"));
  ASSERT_EQ(read.size(), queries.size());
  for (size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].name, queries[i].name);
    EXPECT_EQ(read[i].camera.model, queries[i].camera.model);
    EXPECT_EQ(read[i].camera.width, 1600u);
    EXPECT_EQ(read[i].camera.params, queries[i].camera.params);  // exact: shortest round-trip digits
  }
  EXPECT_THAT(ReadTextFile(dir.File("q.txt")), HasSubstr("query/SIMPLE_PINHOLE.jpg SIMPLE_PINHOLE 1600 1200 "));
}

TEST(QueryList, BadLinesNameFileAndLine) {
  const std::pair<std::string, std::string> cases[] = {
      {"a.jpg PINHOLE 640\n", ":1: query 'a.jpg': expected 'name MODEL WIDTH HEIGHT params...', got 3 fields"},
      {"#\na.jpg FISHY 640 480 1 2 3\n", ":2: query 'a.jpg': unknown camera model 'FISHY'"},
      {"a.jpg PINHOLE 640 480 500 500 320\n", ":1: query 'a.jpg': PINHOLE takes 4 params, got 3"},
      {"a.jpg PINHOLE 640 480 500 x 320 240\n", ":1: query 'a.jpg': camera param 1 'x' is not a number"},
      {"a.jpg PINHOLE 640 4.5 500 500 320 240\n", ":1: query 'a.jpg': camera height '4.5' is not a positive integer"},
      {"a.jpg PINHOLE 640 480 -5 500 320 240\n", ":1: query 'a.jpg': focal length"},
      {"a.jpg SIMPLE_PINHOLE 640 480 500 320 240\n\na.jpg SIMPLE_PINHOLE 640 480 500 320 240\n",
       ":3: query 'a.jpg': duplicate name 'a.jpg' (lines 1 and 3)"},
  };
  for (const auto& [contents, expected] : cases) {
    SCOPED_TRACE(contents);
    ScratchDir dir;
    WriteTextFile(dir.File("q.txt"), contents);
    ExpectError([&] { ReadQueryList(dir.File("q.txt")); }, {dir.File("q.txt") + expected});
  }
}

TEST(Pairs, RoundTripInOrder) {
  ScratchDir dir;
  const std::vector<ImagePair> pairs = {{"query/q1.jpg", "db/1.jpg"},
                                        {"query/q1.jpg", "db/10.jpg"},
                                        {"query/q2.jpg", "db/1.jpg"},
                                        {"query/q1.jpg", "db/1.jpg"}};  // repeats are kept
  WritePairs(pairs, dir.File("pairs.txt"));
  EXPECT_EQ(ReadTextFile(dir.File("pairs.txt")).substr(0, 27), "query/q1.jpg db/1.jpg\nquery");
  EXPECT_EQ(ReadPairs(dir.File("pairs.txt")), pairs);
  WriteTextFile(dir.File("p.txt"), "# from hloc\n\nq.jpg\tdb/a.jpg\r\n  q.jpg db/b.jpg  \n");
  EXPECT_EQ(ReadPairs(dir.File("p.txt")), (std::vector<ImagePair>{{"q.jpg", "db/a.jpg"}, {"q.jpg", "db/b.jpg"}}));
}

TEST(Pairs, BadLinesNameFileAndLine) {
  ScratchDir dir;
  WriteTextFile(dir.File("p.txt"), "q.jpg db/a.jpg\nq.jpg\n");
  ExpectError([&] { ReadPairs(dir.File("p.txt")); }, {dir.File("p.txt") + ":2: expected 'query_name db_name', got 1"});
  WriteTextFile(dir.File("p.txt"), "q.jpg db/a.jpg extra\n");
  ExpectError([&] { ReadPairs(dir.File("p.txt")); }, {":1: expected 'query_name db_name', got 3 fields"});
  ExpectError([&] { ReadPairs(dir.File("missing.txt")); }, {dir.File("missing.txt") + ": file does not exist"});
}

TEST(Poses, RoundTripExactly) {
  ScratchDir dir;
  std::mt19937_64 rng(2);
  std::normal_distribution<double> normal;
  std::vector<PoseEntry> poses;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
    poses.push_back({"query/" + std::to_string(i) + ".jpg",
                     Rigid3(q, Eigen::Vector3d(100 * normal(rng), normal(rng), 1e-9 * normal(rng)))});
  }
  WritePoses(poses, dir.File("poses.txt"));
  const std::vector<PoseEntry> read = ReadPoses(dir.File("poses.txt"));
  ASSERT_EQ(read.size(), poses.size());
  for (size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].name, poses[i].name);
    // Translations are exact; rotations are renormalized on reading, which
    // moves a unit quaternion by at most a few ulp.
    EXPECT_EQ(read[i].cam_from_world.translation, poses[i].cam_from_world.translation);
    EXPECT_LE((read[i].cam_from_world.rotation.coeffs() - poses[i].cam_from_world.rotation.coeffs()).norm(), 1e-15);
  }
}

TEST(Poses, ReadsVisualLocalizationResults) {
  ScratchDir dir;
  WriteTextFile(dir.File("r.txt"),
                "IMG_20161227_173326.jpg 0.7071067811865476 0 0.7071067811865476 0 -1.5 2 30.25\n"
                "# six significant digits, |q| = 1 + 3e-7\n"
                "b.jpg 0.707107 0.707107 0 0 1 2 3\n");
  const std::vector<PoseEntry> poses = ReadPoses(dir.File("r.txt"));
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[0].cam_from_world.translation, Eigen::Vector3d(-1.5, 2, 30.25));
  EXPECT_NEAR(poses[0].cam_from_world.rotation.y(), std::sqrt(0.5), 1e-16);
  // Normalized silently: unit length to rounding (1e-15 is a few ulp).
  EXPECT_NEAR(poses[1].cam_from_world.rotation.norm(), 1.0, 1e-15);
  EXPECT_NEAR(poses[1].cam_from_world.rotation.w(), std::sqrt(0.5), 1e-15);
}

TEST(Poses, BadLinesNameFileAndLine) {
  const std::pair<std::string, std::string> cases[] = {
      {"a.jpg 1 0 0 0 1 2\n", ":1: pose 'a.jpg': expected 'name qw qx qy qz tx ty tz', got 7 fields"},
      {"a.jpg 1 0 0 0 1 2 3 4\n", ":1: pose 'a.jpg': expected 'name qw qx qy qz tx ty tz', got 9 fields"},
      {"a.jpg 1 0 0 0 1 two 3\n", ":1: pose 'a.jpg': ty 'two' is not a number"},
      {"a.jpg 1 0 0 0 1 nan 3\n", ":1: pose 'a.jpg': ty 'nan' is not finite"},
      {"a.jpg 1 0 0 0 1 1e999 3\n", ":1: pose 'a.jpg': ty '1e999' is not a number"},
      {"a.jpg 2 0 0 0 1 2 3\n", ":1: pose 'a.jpg': quaternion not unit length (|q| = 2)"},
      {"a.jpg 1.0001 0 0 0 1 2 3\n", ":1: pose 'a.jpg': quaternion not unit length (|q| = 1.0001)"},
      {"a.jpg 0 0 0 0 1 2 3\n", ":1: pose 'a.jpg': quaternion not unit length (|q| = 0)"},
      {"a.jpg 1 0 0 0 1 2 3\nb.jpg 1 0 0 0 1 2 3\n\na.jpg 1 0 0 0 1 2 3\n",
       ":4: pose 'a.jpg': duplicate name 'a.jpg' (lines 1 and 4)"},
  };
  for (const auto& [contents, expected] : cases) {
    SCOPED_TRACE(contents);
    ScratchDir dir;
    WriteTextFile(dir.File("r.txt"), contents);
    ExpectError([&] { ReadPoses(dir.File("r.txt")); }, {dir.File("r.txt") + expected});
  }
  ScratchDir dir;
  ExpectError([&] { ReadPoses(dir.File("")); }, {"is a folder, not a file"});
  ExpectError([&] { ReadQueryList(dir.File("none.txt")); }, {dir.File("none.txt") + ": file does not exist"});
}

// Within kUnitQuaternionTolerance of unit length is accepted and normalized;
// beyond it is an error.
TEST(Poses, UnitQuaternionTolerance) {
  ScratchDir dir;
  WriteTextFile(dir.File("ok.txt"), "a 1.000009 0 0 0 0 0 0\nb 0.999991 0 0 0 0 0 0\n");
  for (const PoseEntry& pose : ReadPoses(dir.File("ok.txt"))) EXPECT_EQ(pose.cam_from_world.rotation.w(), 1.0);
  WriteTextFile(dir.File("bad.txt"), "a 1.000011 0 0 0 0 0 0\n");
  ExpectError([&] { ReadPoses(dir.File("bad.txt")); }, {"quaternion not unit length (|q| = 1.000011)"});
}

TEST(HlocWriters, RejectUnreadableEntriesAndLeaveNoFile) {
  ScratchDir dir;
  const Camera camera = Camera::Create(CameraModelId::kPinhole, 640, 480, {500, 500, 320, 240});
  ExpectError(
      [&] {
        WriteQueryList({{"a b.jpg", camera}}, dir.File("q.txt"));
      },
      {dir.File("q.txt") + ": entry 0: the name 'a b.jpg' contains whitespace"});
  ExpectError(
      [&] {
        WritePairs({{"q.jpg", "db/1.jpg"}, {"q.jpg", ""}}, dir.File("p.txt"));
      },
      {": entry 1: the name is empty"});
  ExpectError([&] { WritePairs({{"#q.jpg", "db/1.jpg"}}, dir.File("p.txt")); }, {"starts with '#'"});
  Camera bad = camera;
  bad.params[0] = 0;
  ExpectError([&] { WriteQueryList({{"a.jpg", bad}}, dir.File("q.txt")); }, {"query 'a.jpg': ", "focal length"});
  Rigid3 scaled;
  scaled.rotation.coeffs() *= 2;
  ExpectError(
      [&] {
        WritePoses({{"a.jpg", scaled}}, dir.File("r.txt"));
      },
      {"pose 'a.jpg': quaternion not unit length (|q| = 2)"});
  Rigid3 infinite;
  infinite.translation.x() = INFINITY;
  ExpectError([&] { WritePoses({{"a.jpg", infinite}}, dir.File("r.txt")); }, {"the pose is not finite"});
  EXPECT_EQ(NumEntries(dir.path()), 0u);
  ExpectError([&] { WritePairs({{"q.jpg", "db.jpg"}}, dir.File("missing/p.txt")); }, {"output folder does not exist"});
  EXPECT_EQ(NumEntries(dir.path()), 0u);
}

}  // namespace
}  // namespace meshloc::mesh
