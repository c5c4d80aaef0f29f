#include "libmesh/off_io.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <optional>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/io_internal.h"

namespace meshloc::mesh {
namespace {

using io::Quote;

// Tokens of an OFF file with '#' comments removed. A record takes the tokens
// it needs from as many lines as it takes; its optional trailing part (vertex
// color, face color) is what is left of the line its last required token was
// on.
class OffTokens {
 public:
  OffTokens(std::string_view text, const std::string& path) : lines_(text), tokens_(), path_(path) {}

  bool Next(std::string_view* token) {
    while (!tokens_.Next(token)) {
      std::string_view line;
      if (!lines_.Next(&line)) return false;
      tokens_ = io::Tokenizer(io::StripComment(line));
    }
    return true;
  }
  // Takes the rest of the current line's tokens (at most `max` + 1 of them).
  int RestOfLine(std::string_view* out, int max) {
    int n = 0;
    std::string_view token;
    while (n <= max && tokens_.Next(&token)) out[n++] = token;
    tokens_ = io::Tokenizer();
    return n;
  }
  int64_t line() const { return lines_.line_number(); }
  ErrorLocation Where(const std::string& element) const { return {path_, line(), element}; }
  // "vertex 12" etc., built only when an error is thrown.
  ErrorLocation Where(const char* kind, uint64_t index) const { return Where(kind + (" " + std::to_string(index))); }

  std::string_view Require(const char* kind, uint64_t index, const char* what) {
    std::string_view token;
    if (!Next(&token)) {
      throw Error(Where(kind, index), std::string("file ends before the ") + what + " (truncated?)");
    }
    return token;
  }

 private:
  io::LineScanner lines_;
  io::Tokenizer tokens_;
  const std::string& path_;
};

struct OffVariant {
  bool colors = false;
  bool normals = false;
};

OffVariant ParseKeyword(std::string_view keyword, const ErrorLocation& where) {
  OffVariant variant;
  std::string_view prefix = keyword;
  if (prefix.size() < 3 || prefix.substr(prefix.size() - 3) != "OFF") {
    throw Error(where, "expected the OFF header keyword (OFF, COFF, NOFF, CNOFF), found " + Quote(keyword));
  }
  prefix.remove_suffix(3);
  if (!prefix.empty() && prefix.front() == 'C') {
    variant.colors = true;
    prefix.remove_prefix(1);
  }
  if (!prefix.empty() && prefix.front() == 'N') {
    variant.normals = true;
    prefix.remove_prefix(1);
  }
  if (!prefix.empty()) {
    throw Error(where,
                "unsupported OFF variant " + Quote(keyword) +
                    " (supported: OFF, COFF, NOFF, CNOFF; no texture coordinates, homogeneous or n-D)");
  }
  return variant;
}

template <typename Int>
Int ParseCount(std::string_view token, const ErrorLocation& where, const char* what) {
  Int value = 0;
  if (!io::ParseNumber(token, &value) || value < 0) {
    throw Error(where, std::string("expected the ") + what + " (a non-negative integer), found " + Quote(token));
  }
  return value;
}

bool LooksLikeFloat(std::string_view token) {
  return token.find_first_of(".eE") != std::string_view::npos;
}

// COFF colors are 0-255 integers or 0-1 floats (alpha optional, ignored). The
// file decides as a whole: if any color component is written as a float
// ("0.9", "1.0", "1e-1") every color is read as 0-1, otherwise as 0-255.
// This is how CGAL and Geomview tell the two apart as well; a file of floats
// that happen to be written without a decimal point ("0 0 1") is read as
// integers, which is the format's own ambiguity.
class OffColors {
 public:
  void Add(const float* rgb, bool float_notation, size_t vertex, int64_t line) {
    for (int k = 0; k < 3; ++k) {
      values_.push_back(rgb[k]);
      const bool integral = rgb[k] == std::floor(rgb[k]);
      if (!first_bad_float_ && !(rgb[k] >= 0.0f && rgb[k] <= 1.0f)) first_bad_float_ = Location{vertex, line};
      if (!first_bad_int_ && !(integral && rgb[k] >= 0.0f && rgb[k] <= 255.0f)) first_bad_int_ = Location{vertex, line};
    }
    any_float_ |= float_notation;
  }

  std::vector<Rgb8> Finish(const std::string& path) const {
    const auto& bad = any_float_ ? first_bad_float_ : first_bad_int_;
    if (bad) {
      throw Error({path, bad->line, "vertex " + std::to_string(bad->vertex)},
                  any_float_ ? "color component outside [0, 1] (the file writes colors as floats)"
                             : "color component is not an integer in [0, 255]");
    }
    std::vector<Rgb8> colors(values_.size() / 3);
    const float scale = any_float_ ? 255.0f : 1.0f;
    for (size_t i = 0; i < colors.size(); ++i) {
      for (int k = 0; k < 3; ++k) colors[i][k] = static_cast<uint8_t>(std::lround(values_[3 * i + k] * scale));
    }
    return colors;
  }

 private:
  struct Location {
    size_t vertex;
    int64_t line;
  };
  std::vector<float> values_;
  bool any_float_ = false;
  std::optional<Location> first_bad_float_;
  std::optional<Location> first_bad_int_;
};

float ParseCoordinate(std::string_view token, const ErrorLocation& where) {
  float value = 0.0f;
  if (!io::ParseNumber(token, &value)) throw Error(where, "malformed number " + Quote(token));
  if (!std::isfinite(value)) throw Error(where, "coordinate " + Quote(token) + " is not finite");
  return value;
}

}  // namespace

Mesh ReadOffMesh(const std::string& path) {
  const std::string data = io::ReadWholeFile(path);
  OffTokens tokens(data, path);
  std::string_view token;
  if (!tokens.Next(&token)) throw Error({path, tokens.line(), "header"}, "file is empty");
  const OffVariant variant = ParseKeyword(token, tokens.Where("header"));
  // "OFF BINARY" puts the next token on the keyword line.
  const int64_t keyword_line = tokens.line();
  std::string_view nv_token;
  if (!tokens.Next(&nv_token)) throw Error(tokens.Where("header"), "file ends before the vertex count (truncated?)");
  if (nv_token == "BINARY") throw Error({path, keyword_line, "header"}, "binary OFF is not supported");
  const auto nv = ParseCount<uint64_t>(nv_token, tokens.Where("header"), "vertex count");
  std::string_view counts[3];
  const int n = tokens.RestOfLine(counts, 2);
  if (n < 1 || n > 2) {
    throw Error(tokens.Where("header"),
                "expected 'vertices faces [edges]' counts on one line, found " + std::to_string(n + 1) + " numbers");
  }
  const auto nf = ParseCount<uint64_t>(counts[0], tokens.Where("header"), "face count");
  if (n == 2) ParseCount<uint64_t>(counts[1], tokens.Where("header"), "edge count");

  Mesh mesh;
  // Every vertex takes at least 6 bytes ("0 0 0\n"), every face 8: cap the
  // reservations by the file size so a corrupt header cannot exhaust memory.
  mesh.positions.reserve(std::min<uint64_t>(nv, data.size() / 6));
  mesh.faces.reserve(std::min<uint64_t>(nf, data.size() / 8));
  if (variant.normals) mesh.normals.reserve(mesh.positions.capacity());
  OffColors colors;

  const int coords = variant.normals ? 6 : 3;
  for (uint64_t i = 0; i < nv; ++i) {
    float values[6];
    for (int k = 0; k < coords; ++k) {
      const std::string_view t = tokens.Require("vertex", i, "vertex coordinates");
      values[k] = ParseCoordinate(t, tokens.Where("vertex", i));
    }
    mesh.positions.emplace_back(values[0], values[1], values[2]);
    if (variant.normals) mesh.normals.emplace_back(values[3], values[4], values[5]);
    std::string_view extra[5];
    const int num_extra = tokens.RestOfLine(extra, 4);
    if (variant.colors) {
      if (num_extra != 3 && num_extra != 4) {
        throw Error(
            tokens.Where("vertex", i),
            "expected 3 or 4 color components after the coordinates, found " + std::to_string(num_extra) + " tokens");
      }
      float rgb[3];
      bool float_notation = false;
      for (int k = 0; k < num_extra; ++k) {
        float c = 0.0f;
        if (!io::ParseNumber(extra[k], &c))
          throw Error(tokens.Where("vertex", i), "malformed color " + Quote(extra[k]));
        if (k < 3) rgb[k] = c;
        float_notation |= LooksLikeFloat(extra[k]);
      }
      colors.Add(rgb, float_notation, i, tokens.line());
    } else if (num_extra != 0) {
      throw Error(tokens.Where("vertex", i),
                  "unexpected token " + Quote(extra[0]) + " after the " + std::to_string(coords) +
                      " vertex values (one vertex a line)");
    }
  }

  std::vector<uint32_t> polygon;
  for (uint64_t f = 0; f < nf; ++f) {
    const std::string_view count_token = tokens.Require("face", f, "face");
    uint32_t count = 0;
    if (!io::ParseNumber(count_token, &count)) {
      throw Error(tokens.Where("face", f), "expected the corner count of the face, found " + Quote(count_token));
    }
    if (count < 3)
      throw Error(tokens.Where("face", f), "face has " + std::to_string(count) + " corners (need 3 or more)");
    polygon.clear();
    for (uint32_t k = 0; k < count; ++k) {
      const std::string_view t = tokens.Require("face", f, "face's vertex indices");
      int64_t index = -1;
      if (!io::ParseNumber(t, &index)) throw Error(tokens.Where("face", f), "malformed vertex index " + Quote(t));
      if (index < 0 || static_cast<uint64_t>(index) >= nv) {
        throw Error(tokens.Where("face", f),
                    "vertex index " + std::to_string(index) + " out of range (" + std::to_string(nv) + " vertices)");
      }
      polygon.push_back(static_cast<uint32_t>(index));
    }
    // Optional face color (colormap index, RGB or RGBA), not kept: Mesh
    // has no face colors.
    std::string_view extra[5];
    const int num_extra = tokens.RestOfLine(extra, 4);
    if (num_extra == 2 || num_extra > 4) {
      throw Error(tokens.Where("face", f),
                  "unexpected " + std::to_string(num_extra) + " tokens after the " + std::to_string(count) +
                      " vertex indices (expected none or a 1, 3 or 4 component face color)");
    }
    for (int k = 0; k < num_extra; ++k) {
      float c = 0.0f;
      if (!io::ParseNumber(extra[k], &c))
        throw Error(tokens.Where("face", f), "malformed face color " + Quote(extra[k]));
    }
    for (uint32_t k = 1; k + 1 < count; ++k) mesh.faces.push_back({polygon[0], polygon[k], polygon[k + 1]});
  }
  // Like CGAL's reader, ignore what follows the header's count of faces
  // (CGAL's own prim.off lists one face more than its header says), but say so.
  if (tokens.Next(&token)) {
    spdlog::warn(
        "{}:{}: ignoring content after the last of the {} faces the header announces", path, tokens.line(), nf);
  }
  if (variant.colors) mesh.colors = colors.Finish(path);
  mesh.Validate(path);
  return mesh;
}

void WriteOffMesh(const Mesh& mesh, const std::string& path) {
  mesh.Validate(path);
  AtomicOutputFile out(path);
  io::ChunkedWriter w(out.stream());
  const bool colors = mesh.HasColors();
  const bool normals = mesh.HasNormals();
  w.Put(colors ? "C" : "").Put(normals ? "N" : "").Put("OFF").EndLine();
  w.PutInt(mesh.NumVertices()).Put(' ').PutInt(mesh.NumFaces()).Put(" 0").EndLine();
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    const Vec3f& p = mesh.positions[i];
    w.Put(p.x()).Put(' ').Put(p.y()).Put(' ').Put(p.z());
    if (normals) {
      const Vec3f& n = mesh.normals[i];
      w.Put(' ').Put(n.x()).Put(' ').Put(n.y()).Put(' ').Put(n.z());
    }
    if (colors) {
      const Rgb8& c = mesh.colors[i];
      w.Put(' ').PutInt(c[0]).Put(' ').PutInt(c[1]).Put(' ').PutInt(c[2]);
    }
    w.EndLine();
  }
  for (const Face& f : mesh.faces) {
    w.Put("3 ").PutInt(f[0]).Put(' ').PutInt(f[1]).Put(' ').PutInt(f[2]).EndLine();
  }
  w.Flush();
  out.Commit();
}

}  // namespace meshloc::mesh
