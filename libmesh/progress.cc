#include "libmesh/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace meshloc {

ProgressReporter::ProgressReporter(uint64_t total, std::string title, bool quiet)
    : total_(total),
      title_(std::move(title)),
      enabled_(!quiet && ::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

ProgressReporter::~ProgressReporter() {
  Done();
}

void ProgressReporter::Update(uint64_t increment) {
  done_.fetch_add(increment, std::memory_order_relaxed);
  MaybeDraw(false);
}

void ProgressReporter::Set(uint64_t done) {
  done_.store(done, std::memory_order_relaxed);
  MaybeDraw(false);
}

ProgressCallback ProgressReporter::Callback() {
  return [this](uint64_t done, uint64_t) { Set(done); };
}

double ProgressReporter::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void ProgressReporter::Done() {
  if (finished_.exchange(true)) return;
  if (!enabled_) return;
  done_.store(std::max(done_.load(), total_));
  MaybeDraw(true);
  std::fputc('\n', stderr);
}

void ProgressReporter::MaybeDraw(bool force) {
  if (!enabled_) return;
  std::unique_lock<std::mutex> lock(draw_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return;  // another thread is drawing
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  const uint64_t done = std::min(done_.load(std::memory_order_relaxed), total_);
  const double fraction = total_ == 0 ? 1.0 : static_cast<double>(done) / static_cast<double>(total_);
  constexpr int kWidth = 40;
  const int filled = static_cast<int>(fraction * kWidth);
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double eta = fraction > 0 ? elapsed * (1.0 - fraction) / fraction : 0.0;
  std::fprintf(stderr,
               "\r%s [%.*s%*s] %3d%% (%.1fs, eta %.1fs)",
               title_.c_str(),
               filled,
               "========================================",
               kWidth - filled,
               "",
               static_cast<int>(fraction * 100),
               elapsed,
               eta);
  std::fflush(stderr);
}

}  // namespace meshloc
