#include "libmesh/subprocess.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "libmesh/error.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::HasSubstr;

TEST(RunProcess, CapturesOutputAndExitCode) {
  const ProcessResult ok = RunProcess({"sh", "-c", "echo out; echo err >&2; exit 0"});
  EXPECT_EQ(ok.exit_code, 0);
  EXPECT_THAT(ok.output, HasSubstr("out\n"));
  EXPECT_THAT(ok.output, HasSubstr("err\n"));
  EXPECT_EQ(RunProcess({"sh", "-c", "exit 3"}).exit_code, 3);
  EXPECT_EQ(RunProcess({"sh", "-c", "kill -9 $$"}).exit_code, 128 + 9);
}

TEST(RunProcess, PassesArgumentsWithoutAShell) {
  // A path with a space and a quote arrives as one argument, untouched.
  const ProcessResult r = RunProcess({"printf", "%s|", "a b", "it's", "$HOME"});
  EXPECT_EQ(r.output, "a b|it's|$HOME|");
  EXPECT_EQ(CommandLine({"printf", "a b", "it's"}), "printf 'a b' 'it'\\''s'");
}

TEST(RunProcess, KeepsOnlyTheTailOfLongOutput) {
  const ProcessResult r = RunProcess({"sh", "-c", "seq 1 100000"}, 1000);
  EXPECT_LE(r.output.size(), 1000u);
  EXPECT_THAT(r.output, HasSubstr("100000\n"));
}

TEST(RunProcess, MissingProgramAndFailureAreErrors) {
  EXPECT_THAT(testing::ErrorOf([] { RunProcess({"meshloc-no-such-program"}); }), HasSubstr("meshloc-no-such-program"));
  const std::string message = testing::ErrorOf([] {
    RunProcessOrThrow({"sh", "-c", "echo first; echo why it failed >&2; exit 2"}, "stage x");
  });
  EXPECT_THAT(message, HasSubstr("stage x"));
  EXPECT_THAT(message, HasSubstr("status 2"));
  EXPECT_THAT(message, HasSubstr("why it failed"));
}

}  // namespace
}  // namespace meshloc
