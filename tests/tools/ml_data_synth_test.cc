// ml-synth's output against the shipped synthetic manifest (a binary of its
// own, so that the other ml-data tests do not wait for ml-synth to build).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "tests/support/test_support.h"

namespace meshloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::RunCommand;
using testing::ScratchDir;

std::string Quoted(const std::string& path) {
  return "'" + path + "'";
}

testing::CommandResult MlData(const std::string& args) {
  return RunCommand(testing::ToolPath("ml-data") + " " + args);
}

// The dataset ml-synth writes passes the shipped synthetic manifest as it
// is (counts from its dataset.json), and a removed night query is found.
TEST(MlData, SyntheticTinyPresetPassesTheSyntheticManifest) {
  ScratchDir dir;
  const std::string out = dir.File("synth");
  const auto synth = RunCommand(testing::ToolPath("ml-synth") + " --preset tiny --seed 1 --quiet --out " + Quoted(out));
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  const std::string manifest = std::string(MESHLOC_SOURCE_DIR) + "/data_manifests/synthetic.json";
  const auto verified = MlData("verify --manifest " + Quoted(manifest) + " --root " + Quoted(out));
  EXPECT_EQ(verified.exit_code, 0) << verified.output;
  EXPECT_THAT(verified.output, HasSubstr(": OK"));

  std::string night_query;
  for (const auto& entry : fs::directory_iterator(out + "/images/query/night")) night_query = entry.path().string();
  ASSERT_FALSE(night_query.empty());
  fs::remove(night_query);
  const auto damaged = MlData("verify --manifest " + Quoted(manifest) + " --root " + Quoted(out));
  EXPECT_EQ(damaged.exit_code, 1) << damaged.output;
  EXPECT_THAT(damaged.output, HasSubstr("[wrong_count] images/query/night"));
  EXPECT_THAT(damaged.output, HasSubstr("[missing] images/query/night/" + fs::path(night_query).filename().string()));
}

}  // namespace
}  // namespace meshloc
