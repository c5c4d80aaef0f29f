#include "libmesh/cli.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <stdexcept>

#include "libmesh/error.h"
#include "libmesh/hash.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::HasSubstr;

struct FooOptions {
  int depth = 13;
  double trim = 10.0;
  std::string input;
  bool verbose_report = false;
};

void Bind(ToolCli& cli, FooOptions& options) {
  cli.app().add_option("--input", options.input, "input file")->required();
  cli.app().add_option("--depth", options.depth, "octree depth")->check(CLI::Range(1, 16));
  cli.app().add_option("--trim", options.trim, "density threshold");
  cli.app().add_flag("--verbose_report", options.verbose_report, "longer report");
}

TEST(ToolCli, BindsOptionsToStructFields) {
  ToolCli cli("ml-foo", "Test tool.");
  FooOptions options;
  Bind(cli, options);
  const char* argv[] = {"ml-foo", "--input", "a.ply", "--depth", "9", "--verbose_report", "--quiet"};
  EXPECT_EQ(cli.Parse(7, argv), std::nullopt);
  EXPECT_EQ(options.input, "a.ply");
  EXPECT_EQ(options.depth, 9);
  EXPECT_DOUBLE_EQ(options.trim, 10.0);
  EXPECT_TRUE(options.verbose_report);
  EXPECT_TRUE(cli.quiet());
}

TEST(ToolCli, EffectiveOptionsIncludeDefaults) {
  ToolCli cli("ml-foo", "Test tool.");
  FooOptions options;
  Bind(cli, options);
  const char* argv[] = {"ml-foo", "--input", "a.ply"};
  ASSERT_EQ(cli.Parse(3, argv), std::nullopt);
  const Json effective = cli.EffectiveOptions();
  EXPECT_EQ(effective["tool"], "ml-foo");
  EXPECT_EQ(effective["version"], MeshlocVersion());
  EXPECT_EQ(effective["options"]["input"], "a.ply");
  EXPECT_EQ(effective["options"]["depth"], "13");
  EXPECT_EQ(effective["options"]["trim"], "10");
  EXPECT_EQ(effective["options"]["verbose_report"], false);
  EXPECT_FALSE(effective["options"].contains("help"));
}

TEST(ToolCli, OptionsSidecarSitsNextToTheOutput) {
  testing::ScratchDir dir;
  ToolCli cli("ml-foo", "Test tool.");
  FooOptions options;
  Bind(cli, options);
  const char* argv[] = {"ml-foo", "--input", "a.ply", "--depth", "11"};
  ASSERT_EQ(cli.Parse(5, argv), std::nullopt);
  WriteOptionsSidecar(cli, dir.File("mesh.ply"));
  const Json sidecar = ReadJsonFile(dir.File("mesh.ply.options.json"));
  EXPECT_EQ(sidecar["options"]["depth"], "11");
  EXPECT_EQ(sidecar, cli.EffectiveOptions());
}

TEST(ToolCli, SidecarRecordsInputHashes) {
  testing::ScratchDir dir;
  testing::WriteTextFile(dir.File("a.ply"), "first");
  std::filesystem::create_directories(dir.File("model/sub"));
  testing::WriteTextFile(dir.File("model/cameras.txt"), "12345");
  testing::WriteTextFile(dir.File("model/sub/x.txt"), "x");
  auto effective_for = [&](const std::string& input) {
    ToolCli cli("ml-foo", "Test tool.");
    FooOptions options;
    Bind(cli, options);
    std::string model;
    cli.app().add_option("--model", model, "model folder");
    cli.MarkInputs({"input", "model"});
    const std::string model_dir = dir.File("model");
    const char* argv[] = {"ml-foo", "--input", input.c_str(), "--model", model_dir.c_str()};
    EXPECT_EQ(cli.Parse(5, argv), std::nullopt);
    return cli.EffectiveOptions();
  };
  const Json first = effective_for(dir.File("a.ply"));
  EXPECT_EQ(first["inputs"]["input"]["hash"], HashFile(dir.File("a.ply")));
  ASSERT_TRUE(first["inputs"]["model"].contains("listing_hash"));
  // A changed input changes its hash; a file added below a folder changes the listing.
  testing::WriteTextFile(dir.File("a.ply"), "second");
  testing::WriteTextFile(dir.File("model/sub/y.txt"), "y");
  const Json second = effective_for(dir.File("a.ply"));
  EXPECT_NE(second["inputs"]["input"]["hash"], first["inputs"]["input"]["hash"]);
  EXPECT_NE(second["inputs"]["model"]["listing_hash"], first["inputs"]["model"]["listing_hash"]);
  const Json missing = effective_for(dir.File("nope.ply"));
  EXPECT_EQ(missing["inputs"]["input"]["missing"], true);
}

TEST(ToolCli, MarkInputsRejectsUnknownOption) {
  ToolCli cli("ml-foo", "Test tool.");
  FooOptions options;
  Bind(cli, options);
  try {
    cli.MarkInputs({"input", "mesh"});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("--mesh"));
  }
}

TEST(ToolCli, HelpAndVersionExitZero) {
  {
    ToolCli cli("ml-foo", "Test tool.");
    const char* argv[] = {"ml-foo", "--version"};
    ::testing::internal::CaptureStdout();
    EXPECT_EQ(cli.Parse(2, argv), 0);
    EXPECT_THAT(::testing::internal::GetCapturedStdout(), HasSubstr(MeshlocVersion()));
  }
  {
    ToolCli cli("ml-foo", "Test tool.");
    FooOptions options;
    Bind(cli, options);
    const char* argv[] = {"ml-foo", "--help"};
    ::testing::internal::CaptureStdout();
    EXPECT_EQ(cli.Parse(2, argv), 0);
    EXPECT_THAT(::testing::internal::GetCapturedStdout(), HasSubstr("--depth"));
  }
}

TEST(ToolCli, UsageErrorsExitTwo) {
  const auto parse = [](std::vector<const char*> argv) {
    ToolCli cli("ml-foo", "Test tool.");
    FooOptions options;
    Bind(cli, options);
    ::testing::internal::CaptureStderr();
    const auto code = cli.Parse(static_cast<int>(argv.size()), argv.data());
    ::testing::internal::GetCapturedStderr();
    return code;
  };
  EXPECT_EQ(parse({"ml-foo"}).value_or(0), 2);                                         // --input missing
  EXPECT_EQ(parse({"ml-foo", "--input", "a", "--depth", "40"}).value_or(0), 2);        // out of range
  EXPECT_EQ(parse({"ml-foo", "--input", "a", "--depth", "deep"}).value_or(0), 2);      // not a number
  EXPECT_EQ(parse({"ml-foo", "--input", "a", "--no_such_flag"}).value_or(0), 2);       // unknown flag
  EXPECT_EQ(parse({"ml-foo", "--input", "a", "--log_level", "loud"}).value_or(0), 2);  // bad level
}

TEST(RunTool, ErrorBecomesOneLineAndExitOne) {
  ToolCli cli("ml-foo", "Test tool.");
  ::testing::internal::CaptureStderr();
  const int code = RunTool(cli, [] { throw Error({"in.ply", 3, "face 0"}, "index out of range"); });
  const std::string printed = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 1);
  EXPECT_EQ(printed, "ml-foo: error: in.ply:3: face 0: index out of range\n");
}

TEST(RunTool, OtherExceptionsAreCaughtToo) {
  ToolCli cli("ml-foo", "Test tool.");
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunTool(cli, [] { throw std::bad_alloc(); }), 1);
  EXPECT_THAT(::testing::internal::GetCapturedStderr(), HasSubstr("ml-foo: error:"));
  EXPECT_EQ(RunTool(cli, [] {}), 0);
}

}  // namespace
}  // namespace meshloc
