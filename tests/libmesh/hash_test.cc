#include "libmesh/hash.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::MatchesRegex;

TEST(Hash, DigestIs32LowercaseHexDigits) {
  EXPECT_THAT(HashBytes("meshloc"), MatchesRegex("[0-9a-f]{32}"));
}

TEST(Hash, KnownXxh3Vector) {
  // XXH3-128 of the empty input, as printed by `xxh128sum /dev/null` (xxHash's
  // reference CLI): 99aa06d3014798d86001c324468d497f.
  EXPECT_EQ(HashBytes(""), "99aa06d3014798d86001c324468d497f");
  // `printf meshloc | xxh128sum`.
  EXPECT_EQ(HashBytes("meshloc"), "6343bd0c07266f33b3a2f0e23dda7087");
}

TEST(Hash, FileHashEqualsBytesHashAcrossBlockBoundaries) {
  testing::ScratchDir dir;
  // Larger than the 1 MiB streaming block, not a multiple of it.
  std::string contents(3 * (1 << 20) + 12345, '\0');
  for (size_t i = 0; i < contents.size(); ++i) contents[i] = static_cast<char>((i * 2654435761u) >> 13);
  const std::string path = dir.File("blob.bin");
  testing::WriteTextFile(path, contents);
  EXPECT_EQ(HashFile(path), HashBytes(contents));
}

TEST(Hash, IncrementalEqualsOneShot) {
  Hasher h;
  h.Update("mesh");
  h.Update("loc");
  EXPECT_EQ(h.HexDigest(), HashBytes("meshloc"));
}

TEST(Hash, DifferentContentDifferentHash) {
  EXPECT_NE(HashBytes("a"), HashBytes("b"));
}

TEST(Hash, JsonHashIgnoresKeyOrder) {
  nlohmann::json a;
  a["depth"] = 13;
  a["trim"] = 10;
  nlohmann::json b;
  b["trim"] = 10;
  b["depth"] = 13;
  EXPECT_EQ(HashJson(a), HashJson(b));
  b["trim"] = 11;
  EXPECT_NE(HashJson(a), HashJson(b));
}

TEST(Hash, MissingFileNamesIt) {
  try {
    HashFile("/nonexistent/meshloc/file.ply");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("/nonexistent/meshloc/file.ply"));
  }
}

}  // namespace
}  // namespace meshloc
