// matching_bench: MatchFeatures (one GEMM per block, both directions from the
// same distances) against OpenCV's cv::BFMatcher doing the same job --
// knnMatch(k = 2) in both directions, Lowe's ratio on each, mutual check --
// on the same RootSIFT-like descriptors, single-threaded. Prints the times,
// their ratio and how many matches agree.
//
//   matching_bench [--n0 4096] [--n1 4096] [--repeats 5]
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <random>
#include <vector>

#include "libloc/matching.h"

namespace {

using meshloc::loc::ImageFeatures;
using meshloc::loc::MatchOptions;
using meshloc::loc::PairMatches;

constexpr int kDim = 128;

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

  auto median_seconds = [&](auto&& run) {
    std::vector<double> times;
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      run();
      times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::nth_element(times.begin(), times.begin() + times.size() / 2, times.end());
    return times[times.size() / 2];
  };
  PairMatches ours;
  std::vector<int> theirs;
  const double t_ours = median_seconds([&] { ours = meshloc::loc::MatchFeatures(a, b, options); });
  const double t_cv = median_seconds([&] { theirs = OpenCvMutualRatio(ma, mb, 0.8f); });
  size_t agree = 0, n_ours = 0, n_cv = 0;
  for (int i = 0; i < n0; ++i) {
    n_ours += ours.matches0[i] >= 0;
    n_cv += theirs[i] >= 0;
    agree += ours.matches0[i] >= 0 && ours.matches0[i] == theirs[i];
  }
  std::printf("descriptors %d x %d, D = %d, ratio 0.8, mutual, 1 thread, median of %d\n", n0, n1, kDim, repeats);
  std::printf("MatchFeatures      %8.1f ms  %zu matches\n", 1e3 * t_ours, n_ours);
  std::printf("cv::BFMatcher x2   %8.1f ms  %zu matches\n", 1e3 * t_cv, n_cv);
  std::printf("speed-up %.2fx, %zu matches identical\n", t_cv / t_ours, agree);
  return 0;
}
