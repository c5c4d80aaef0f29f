// The text lists of hloc and visuallocalization.net:
//  - query lists with intrinsics: "name MODEL W H params..." one a line;
//  - image pairs: "query db" one a line, best first;
//  - poses (results / ground truth): "name qw qx qy qz tx ty tz" with
//    cam_from_world, one a line.
// Fields are separated by spaces or tabs; blank lines and lines starting with
// '#' are skipped; Windows line ends are accepted. Names may not contain
// whitespace (as in hloc). Readers throw meshloc::Error naming the file and
// the 1-based line.
//
// Writers write doubles in the shortest form that reads back to the same
// double (std::to_chars), so every list round-trips exactly, and write each
// file atomically (AtomicOutputFile). They throw meshloc::Error, leaving no
// file behind, for a name that is empty, contains whitespace or starts with
// '#' (it would not read back).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "libmesh/camera.h"
#include "libmesh/rigid3.h"

namespace meshloc::mesh {

struct QueryEntry {
  std::string name;
  Camera camera;
};

struct PoseEntry {
  std::string name;
  Rigid3 cam_from_world;
};

using ImagePair = std::pair<std::string, std::string>;

// Quaternions read from pose files must have |q| within this of 1; they are
// then normalized silently. Files with 6 significant digits per component
// deviate by up to about 1e-6 (4 components, each off by <= 5e-7, weighted by
// |q_i| whose sum is <= 2), so 1e-5 accepts them with margin, while anything
// that is not a rotation (a scaled quaternion, columns in the wrong order,
// a typo) is an error rather than a silently different pose.
inline constexpr double kUnitQuaternionTolerance = 1e-5;

// Duplicate query names are an error (naming both lines). Cameras are parsed
// with ParseCamera and pass Camera::Check.
std::vector<QueryEntry> ReadQueryList(const std::string& path);
void WriteQueryList(const std::vector<QueryEntry>& queries, const std::string& path);

// Pairs are kept in file order; repeated pairs are kept as they are.
std::vector<ImagePair> ReadPairs(const std::string& path);
void WritePairs(const std::vector<ImagePair>& pairs, const std::string& path);

// Duplicate names are an error (naming both lines). A quaternion whose norm
// differs from 1 by more than kUnitQuaternionTolerance, or any non-finite
// value, is an error.
std::vector<PoseEntry> ReadPoses(const std::string& path);
void WritePoses(const std::vector<PoseEntry>& poses, const std::string& path);

}  // namespace meshloc::mesh
