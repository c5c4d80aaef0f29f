#include "libmesh/progress.h"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

namespace meshloc {
namespace {

// Under CTest stderr is not a terminal, so the bar must stay silent: drawing
// into a log file would fill it with carriage returns.
TEST(ProgressReporter, DisabledWhenQuietOrNotATerminal) {
  ProgressReporter quiet(10, "quiet", /*quiet=*/true);
  EXPECT_FALSE(quiet.enabled());
  ::testing::internal::CaptureStderr();
  {
    ProgressReporter bar(10, "work", /*quiet=*/false);
    for (int i = 0; i < 10; ++i) bar.Update();
  }
  const std::string printed = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(printed, "");
}

TEST(ProgressReporter, ConcurrentUpdatesAreSafe) {
  ProgressReporter bar(4000, "threads", /*quiet=*/true);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&] {
      for (int i = 0; i < 1000; ++i) bar.Update();
    });
  }
  for (auto& t : threads) t.join();
  auto callback = bar.Callback();
  callback(4000, 4000);
  bar.Done();
  bar.Done();  // idempotent
  EXPECT_GE(bar.ElapsedSeconds(), 0.0);
}

}  // namespace
}  // namespace meshloc
