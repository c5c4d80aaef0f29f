// A progress bar for long loops, after pbrt-v4's ProgressReporter: drawn on
// stderr only when stderr is a terminal and not `quiet`; thread-safe Update.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>

namespace meshloc {

// The callback form libraries take: (done, total) -> void. Libraries call it
// from any thread; they never draw anything themselves.
using ProgressCallback = std::function<void(uint64_t done, uint64_t total)>;

class ProgressReporter {
 public:
  ProgressReporter(uint64_t total, std::string title, bool quiet);
  ~ProgressReporter();  // calls Done()
  ProgressReporter(const ProgressReporter&) = delete;
  ProgressReporter& operator=(const ProgressReporter&) = delete;

  void Update(uint64_t increment = 1);
  void Set(uint64_t done);
  void Done();
  // A ProgressCallback that forwards to Set().
  ProgressCallback Callback();

  bool enabled() const { return enabled_; }
  double ElapsedSeconds() const;

 private:
  void MaybeDraw(bool force);

  const uint64_t total_;
  const std::string title_;
  const bool enabled_;
  std::atomic<uint64_t> done_{0};
  std::atomic<bool> finished_{false};
  std::mutex draw_mutex_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace meshloc
