#include "libmesh/hloc_lists.h"

#include <cmath>
#include <cstdio>
#include <string_view>
#include <unordered_map>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/io_internal.h"

namespace meshloc::mesh {
namespace {

using io::AppendNumber;
using io::IsSpace;
using io::LineFields;
using io::TextLineReader;

// Calls `handle(fields, where)` for every line that is neither blank nor a
// '#' comment; `where` names the file and the line.
template <typename Handler>
void ForEachDataLine(const std::string& path, Handler&& handle) {
  TextLineReader in(path);
  LineFields fields;
  std::string_view line;
  while (in.NextDataLine(&line)) {
    fields.Reset(in, line);
    handle(fields, ErrorLocation{path, in.line_number(), ""});
  }
}

// Remembers the line of each name and throws, naming both lines, on a repeat.
class DuplicateNameCheck {
 public:
  void Add(const std::string& name, const ErrorLocation& where) {
    const auto [previous, inserted] = line_of_name_.emplace(name, where.line);
    if (!inserted) {
      throw Error(where,
                  "duplicate name '" + name + "' (lines " + std::to_string(previous->second) + " and " +
                      std::to_string(where.line) + ")");
    }
  }

 private:
  std::unordered_map<std::string, int64_t> line_of_name_;
};

// Names must read back as one field that is not a comment.
void CheckName(const std::string& name, const std::string& path, size_t index) {
  const ErrorLocation where{path, -1, "entry " + std::to_string(index)};
  ThrowUnless(!name.empty(), where, "the name is empty");
  ThrowUnless(name[0] != '#', where, "the name '" + name + "' starts with '#', which readers take as a comment");
  for (const char c : name) {
    ThrowUnless(!IsSpace(c), where, "the name '" + name + "' contains whitespace");
  }
}

std::string FormatNorm(double norm) {
  char text[40];
  std::snprintf(text, sizeof(text), "%.9g", norm);
  return text;
}

}  // namespace

std::vector<QueryEntry> ReadQueryList(const std::string& path) {
  std::vector<QueryEntry> queries;
  DuplicateNameCheck names;
  std::vector<std::string> tokens;
  ForEachDataLine(path, [&](const LineFields& fields, ErrorLocation where) {
    const std::string name(fields[0]);
    where.element = "query '" + name + "'";
    if (fields.size() < 4) {
      throw Error(where,
                  "expected 'name MODEL WIDTH HEIGHT params...', got " + std::to_string(fields.size()) + " fields");
    }
    names.Add(name, where);
    tokens.clear();
    for (size_t i = 0; i < fields.size(); ++i) tokens.emplace_back(fields[i]);
    queries.push_back(QueryEntry{name, ParseCamera(tokens, 1, where)});
  });
  return queries;
}

void WriteQueryList(const std::vector<QueryEntry>& queries, const std::string& path) {
  std::string out;
  for (size_t i = 0; i < queries.size(); ++i) {
    CheckName(queries[i].name, path, i);
    try {
      queries[i].camera.Check();
    } catch (const Error& e) {
      throw Error({path, -1, "query '" + queries[i].name + "'"}, e.message());
    }
    out += queries[i].name;
    out += ' ';
    out += queries[i].camera.ToString();
    out += '\n';
  }
  WriteFileAtomic(path, out);
}

std::vector<ImagePair> ReadPairs(const std::string& path) {
  std::vector<ImagePair> pairs;
  ForEachDataLine(path, [&](const LineFields& fields, const ErrorLocation& where) {
    if (fields.size() != 2) {
      throw Error(where, "expected 'query_name db_name', got " + std::to_string(fields.size()) + " fields");
    }
    pairs.emplace_back(std::string(fields[0]), std::string(fields[1]));
  });
  return pairs;
}

void WritePairs(const std::vector<ImagePair>& pairs, const std::string& path) {
  std::string out;
  for (size_t i = 0; i < pairs.size(); ++i) {
    CheckName(pairs[i].first, path, i);
    CheckName(pairs[i].second, path, i);
    out += pairs[i].first;
    out += ' ';
    out += pairs[i].second;
    out += '\n';
  }
  WriteFileAtomic(path, out);
}

std::vector<PoseEntry> ReadPoses(const std::string& path) {
  std::vector<PoseEntry> poses;
  DuplicateNameCheck names;
  ForEachDataLine(path, [&](const LineFields& fields, ErrorLocation where) {
    const std::string name(fields[0]);
    where.element = "pose '" + name + "'";
    if (fields.size() != 8) {
      throw Error(where, "expected 'name qw qx qy qz tx ty tz', got " + std::to_string(fields.size()) + " fields");
    }
    names.Add(name, where);
    static constexpr const char* kWhat[7] = {"qw", "qx", "qy", "qz", "tx", "ty", "tz"};
    double v[7];
    try {
      for (int i = 0; i < 7; ++i) v[i] = fields.FiniteDouble(1 + i, kWhat[i]);
    } catch (const Error& e) {
      throw Error(where, e.message());
    }
    Eigen::Quaterniond q(v[0], v[1], v[2], v[3]);
    const double norm = q.norm();
    if (!(std::abs(norm - 1.0) <= kUnitQuaternionTolerance)) {
      throw Error(where, "quaternion not unit length (|q| = " + FormatNorm(norm) + ")");
    }
    q.coeffs() /= norm;
    poses.push_back(PoseEntry{name, Rigid3(q, Eigen::Vector3d(v[4], v[5], v[6]))});
  });
  return poses;
}

void WritePoses(const std::vector<PoseEntry>& poses, const std::string& path) {
  std::string out;
  for (size_t i = 0; i < poses.size(); ++i) {
    CheckName(poses[i].name, path, i);
    const Rigid3& pose = poses[i].cam_from_world;
    const ErrorLocation where{path, -1, "pose '" + poses[i].name + "'"};
    ThrowUnless(pose.rotation.coeffs().allFinite() && pose.translation.allFinite(), where, "the pose is not finite");
    // What ReadPoses would reject is not written.
    ThrowUnless(std::abs(pose.rotation.norm() - 1.0) <= kUnitQuaternionTolerance,
                where,
                "quaternion not unit length (|q| = " + FormatNorm(pose.rotation.norm()) + ")");
    out += poses[i].name;
    for (const double value : {pose.rotation.w(),
                               pose.rotation.x(),
                               pose.rotation.y(),
                               pose.rotation.z(),
                               pose.translation.x(),
                               pose.translation.y(),
                               pose.translation.z()}) {
      out += ' ';
      AppendNumber(&out, value);
    }
    out += '\n';
  }
  WriteFileAtomic(path, out);
}

}  // namespace meshloc::mesh
