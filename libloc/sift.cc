#include "libloc/sift.h"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <tuple>
#include <vector>

#include "libloc/feature_io.h"
#include "libmesh/error.h"

namespace meshloc::loc {
namespace {

// OpenCV's SIFT doubles the image with cv::resize (which maps pixel centres:
// x_up = 2 x + 0.5) but halves positions found there without the offset
// (x = x_up / 2), so every keypoint it reports lies a quarter pixel of the
// detection image right of and below the true position. Measured on Gaussian
// blobs at known sub-pixel positions (tests/libloc/sift_test.cc).
constexpr float kOpenCvUpsampleBiasPx = 0.25f;

cv::Mat ToGray(const mesh::ImageU8& image) {
  const ErrorLocation where{"", -1, "image"};
  ThrowUnless(image.width > 0 && image.height > 0, where, "the image is empty");
  ThrowUnless(image.pixels.size() == size_t(image.width) * image.height * image.channels,
              where,
              "pixel buffer size does not match width x height x channels");
  // cv::Mat over our buffer (no copy); cvtColor writes a new matrix.
  const int type = CV_8UC(std::max(image.channels, 1));
  const cv::Mat view(image.height, image.width, type, const_cast<uint8_t*>(image.pixels.data()));
  cv::Mat gray;
  switch (image.channels) {
    case 1:
      gray = view.clone();
      break;
    case 3:
      cv::cvtColor(view, gray, cv::COLOR_RGB2GRAY);
      break;
    case 4:
      cv::cvtColor(view, gray, cv::COLOR_RGBA2GRAY);
      break;
    default:
      throw Error(where, "unsupported channel count " + std::to_string(image.channels) + " (expected 1, 3 or 4)");
  }
  return gray;
}

// Strongest first; ties by position, then scale and angle, so the order (and
// the max_keypoints cut) does not depend on OpenCV's internal ordering.
bool StrongerKeypoint(const cv::KeyPoint& a, const cv::KeyPoint& b) {
  return std::make_tuple(-a.response, a.pt.y, a.pt.x, a.size, a.angle, a.octave) <
         std::make_tuple(-b.response, b.pt.y, b.pt.x, b.size, b.angle, b.octave);
}

bool SameKeypoint(const cv::KeyPoint& a, const cv::KeyPoint& b) {
  return a.pt == b.pt && a.size == b.size && a.octave == b.octave && a.response == b.response && a.angle == b.angle;
}

}  // namespace

void SiftOptions::Check() const {
  auto where = [](const char* field) { return ErrorLocation{"", -1, std::string("SiftOptions.") + field}; };
  ThrowUnless(max_keypoints >= 0, where("max_keypoints"), "must be >= 0 (0 = all)");
  ThrowUnless(max_side >= 0, where("max_side"), "must be >= 0 (0 = full resolution)");
  ThrowUnless(std::isfinite(contrast_threshold) && contrast_threshold > 0, where("contrast_threshold"), "must be > 0");
  ThrowUnless(std::isfinite(edge_threshold) && edge_threshold > 1, where("edge_threshold"), "must be > 1");
  ThrowUnless(std::isfinite(sigma) && sigma > 0, where("sigma"), "must be > 0");
  ThrowUnless(octave_layers >= 1, where("octave_layers"), "must be >= 1");
}

Json SiftOptions::ToJson() const {
  return Json{{"max_keypoints", max_keypoints},
              {"max_side", max_side},
              {"root_sift", root_sift},
              {"upright", upright},
              {"contrast_threshold", contrast_threshold},
              {"edge_threshold", edge_threshold},
              {"sigma", sigma},
              {"octave_layers", octave_layers}};
}

ImageFeatures ExtractSift(const mesh::ImageU8& image, const SiftOptions& options) {
  options.Check();
  cv::Mat gray = ToGray(image);
  const int longer = std::max(image.width, image.height);
  int width = image.width, height = image.height;
  if (options.max_side > 0 && longer > options.max_side) {
    const double s = static_cast<double>(options.max_side) / longer;
    width = std::max(1, static_cast<int>(std::lround(image.width * s)));
    height = std::max(1, static_cast<int>(std::lround(image.height * s)));
    cv::Mat resized;
    // INTER_AREA: the anti-aliased downscale (averages the covered pixels).
    cv::resize(gray, resized, cv::Size(width, height), 0, 0, cv::INTER_AREA);
    gray = resized;
  }

  // nfeatures = 0: we choose the strongest ourselves, deterministically.
  const cv::Ptr<cv::SIFT> sift =
      cv::SIFT::create(0, options.octave_layers, options.contrast_threshold, options.edge_threshold, options.sigma);
  std::vector<cv::KeyPoint> keypoints;
  sift->detect(gray, keypoints);
  if (options.upright) {
    for (cv::KeyPoint& kp : keypoints) kp.angle = 0.0f;
  }
  std::sort(keypoints.begin(), keypoints.end(), StrongerKeypoint);
  // Upright: the orientations OpenCV split a keypoint into are now equal.
  keypoints.erase(std::unique(keypoints.begin(), keypoints.end(), SameKeypoint), keypoints.end());
  // Descriptors for every keypoint, the cut after: OpenCV's compute() builds
  // its pyramid from the octaves of the keypoints it is given, so describing
  // only the strongest would change their descriptors with max_keypoints.
  cv::Mat descriptors;
  const size_t num_detected = keypoints.size();
  if (!keypoints.empty()) sift->compute(gray, keypoints, descriptors);
  // compute() keeps the keypoints it is given, in order; check rather than
  // trust it, as a silent drop would misalign scores and descriptors.
  ThrowUnless(keypoints.size() == num_detected && descriptors.rows == static_cast<int>(num_detected),
              {"", -1, "image"},
              "OpenCV's SIFT changed the keypoint set while computing descriptors");
  if (options.max_keypoints > 0 && keypoints.size() > static_cast<size_t>(options.max_keypoints)) {
    keypoints.resize(options.max_keypoints);
  }

  ImageFeatures features;
  features.image_width = image.width;
  features.image_height = image.height;
  const size_t n = keypoints.size();
  constexpr int kDim = 128;
  features.descriptor_dim = kDim;
  features.keypoints.resize(n);
  features.scores.resize(n);
  features.descriptors.resize(n * kDim);
  // Per-axis scale from the detection image to the original: borders map to
  // borders (W / W'), as DESIGN.md's camera scaling does.
  const float scale_x = static_cast<float>(image.width) / width;
  const float scale_y = static_cast<float>(image.height) / height;
  for (size_t i = 0; i < n; ++i) {
    const cv::KeyPoint& kp = keypoints[i];
    features.keypoints[i] = Eigen::Vector2f((kp.pt.x - kOpenCvUpsampleBiasPx + 0.5f) * scale_x,
                                            (kp.pt.y - kOpenCvUpsampleBiasPx + 0.5f) * scale_y);
    features.scores[i] = kp.response;
    const float* src = descriptors.ptr<float>(static_cast<int>(i));
    float* dst = features.descriptors.data() + i * kDim;
    if (options.root_sift) {
      double l1 = 0.0;
      for (int k = 0; k < kDim; ++k) l1 += std::abs(src[k]);
      const float inv = l1 > 0 ? static_cast<float>(1.0 / l1) : 0.0f;
      for (int k = 0; k < kDim; ++k) dst[k] = std::sqrt(std::abs(src[k]) * inv);
    } else {
      double l2 = 0.0;
      for (int k = 0; k < kDim; ++k) l2 += static_cast<double>(src[k]) * src[k];
      const float inv = l2 > 0 ? static_cast<float>(1.0 / std::sqrt(l2)) : 0.0f;
      for (int k = 0; k < kDim; ++k) dst[k] = src[k] * inv;
    }
  }
  return features;
}

Json ExtractSiftReport::ToJson() const {
  return Json{{"num_images", num_images}, {"num_keypoints", num_keypoints}, {"seconds", seconds}};
}

ExtractSiftReport ExtractSiftToFile(const std::string& images_dir,
                                    const std::string& image_suffix,
                                    const std::vector<std::string>& names,
                                    const std::string& names_source,
                                    const SiftOptions& options,
                                    int num_threads,
                                    const std::string& output_path,
                                    bool float16,
                                    const ProgressCallback& progress) {
  options.Check();
  ThrowUnless(num_threads >= 1, {"", -1, "num_threads"}, "must be >= 1");
  const auto start_time = std::chrono::steady_clock::now();
  std::set<std::string> seen;
  for (size_t i = 0; i < names.size(); ++i) {
    const ErrorLocation where{names_source, -1, "entry " + std::to_string(i + 1) + " ('" + names[i] + "')"};
    ThrowUnless(!names[i].empty(), where, "empty image name");
    ThrowUnless(seen.insert(names[i]).second, where, "the image is listed twice");
    const std::filesystem::path file = std::filesystem::path(images_dir) / (names[i] + image_suffix);
    std::error_code ec;
    ThrowUnless(std::filesystem::is_regular_file(file, ec), where, "no such image: " + file.string());
  }

  ExtractSiftReport report;
  report.num_images = names.size();
  FeatureFileWriter writer(output_path, float16);
  // Batches: images decoded and described in parallel, written in list order;
  // memory holds one batch.
  const size_t batch_size = 4 * static_cast<size_t>(num_threads);
  const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, num_threads);
  for (size_t begin = 0; begin < names.size(); begin += batch_size) {
    const size_t end = std::min(names.size(), begin + batch_size);
    std::vector<ImageFeatures> batch(end - begin);
    tbb::parallel_for(begin, end, [&](size_t i) {
      const std::string file = (std::filesystem::path(images_dir) / (names[i] + image_suffix)).string();
      try {
        batch[i - begin] = ExtractSift(mesh::ReadImageU8(file), options);
      } catch (const Error& e) {
        // ExtractSift's errors name no file; the image reader's already do.
        if (!e.where().file.empty()) throw;
        throw Error({file, -1, e.where().element}, e.message());
      }
    });
    for (size_t i = begin; i < end; ++i) {
      report.num_keypoints += batch[i - begin].NumKeypoints();
      writer.Add(names[i], batch[i - begin]);
    }
    if (progress) progress(end, names.size());
  }
  writer.Commit();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  return report;
}

}  // namespace meshloc::loc
