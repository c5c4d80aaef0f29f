#include "libmesh/error.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cerrno>

namespace meshloc {
namespace {

using ::testing::StrEq;

TEST(Error, FormatsFileLineAndElement) {
  const Error e({"scene.ply", 12, "vertex 3"}, "position is not finite");
  EXPECT_THAT(e.what(), StrEq("scene.ply:12: vertex 3: position is not finite"));
  EXPECT_EQ(e.where().file, "scene.ply");
  EXPECT_EQ(e.where().line, 12);
  EXPECT_EQ(e.message(), "position is not finite");
}

TEST(Error, LeavesOutMissingParts) {
  EXPECT_EQ(FormatError({"a.txt"}, "bad"), "a.txt: bad");
  EXPECT_EQ(FormatError({"", -1, "--depth"}, "must be positive"), "--depth: must be positive");
  EXPECT_EQ(FormatError({"b.bin", -1, "image 4"}, "truncated"), "b.bin: image 4: truncated");
  EXPECT_EQ(FormatError({}, "plain"), "plain");
}

TEST(Error, ErrnoMessageIsTheSystemText) {
  EXPECT_EQ(ErrnoMessage(ENOENT), "No such file or directory");
  EXPECT_EQ(ErrnoMessage(EACCES), "Permission denied");
}

TEST(Error, ThrowUnlessThrowsOnlyOnFalse) {
  EXPECT_NO_THROW(ThrowUnless(true, {"f"}, "never"));
  EXPECT_THROW(ThrowUnless(false, {"f"}, "always"), Error);
}

}  // namespace
}  // namespace meshloc
