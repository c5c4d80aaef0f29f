// hloc's feature and match files (HDF5), read and written through the HDF5 C
// API, so that features and matches computed by hloc's extractors and
// matchers (SuperPoint, DISK, ALIKED, SuperGlue, LightGlue, LoFTR, ...) plug
// in unchanged, and ours can be read by hloc.
//
// features.h5: one group per image name; a name with '/' is a chain of nested
// groups (as h5py creates them for "db/0001.jpg"). Each image group holds
//   keypoints    N x 2, float32 or float16 (x, y), hloc pixel coordinates
//   descriptors  D x N, float32, float16 or uint8 (optional)
//   scores       N, float32 or float16 (optional)
//   image_size   2 (width, height), any integer or float type (optional)
// hloc keypoints have (0, 0) at the *centre* of the top-left pixel; COLMAP's
// (and ours, libloc/features.h) have it at the top-left corner. The reader
// therefore ADDS 0.5 to every coordinate and the writer subtracts it.
//
// matches.h5: one group per pair, keyed by hloc's names_to_pair:
//   name0.replace('/', '-') + '/' + name1.replace('/', '-')
// (so the key is two nested groups), holding
//   matches0          N0, int16 / int32 / int64: index into image1's
//                     keypoints, -1 = unmatched
//   matching_scores0  N0, float16 / float32 (optional)
// Readers also find a pair stored reversed (name1/name0; its matches are
// inverted) and hloc's old flat key "name0_name1" (slashes as '-').
//
// Every reader error throws meshloc::Error naming the file and the item
// (image, pair, dataset). Writers write atomically (a temporary file in the
// destination's folder, renamed when complete). HDF5 is not thread-safe in
// Debian's build; every HDF5 call in this file goes through one process-wide
// mutex, so the classes below may be used from any number of threads.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "libloc/features.h"

namespace meshloc::loc {

// Read access to a features.h5, opened once.
class FeatureFile {
 public:
  // Throws Error naming `path` when it does not exist or is not HDF5.
  explicit FeatureFile(const std::string& path);
  ~FeatureFile();
  FeatureFile(FeatureFile&&) noexcept;
  FeatureFile& operator=(FeatureFile&&) noexcept;
  FeatureFile(const FeatureFile&) = delete;
  FeatureFile& operator=(const FeatureFile&) = delete;

  const std::string& path() const { return path_; }

  bool Contains(const std::string& image_name) const;
  // Keypoints in COLMAP pixel coordinates (hloc's + 0.5), scores, descriptors
  // (transposed to N x D, uint8 converted to float as stored) when
  // `with_descriptors`, and image_size when present (else 0 x 0). Throws
  // Error naming the file and the image for a missing group, a wrong shape,
  // a non-finite keypoint or an unsupported type.
  ImageFeatures Read(const std::string& image_name, bool with_descriptors = true) const;
  // Number of keypoints without reading them (Error as Read).
  size_t NumKeypoints(const std::string& image_name) const;
  // Every image name in the file ('/'-joined nested groups that hold a
  // `keypoints` dataset), sorted.
  std::vector<std::string> ImageNames() const;

 private:
  struct Impl;
  std::string path_;
  std::unique_ptr<Impl> impl_;
};

// Streams images into a new features.h5; nothing exists under `path` until
// Commit(). The destructor without Commit() removes the temporary file.
class FeatureFileWriter {
 public:
  // `float16`: keypoints, scores and descriptors stored as IEEE half (as
  // hloc's `as_half` option), halving the file; float32 otherwise.
  explicit FeatureFileWriter(const std::string& path, bool float16 = false);
  ~FeatureFileWriter();
  FeatureFileWriter(const FeatureFileWriter&) = delete;
  FeatureFileWriter& operator=(const FeatureFileWriter&) = delete;

  // Throws Error naming the image for a duplicate or empty name, a
  // non-finite keypoint, a descriptor array whose size is not N * D, or
  // scores not of size N. image_size is written when both sides are > 0.
  void Add(const std::string& image_name, const ImageFeatures& features);
  void Commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

void WriteFeatureFile(const std::vector<std::pair<std::string, ImageFeatures>>& features,
                      const std::string& path,
                      bool float16 = false);

// hloc's names_to_pair: "a/b.jpg", "c.jpg" -> "a-b.jpg/c.jpg".
std::string PairKey(const std::string& name0, const std::string& name1);

// Read access to a matches.h5, opened once.
class MatchFile {
 public:
  explicit MatchFile(const std::string& path);
  ~MatchFile();
  MatchFile(MatchFile&&) noexcept;
  MatchFile& operator=(MatchFile&&) noexcept;
  MatchFile(const MatchFile&) = delete;
  MatchFile& operator=(const MatchFile&) = delete;

  const std::string& path() const { return path_; }

  // True when the pair is stored under any of the accepted keys (forward,
  // reversed, old flat).
  bool Contains(const std::string& name0, const std::string& name1) const;
  // matches0 of image0 (size num_keypoints0) into image1's keypoints, with
  // scores when the file has them. A pair stored reversed is inverted. Throws
  // Error naming the file and the pair when it is missing, matches0 has the
  // wrong length, or an index is >= the other image's keypoint count or < -1.
  PairMatches Read(const std::string& name0,
                   const std::string& name1,
                   size_t num_keypoints0,
                   size_t num_keypoints1) const;

 private:
  struct Impl;
  std::string path_;
  std::unique_ptr<Impl> impl_;
};

// Streams pairs into a new matches.h5 (int32 matches0, float32
// matching_scores0, forward keys); nothing exists under `path` until Commit().
class MatchFileWriter {
 public:
  explicit MatchFileWriter(const std::string& path);
  ~MatchFileWriter();
  MatchFileWriter(const MatchFileWriter&) = delete;
  MatchFileWriter& operator=(const MatchFileWriter&) = delete;

  // Throws Error naming the pair for a duplicate pair or scores0 whose size
  // is neither 0 nor matches0's.
  void Add(const std::string& name0, const std::string& name1, const PairMatches& matches);
  void Commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

void WriteMatchFile(const std::vector<std::tuple<std::string, std::string, PairMatches>>& matches,
                    const std::string& path);

}  // namespace meshloc::loc
