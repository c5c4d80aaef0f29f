// The text lists of hloc and visuallocalization.net:
//  - query lists with intrinsics: "name MODEL W H params..." one a line;
//  - image pairs: "query db" one a line, best first;
//  - poses (results / ground truth): "name qw qx qy qz tx ty tz" with
//    cam_from_world, one a line.
// Blank lines and lines starting with '#' are skipped. Names may not contain
// whitespace (as in hloc). Readers throw meshloc::Error with file and line.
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

std::vector<QueryEntry> ReadQueryList(const std::string& path);
void WriteQueryList(const std::vector<QueryEntry>& queries, const std::string& path);

std::vector<ImagePair> ReadPairs(const std::string& path);
void WritePairs(const std::vector<ImagePair>& pairs, const std::string& path);

// Duplicate names are an error (naming both lines).
std::vector<PoseEntry> ReadPoses(const std::string& path);
void WritePoses(const std::vector<PoseEntry>& poses, const std::string& path);

}  // namespace meshloc::mesh
