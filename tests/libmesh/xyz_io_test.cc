#include "libmesh/xyz_io.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/read_points.h>
#include <CGAL/property_map.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;
using testing::ScratchDir;
using testing::WriteTextFile;

using testing::ErrorOf;

// Within one float ulp: CGAL parses to double and we round that to float,
// while we parse straight to float; the two can differ by double rounding.
void ExpectNear(const Vec3f& ours, double x, double y, double z) {
  const double expected[3] = {x, y, z};
  for (int k = 0; k < 3; ++k) {
    const float e = static_cast<float>(expected[k]);
    EXPECT_LE(std::abs(ours[k] - e), std::nextafter(std::abs(e), INFINITY) - std::abs(e)) << "component " << k;
  }
}

class XyzIoAgainstCgal : public ::testing::TestWithParam<const char*> {};

// CGAL::IO::read_points with a normal map, on CGAL's own example files.
TEST_P(XyzIoAgainstCgal, SameCountsAndValues) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using PointWithNormal = std::pair<Kernel::Point_3, Kernel::Vector_3>;
  const std::string path = testing::TestDataFile(std::string("cgal/points_3/") + GetParam());
  std::vector<PointWithNormal> expected;
  ASSERT_TRUE(CGAL::IO::read_points(path,
                                    std::back_inserter(expected),
                                    CGAL::parameters::point_map(CGAL::First_of_pair_property_map<PointWithNormal>())
                                        .normal_map(CGAL::Second_of_pair_property_map<PointWithNormal>())));
  const PointCloud cloud = ReadXyzPointCloud(path);
  ASSERT_EQ(cloud.NumPoints(), expected.size());
  ASSERT_GT(cloud.NumPoints(), 0u);
  const bool file_has_normals = cloud.HasNormals();
  for (size_t i = 0; i < expected.size(); ++i) {
    const auto& [p, n] = expected[i];
    ExpectNear(cloud.positions[i], p.x(), p.y(), p.z());
    if (file_has_normals) {
      ExpectNear(cloud.normals[i], n.x(), n.y(), n.z());
    } else {
      EXPECT_EQ(n, CGAL::NULL_VECTOR);  // CGAL's zero normal for "x y z" lines
    }
    if (HasFailure()) FAIL() << "point " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(
    CgalExamples,
    XyzIoAgainstCgal,
    ::testing::Values(
        "kitten.xyz", "oni.pwn", "sphere926.pwn", "sphere_20k_normal.xyz", "cube.xyz", "half.xyz", "blobby.xyz"),
    [](const auto& info) {
      std::string name = info.param;
      for (char& c : name) {
        if (c == '.') c = '_';
      }
      return name;
    });

TEST(XyzIo, KnownFileHasNormalsWhereExpected) {
  const PointCloud kitten = ReadXyzPointCloud(testing::TestDataFile("cgal/points_3/kitten.xyz"));
  EXPECT_EQ(kitten.NumPoints(), 5210u);
  EXPECT_TRUE(kitten.HasNormals());
  EXPECT_EQ(kitten.positions[0], Vec3f(-0.0721898f, -0.159749f, -0.108444f));
  EXPECT_EQ(kitten.normals[0], Vec3f(0.340472f, 0.937712f, -0.0690972f));
  const PointCloud cube = ReadXyzPointCloud(testing::TestDataFile("cgal/points_3/cube.xyz"));
  EXPECT_EQ(cube.NumPoints(), 8u);
  EXPECT_FALSE(cube.HasNormals());
}

TEST(XyzIo, SkipsCommentsBlankLinesAndLeadingCount) {
  ScratchDir dir;
  const std::string path = dir.File("points.xyz");
  WriteTextFile(path, "3\n# a comment\n\n   \n  1 2 3\r\n4 5 6  \n# another\n7 8 +9e0\n");
  const PointCloud cloud = ReadXyzPointCloud(path);
  ASSERT_EQ(cloud.NumPoints(), 3u);
  EXPECT_EQ(cloud.positions[2], Vec3f(7, 8, 9));
  EXPECT_FALSE(cloud.HasNormals());
}

TEST(XyzIo, WritesAndReadsBackExactly) {
  ScratchDir dir;
  PointCloud cloud;
  cloud.positions = {{0.1f, -2.5f, 1e-30f}, {123456.789f, 0, -0.0f}};
  WriteXyzPointCloud(cloud, dir.File("a.xyz"));
  EXPECT_EQ(ReadXyzPointCloud(dir.File("a.xyz")).positions, cloud.positions);
  cloud.normals = {{0, 0, 1}, {0.6f, 0.8f, 0}};
  WriteXyzPointCloud(cloud, dir.File("b.pwn"));
  const PointCloud back = ReadXyzPointCloud(dir.File("b.pwn"));
  EXPECT_EQ(back.positions, cloud.positions);
  EXPECT_EQ(back.normals, cloud.normals);
}

TEST(XyzIo, PwnWithoutNormalsIsRejectedAndLeavesNoFile) {
  ScratchDir dir;
  PointCloud cloud;
  cloud.positions = {{0, 0, 0}};
  const std::string path = dir.File("x.pwn");
  EXPECT_THAT(ErrorOf([&] { WriteXyzPointCloud(cloud, path); }), HasSubstr(path + ": a .pwn file needs normals"));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

struct BadXyz {
  const char* name;
  const char* ext;
  const char* contents;
  const char* location;
  const char* message;
};

class XyzIoBadInput : public ::testing::TestWithParam<BadXyz> {};

TEST_P(XyzIoBadInput, ThrowsNamingFileAndLine) {
  ScratchDir dir;
  const std::string path = dir.File(std::string(GetParam().name) + GetParam().ext);
  WriteTextFile(path, GetParam().contents);
  const std::string what = ErrorOf([&] { ReadXyzPointCloud(path); });
  EXPECT_THAT(what, HasSubstr(path + GetParam().location));
  EXPECT_THAT(what, HasSubstr(GetParam().message));
}

INSTANTIATE_TEST_SUITE_P(
    Cases,
    XyzIoBadInput,
    ::testing::Values(BadXyz{"four", ".xyz", "0 0 0\n1 1 1 1\n", ":2: point 1", "found 4"},
                      BadXyz{"five", ".xyz", "0 0 0 0 0\n", ":1: point 0", "found 5"},
                      BadXyz{"many", ".xyz", "0 0 0 0 0 1 7 7 7\n", ":1: point 0", "more than 6"},
                      BadXyz{"mixed", ".xyz", "0 0 0 0 0 1\n1 1 1\n", ":2: point 1", "mixed lines"},
                      BadXyz{"pwn_no_normal", ".pwn", "0 0 0\n", ":1: point 0", "needs 6 numbers"},
                      BadXyz{"number", ".xyz", "0 0 0\n\n1 1,5 1\n", ":3: point 1", "malformed number '1,5'"},
                      BadXyz{"nan", ".xyz", "0 0 0\nnan 1 1\n", ":2: point 1", "not finite"},
                      BadXyz{
                          "count", ".xyz", "3\n0 0 0\n1 1 1\n", ":1: header", "declares 3 points but the file has 2"},
                      BadXyz{"count_late", ".xyz", "0 0 0\n5\n", ":2: point 1", "found 1"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(XyzIo, MissingFileNamesIt) {
  ScratchDir dir;
  const std::string path = dir.File("absent.xyz");
  EXPECT_THAT(ErrorOf([&] { ReadXyzPointCloud(path); }), HasSubstr(path + ": cannot open file"));
}

}  // namespace
}  // namespace meshloc::mesh
