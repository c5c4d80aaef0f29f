#include "libmesh/point_cloud.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc::mesh {
namespace {

using ::testing::HasSubstr;

PointCloud ThreePoints() {
  PointCloud c;
  c.positions = {{0, 0, 0}, {1, 2, 3}, {-1, 0.5f, 2}};
  c.normals = {{0, 0, 1}, {0, 1, 0}, {1, 0, 0}};
  c.visibility_offsets = {0, 2, 2, 5};
  c.visible_images = {0, 7, 1, 2, 3};
  return c;
}

TEST(PointCloud, VisibilityRoundTrip) {
  testing::ScratchDir dir;
  const PointCloud c = ThreePoints();
  WriteVisibility(c, dir.File("fused.ply.vis"));
  // uint64 count + 3 uint32 counts + 5 uint32 ids.
  EXPECT_EQ(std::filesystem::file_size(dir.File("fused.ply.vis")), 8u + 4u * 3u + 4u * 5u);
  PointCloud back;
  back.positions = c.positions;
  ReadVisibility(dir.File("fused.ply.vis"), 3, &back);
  EXPECT_EQ(back.visibility_offsets, c.visibility_offsets);
  EXPECT_EQ(back.visible_images, c.visible_images);
  EXPECT_NO_THROW(back.Validate("fused.ply"));
}

std::string ReadVisError(const std::string& path, int64_t expected) {
  try {
    PointCloud c;
    ReadVisibility(path, expected, &c);
  } catch (const meshloc::Error& e) {
    return e.what();
  }
  return "";
}

TEST(PointCloud, VisibilityBadInput) {
  testing::ScratchDir dir;
  const PointCloud c = ThreePoints();
  const std::string good = dir.File("good.vis");
  WriteVisibility(c, good);
  const std::string bytes = testing::ReadTextFile(good);

  EXPECT_THAT(ReadVisError(good, 4), HasSubstr("lists 3 points, the point cloud has 4"));

  const std::string truncated = dir.File("truncated.vis");
  testing::WriteTextFile(truncated, bytes.substr(0, bytes.size() - 4));
  EXPECT_THAT(ReadVisError(truncated, 3), HasSubstr("point 2: file is truncated"));

  const std::string header_only = dir.File("short.vis");
  testing::WriteTextFile(header_only, bytes.substr(0, 5));
  EXPECT_THAT(ReadVisError(header_only, -1), HasSubstr("no point count"));

  // A count of 2^40 points in a 28-byte file must be rejected before any
  // allocation.
  std::string huge = bytes;
  const uint64_t absurd = uint64_t{1} << 40;
  std::memcpy(huge.data(), &absurd, sizeof(absurd));
  testing::WriteTextFile(dir.File("huge.vis"), huge);
  EXPECT_THAT(ReadVisError(dir.File("huge.vis"), -1), HasSubstr("exceeds the file size"));

  testing::WriteTextFile(dir.File("trailing.vis"), bytes + "xx");
  EXPECT_THAT(ReadVisError(dir.File("trailing.vis"), 3), HasSubstr("trailing bytes"));

  EXPECT_THAT(ReadVisError(dir.File("missing.vis"), 3), HasSubstr("missing.vis: cannot open"));
}

TEST(PointCloud, ValidateNamesThePoint) {
  PointCloud c = ThreePoints();
  c.positions[1].z() = std::nanf("");
  try {
    c.Validate("fused.ply");
    FAIL();
  } catch (const meshloc::Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("fused.ply: point 1: position is not finite"));
  }
  c = ThreePoints();
  c.visibility_offsets = {0, 3, 2, 5};
  EXPECT_THROW(c.Validate("fused.ply"), meshloc::Error);
  c = ThreePoints();
  c.colors.resize(2);
  EXPECT_THROW(c.Validate("fused.ply"), meshloc::Error);
  c = ThreePoints();
  c.AddScalar("confidence", 1.0f);
  EXPECT_NO_THROW(c.Validate("fused.ply"));
  EXPECT_EQ(c.FindScalar("confidence")->size(), 3u);
}

TEST(PointCloud, WritingWithoutVisibilityIsAnError) {
  testing::ScratchDir dir;
  PointCloud c;
  c.positions = {{0, 0, 0}};
  EXPECT_THROW(WriteVisibility(c, dir.File("x.vis")), meshloc::Error);
  EXPECT_FALSE(std::filesystem::exists(dir.File("x.vis")));
}

}  // namespace
}  // namespace meshloc::mesh
