// matching_bench: MatchFeatures (both directions from the same distances),
// with its run-time-chosen kernel (AVX2 + FMA where the CPU has it) and with
// the portable one (Eigen GEMM at the build's baseline ISA), against OpenCV's
// cv::BFMatcher doing the same job -- knnMatch(k = 2) in both directions,
// Lowe's ratio on each, mutual check -- on the same RootSIFT-like
// descriptors, single-threaded. Prints median wall and CPU times, the rate in
// GFLOP/s of the n0 x n1 x D distance GEMM (2 n0 n1 D flops) each achieves,
// the ratios, and how many matches agree.
//
//   matching_bench [--n0 4096] [--n1 4096] [--repeats 5]
#include <time.h>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <random>
#include <tuple>
#include <vector>

#include "libloc/matching.h"

namespace {

using meshloc::loc::ImageFeatures;
using meshloc::loc::MatchOptions;
using meshloc::loc::PairMatches;

constexpr int kDim = 128;

struct Times {
  double wall = 0, cpu = 0;
};

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Non-negative, sparse-ish unit vectors like RootSIFT.
Eigen::VectorXf RandomDescriptor(std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Eigen::VectorXf v(kDim);
  for (int k = 0; k < kDim; ++k) v[k] = u(rng) * u(rng) * u(rng);
  return v.normalized();
}

// Image 1 sees 60% of image 0's points (noisy copies, shuffled) plus
// distractors, so the matchers have real decisions to make.
void MakePair(int n0, int n1, ImageFeatures* a, ImageFeatures* b) {
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.0f, 0.02f);
  std::vector<Eigen::VectorXf> d0, d1;
  for (int i = 0; i < n0; ++i) d0.push_back(RandomDescriptor(rng));
  for (int i = 0; i < n1; ++i) {
    if (i < n1 * 6 / 10 && i < n0) {
      Eigen::VectorXf v = d0[i];
      for (int k = 0; k < kDim; ++k) v[k] = std::max(0.0f, v[k] + noise(rng));
      d1.push_back(v.normalized());
    } else {
      d1.push_back(RandomDescriptor(rng));
    }
  }
  std::shuffle(d1.begin(), d1.end(), rng);
  for (auto [descriptors, f] : {std::pair{&d0, a}, std::pair{&d1, b}}) {
    f->descriptor_dim = kDim;
    for (size_t i = 0; i < descriptors->size(); ++i) {
      f->keypoints.emplace_back(float(i), 0.0f);
      f->descriptors.insert(f->descriptors.end(), (*descriptors)[i].data(), (*descriptors)[i].data() + kDim);
    }
  }
}

std::vector<int> OpenCvMutualRatio(const cv::Mat& a, const cv::Mat& b, float ratio) {
  const cv::BFMatcher matcher(cv::NORM_L2, /*crossCheck=*/false);
  std::vector<std::vector<cv::DMatch>> ab, ba;
  matcher.knnMatch(a, b, ab, 2);
  matcher.knnMatch(b, a, ba, 2);
  auto passes = [&](const std::vector<cv::DMatch>& m) {
    return m.size() == 1 || (m.size() == 2 && m[0].distance <= ratio * m[1].distance);
  };
  std::vector<int> matches(a.rows, -1);
  for (int i = 0; i < a.rows; ++i) {
    if (ab[i].empty() || !passes(ab[i])) continue;
    const int j = ab[i][0].trainIdx;
    if (!passes(ba[j]) || ba[j][0].trainIdx != i) continue;
    matches[i] = j;
  }
  return matches;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("MatchFeatures versus cv::BFMatcher (knnMatch k=2 both ways + ratio + mutual), one thread");
  int n0 = 4096, n1 = 4096, repeats = 5;
  app.add_option("--n0", n0, "descriptors of image 0")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--n1", n1, "descriptors of image 1")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--repeats", repeats, "timed runs (the median is printed)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  cv::setNumThreads(1);

  ImageFeatures a, b;
  MakePair(n0, n1, &a, &b);
  const cv::Mat ma(n0, kDim, CV_32F, a.descriptors.data()), mb(n1, kDim, CV_32F, b.descriptors.data());
  MatchOptions options;  // ratio 0.8, mutual

  // Medians of wall and thread CPU time (the latter is what a loaded machine
  // distorts least).
  auto median_seconds = [&](auto&& run) {
    std::vector<double> wall, cpu;
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      const double c0 = ThreadCpuSeconds();
      run();
      cpu.push_back(ThreadCpuSeconds() - c0);
      wall.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    for (auto* v : {&wall, &cpu}) std::nth_element(v->begin(), v->begin() + v->size() / 2, v->end());
    return Times{wall[wall.size() / 2], cpu[cpu.size() / 2]};
  };
  PairMatches ours, portable;
  std::vector<int> theirs;
  MatchOptions portable_options = options;
  portable_options.kernel = meshloc::loc::MatchKernel::kPortable;
  const Times t_ours = median_seconds([&] { ours = meshloc::loc::MatchFeatures(a, b, options); });
  const Times t_portable = median_seconds([&] { portable = meshloc::loc::MatchFeatures(a, b, portable_options); });
  const Times t_cv = median_seconds([&] { theirs = OpenCvMutualRatio(ma, mb, 0.8f); });
  size_t agree = 0, agree_portable = 0, n_ours = 0, n_portable = 0, n_cv = 0;
  for (int i = 0; i < n0; ++i) {
    n_ours += ours.matches0[i] >= 0;
    n_portable += portable.matches0[i] >= 0;
    n_cv += theirs[i] >= 0;
    agree += ours.matches0[i] >= 0 && ours.matches0[i] == theirs[i];
    agree_portable += ours.matches0[i] >= 0 && ours.matches0[i] == portable.matches0[i];
  }
  const double gflop = 2.0 * n0 * n1 * kDim * 1e-9;
  std::printf("descriptors %d x %d, D = %d, ratio 0.8, mutual, 1 thread, median of %d\n", n0, n1, kDim, repeats);
  std::printf("| matcher | wall ms | CPU ms | GEMM GFLOP/s (CPU) | matches |\n|---|---|---|---|---|\n");
  for (const auto& [name, t, n] : {std::tuple{"MatchFeatures (auto)", t_ours, n_ours},
                                   std::tuple{"MatchFeatures (portable)", t_portable, n_portable},
                                   std::tuple{"cv::BFMatcher x2", t_cv, n_cv}}) {
    std::printf("| %s | %.1f | %.1f | %.1f | %zu |\n", name, 1e3 * t.wall, 1e3 * t.cpu, gflop / t.cpu, n);
  }
  std::printf("CPU-time speed-up of auto: %.2fx over portable, %.2fx over cv::BFMatcher\n",
              t_portable.cpu / t_ours.cpu,
              t_cv.cpu / t_ours.cpu);
  std::printf(
      "auto's matches identical to cv::BFMatcher's: %zu, to portable's: %zu (of %zu)\n", agree, agree_portable, n_ours);
  return 0;
}
