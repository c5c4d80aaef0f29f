#include "libmesh/json_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

TEST(JsonIo, RoundTrip) {
  testing::ScratchDir dir;
  Json report = {{"faces", 871414}, {"time_s", 0.25}, {"options", {{"depth", 13}}}};
  WriteJsonFile(report, dir.File("r.json"));
  EXPECT_EQ(ReadJsonFile(dir.File("r.json")), report);
  EXPECT_EQ(testing::ReadTextFile(dir.File("r.json")).back(), '\n');
}

TEST(JsonIo, MalformedNamesFileAndOffset) {
  testing::ScratchDir dir;
  testing::WriteTextFile(dir.File("bad.json"), "{\"a\": [1, 2,, 3]}");
  try {
    ReadJsonFile(dir.File("bad.json"));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("bad.json"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("byte 13"));
  }
  EXPECT_THROW(ReadJsonFile(dir.File("missing.json")), Error);
}

}  // namespace
}  // namespace meshloc
