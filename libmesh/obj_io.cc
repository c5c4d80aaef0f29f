#include "libmesh/obj_io.h"

#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <optional>
#include <set>
#include <unordered_map>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/io_internal.h"

namespace meshloc::mesh {
namespace {

namespace fs = std::filesystem;
using io::Quote;

// ---------------------------------------------------------------- MTL ----

// Number of arguments of the map_Kd options of the MTL specification; -o, -s
// and -t take 1 to 3 numbers (kVariable).
constexpr int kVariable = -1;
int MapOptionArgs(std::string_view option) {
  static const std::pair<const char*, int> kOptions[] = {{"-blendu", 1},
                                                         {"-blendv", 1},
                                                         {"-cc", 1},
                                                         {"-clamp", 1},
                                                         {"-texres", 1},
                                                         {"-bm", 1},
                                                         {"-boost", 1},
                                                         {"-imfchan", 1},
                                                         {"-type", 1},
                                                         {"-mm", 2},
                                                         {"-o", kVariable},
                                                         {"-s", kVariable},
                                                         {"-t", kVariable}};
  for (const auto& [name, args] : kOptions) {
    if (option == name) return args;
  }
  return -2;
}

// The image path of a "map_Kd [options] path" statement: the options are
// skipped, the rest of the line (which may contain spaces) is the path.
std::string MapKdPath(std::string_view rest, const ErrorLocation& where) {
  rest = io::Trim(rest);
  while (!rest.empty() && rest.front() == '-') {
    io::Tokenizer tokens(rest);
    std::string_view option;
    tokens.Next(&option);
    const int args = MapOptionArgs(option);
    if (args == -2) throw Error(where, "unknown map_Kd option " + Quote(option));
    std::string_view arg;
    if (args == kVariable) {
      float number = 0.0f;
      for (int k = 0; k < 3; ++k) {
        io::Tokenizer probe = tokens;
        if (!probe.Next(&arg) || !io::ParseNumber(arg, &number)) break;
        tokens = probe;
      }
    } else {
      for (int k = 0; k < args; ++k) {
        if (!tokens.Next(&arg)) throw Error(where, "map_Kd option " + Quote(option) + " lacks its argument");
      }
    }
    rest = tokens.Rest();
  }
  if (rest.empty()) throw Error(where, "map_Kd names no image file");
  return std::string(rest);
}

struct MaterialTable {
  std::unordered_map<std::string, int32_t> texture_of;  // material name -> texture index or -1
  std::set<std::string> warned;                         // undefined names already reported
};

// Reads `mtl_relative` (as written after mtllib, relative to the OBJ folder)
// into `table`, adding one texture per material with a map_Kd. A missing
// library is common in files found in the wild (the OBJ was copied without
// it): warn and read the faces untextured.
void ReadMtl(const std::string& obj_path,
             int64_t obj_line,
             const std::string& mtl_relative,
             MaterialTable* table,
             std::vector<TextureRef>* textures) {
  const fs::path mtl_path = fs::path(obj_path).parent_path() / mtl_relative;
  if (!fs::is_regular_file(mtl_path)) {
    spdlog::warn("{}:{}: material library '{}' not found ({}); its materials are read as untextured",
                 obj_path,
                 obj_line,
                 mtl_relative,
                 mtl_path.string());
    return;
  }
  const std::string mtl = mtl_path.string();
  const std::string data = io::ReadWholeFile(mtl);
  const fs::path mtl_folder = fs::path(mtl_relative).parent_path();
  io::LineScanner lines(data);
  std::string_view line;
  std::string current;
  bool have_current = false;
  while (lines.Next(&line)) {
    line = io::Trim(line);
    if (line.empty() || line.front() == '#') continue;
    io::Tokenizer tokens(line);
    std::string_view keyword;
    tokens.Next(&keyword);
    if (keyword == "newmtl") {
      current = std::string(tokens.Rest());
      if (current.empty()) throw Error({mtl, lines.line_number(), "newmtl"}, "material has no name");
      have_current = true;
      table->texture_of.emplace(current, -1);
    } else if (keyword == "map_Kd") {
      if (!have_current) throw Error({mtl, lines.line_number(), "map_Kd"}, "map_Kd before any newmtl");
      const fs::path image = MapKdPath(tokens.Rest(), {mtl, lines.line_number(), "map_Kd"});
      // Texture paths are relative to the MTL file; TextureRef paths are
      // relative to the OBJ that names the MTL.
      const std::string ref = image.is_absolute() ? image.string() : (mtl_folder / image).lexically_normal().string();
      int32_t& index = table->texture_of[current];
      if (index < 0) {
        index = static_cast<int32_t>(textures->size());
        textures->push_back({ref});
      } else {
        (*textures)[index].path = ref;
      }
    }
  }
}

// ---------------------------------------------------------------- OBJ ----

struct Corner {
  uint32_t v;
  int32_t vt;  // -1 if absent
  int32_t vn;  // -1 if absent
};

// Resolves a 1-based or negative (relative to the end) OBJ index against the
// `count` elements defined so far. Elements must be defined before the faces
// that use them, which relative indices need anyway and every exporter does.
// `where` makes the error location, only when one is thrown (building it
// for every corner would cost more than parsing the corner).
template <typename Where>
uint32_t ResolveIndex(std::string_view token, size_t count, const char* what, const Where& where) {
  int64_t raw = 0;
  if (!io::ParseNumber(token, &raw)) throw Error(where(), std::string("malformed ") + what + " index " + Quote(token));
  const int64_t n = static_cast<int64_t>(count);
  const int64_t index = raw > 0 ? raw - 1 : n + raw;
  if (raw == 0 || index < 0 || index >= n) {
    throw Error(where(),
                std::string(what) + " index " + std::to_string(raw) + " out of range (" + std::to_string(count) +
                    " defined so far; indices are 1-based, negative ones relative)");
  }
  return static_cast<uint32_t>(index);
}

// Per-vertex normals from OBJ's per-corner ones: a vertex whose corners all
// reference the same normal value keeps it as written; a vertex whose
// corners disagree (hard edges) gets the normalized mean of its corners'
// unit normals. Vertices no corner gives a normal get the normalized sum of
// their faces' area-weighted normals, isolated vertices (0, 0, 0).
class NormalMerger {
 public:
  void Note(uint32_t v, const Vec3f& n, size_t num_vertices) {
    if (state_.size() < num_vertices) {
      state_.resize(num_vertices, 0);
      first_.resize(num_vertices, Vec3f::Zero());
      sum_.resize(num_vertices, Vec3f::Zero());
    }
    const float length = n.norm();
    const Vec3f unit = length > 0.0f ? Vec3f(n / length) : Vec3f::Zero();
    if (state_[v] == 0) {
      first_[v] = n;
      sum_[v] = unit;
      state_[v] = 1;
    } else {
      sum_[v] += unit;
      if (n != first_[v]) state_[v] = 2;
    }
  }
  bool Any() const { return !state_.empty(); }

  std::vector<Vec3f> Finish(const Mesh& mesh) {
    const size_t nv = mesh.NumVertices();
    state_.resize(nv, 0);
    first_.resize(nv, Vec3f::Zero());
    sum_.resize(nv, Vec3f::Zero());
    bool missing = false;
    for (size_t v = 0; v < nv; ++v) {
      if (state_[v] == 2) {
        const float length = sum_[v].norm();
        if (length > 0.0f) first_[v] = sum_[v] / length;
      }
      missing |= state_[v] == 0;
    }
    if (missing) {
      std::vector<Vec3f> from_faces(nv, Vec3f::Zero());
      for (const Face& f : mesh.faces) {
        const Vec3f n =
            (mesh.positions[f[1]] - mesh.positions[f[0]]).cross(mesh.positions[f[2]] - mesh.positions[f[0]]);
        for (uint32_t v : f) from_faces[v] += n;
      }
      for (size_t v = 0; v < nv; ++v) {
        if (state_[v] == 0) first_[v] = from_faces[v].normalized();
      }
    }
    return std::move(first_);
  }

 private:
  std::vector<uint8_t> state_;  // 0 no normal yet, 1 one value, 2 differing values
  std::vector<Vec3f> first_;
  std::vector<Vec3f> sum_;
};

class ObjReader {
 public:
  explicit ObjReader(const std::string& path) : path_(path) {}

  Mesh Read() {
    const std::string data = io::ReadWholeFile(path_);
    mesh_.positions.reserve(data.size() / 40);
    mesh_.faces.reserve(data.size() / 40);
    io::LineScanner lines(data);
    std::string_view line;
    while (lines.Next(&line)) {
      line_ = lines.line_number();
      line = io::Trim(line);
      if (line.empty() || line.front() == '#') continue;
      io::Tokenizer tokens(line);
      std::string_view keyword;
      tokens.Next(&keyword);
      if (keyword == "v") {
        ParseVertex(io::StripComment(tokens.Rest()));
      } else if (keyword == "vt") {
        ParseTexcoord(io::StripComment(tokens.Rest()));
      } else if (keyword == "vn") {
        ParseNormal(io::StripComment(tokens.Rest()));
      } else if (keyword == "f") {
        ParseFace(io::StripComment(tokens.Rest()));
      } else if (keyword == "mtllib") {
        ParseMtllib(tokens.Rest());
      } else if (keyword == "usemtl") {
        UseMaterial(std::string(tokens.Rest()));
      }
      // Groups, objects, smoothing groups, lines, points and free-form
      // geometry carry nothing a triangle mesh keeps.
    }
    return Finish();
  }

 private:
  ErrorLocation Where(const char* kind, size_t index) const {
    return {path_, line_, std::string(kind) + " " + std::to_string(index)};
  }

  // Parses up to `max` numbers of the statement into `values`; returns the
  // count, throwing on a malformed or non-finite one or more than `max`.
  int ParseNumbers(std::string_view rest, float* values, int max, const char* kind, size_t index) {
    io::Tokenizer tokens(rest);
    std::string_view token;
    int n = 0;
    while (tokens.Next(&token)) {
      if (n == max) throw Error(Where(kind, index), "more than " + std::to_string(max) + " numbers");
      if (!io::ParseNumber(token, &values[n])) throw Error(Where(kind, index), "malformed number " + Quote(token));
      if (!std::isfinite(values[n])) throw Error(Where(kind, index), "value " + Quote(token) + " is not finite");
      ++n;
    }
    return n;
  }

  void ParseVertex(std::string_view rest) {
    const size_t index = mesh_.positions.size();
    float v[6];
    const int n = ParseNumbers(rest, v, 6, "vertex", index);
    if (n != 3 && n != 4 && n != 6) {
      throw Error(Where("vertex", index),
                  "expected 'x y z [w]' or 'x y z r g b', found " + std::to_string(n) + " numbers");
    }
    mesh_.positions.emplace_back(v[0], v[1], v[2]);
    const bool colored = n == 6;
    if (index == 0) first_vertex_colored_ = colored;
    if (colored != first_vertex_colored_) {
      throw Error(Where("vertex", index),
                  colored ? "has a color but vertex 0 has none"
                          : "has no color but vertex 0 has one (colors need every vertex)");
    }
    if (colored) {
      Rgb8 rgb;
      for (int k = 0; k < 3; ++k) {
        const float c = v[3 + k];
        if (!(c >= 0.0f && c <= 1.0f)) throw Error(Where("vertex", index), "color component outside [0, 1]");
        rgb[k] = static_cast<uint8_t>(std::lround(c * 255.0f));
      }
      mesh_.colors.push_back(rgb);
    }
  }

  void ParseTexcoord(std::string_view rest) {
    float v[3] = {0.0f, 0.0f, 0.0f};
    const int n = ParseNumbers(rest, v, 3, "texture coordinate", uvs_.size());
    if (n < 1) throw Error(Where("texture coordinate", uvs_.size()), "expected 'u [v [w]]'");
    uvs_.emplace_back(v[0], v[1]);
  }

  void ParseNormal(std::string_view rest) {
    float v[3];
    const int n = ParseNumbers(rest, v, 3, "normal", normals_.size());
    if (n != 3) throw Error(Where("normal", normals_.size()), "expected 3 numbers, found " + std::to_string(n));
    normals_.emplace_back(v[0], v[1], v[2]);
  }

  void ParseFace(std::string_view rest) {
    const size_t index = num_polygons_++;
    const auto where = [&] { return Where("face", index); };
    corners_.clear();
    io::Tokenizer tokens(rest);
    std::string_view token;
    while (tokens.Next(&token)) {
      // v, v/vt, v//vn or v/vt/vn.
      const size_t slash1 = token.find('/');
      const std::string_view v_part = token.substr(0, slash1);
      std::string_view vt_part, vn_part;
      if (slash1 != std::string_view::npos) {
        const std::string_view after = token.substr(slash1 + 1);
        const size_t slash2 = after.find('/');
        vt_part = after.substr(0, slash2);
        if (slash2 != std::string_view::npos) {
          vn_part = after.substr(slash2 + 1);
          if (vn_part.empty())
            throw Error(Where("face", index), "corner " + Quote(token) + " has an empty normal index");
        }
      }
      Corner c;
      c.v = ResolveIndex(v_part, mesh_.positions.size(), "vertex", where);
      c.vt =
          vt_part.empty() ? -1 : static_cast<int32_t>(ResolveIndex(vt_part, uvs_.size(), "texture coordinate", where));
      c.vn = vn_part.empty() ? -1 : static_cast<int32_t>(ResolveIndex(vn_part, normals_.size(), "normal", where));
      corners_.push_back(c);
    }
    if (corners_.size() < 3) {
      throw Error(Where("face", index), "has " + std::to_string(corners_.size()) + " corners (need 3 or more)");
    }
    const bool has_uv = corners_[0].vt >= 0;
    for (const Corner& c : corners_) {
      if ((c.vt >= 0) != has_uv) {
        throw Error(Where("face", index), "mixes corners with and without texture coordinates");
      }
      if (c.vn >= 0) normal_merger_.Note(c.v, normals_[c.vn], mesh_.positions.size());
    }
    if (has_uv && !any_uv_) {
      // Faces read before the first textured one get (0, 0) wedges: they are
      // untextured (their material has no image) and need no coordinates.
      any_uv_ = true;
      mesh_.wedge_uvs.assign(3 * mesh_.faces.size(), Vec2f::Zero());
    }
    for (size_t k = 1; k + 1 < corners_.size(); ++k) {
      const Corner* tri[3] = {&corners_[0], &corners_[k], &corners_[k + 1]};
      mesh_.faces.push_back({tri[0]->v, tri[1]->v, tri[2]->v});
      mesh_.face_texture.push_back(current_texture_);
      if (any_uv_) {
        for (const Corner* c : tri) mesh_.wedge_uvs.push_back(c->vt >= 0 ? uvs_[c->vt] : Vec2f::Zero());
      }
    }
  }

  // "mtllib a.mtl b.mtl": several files separated by spaces, or one file
  // whose name contains spaces (some exporters write those unquoted).
  void ParseMtllib(std::string_view rest) {
    const fs::path folder = fs::path(path_).parent_path();
    if (rest.empty()) throw Error({path_, line_, "mtllib"}, "names no material library");
    if (rest.find_first_of(" \t") != std::string_view::npos && fs::is_regular_file(folder / std::string(rest))) {
      ReadMtl(path_, line_, std::string(rest), &materials_, &mesh_.textures);
      return;
    }
    io::Tokenizer tokens(rest);
    std::string_view name;
    while (tokens.Next(&name)) ReadMtl(path_, line_, std::string(name), &materials_, &mesh_.textures);
  }

  void UseMaterial(const std::string& name) {
    const auto it = materials_.texture_of.find(name);
    if (it != materials_.texture_of.end()) {
      current_texture_ = it->second;
      return;
    }
    current_texture_ = -1;
    if (materials_.warned.insert(name).second) {
      spdlog::warn("{}:{}: material '{}' is not defined in any material library read; its faces are untextured",
                   path_,
                   line_,
                   name);
    }
  }

  Mesh Finish() {
    if (normal_merger_.Any()) mesh_.normals = normal_merger_.Finish(mesh_);
    if (mesh_.textures.empty()) {
      mesh_.face_texture.clear();
      mesh_.face_texture.shrink_to_fit();
    }
    mesh_.Validate(path_);
    return std::move(mesh_);
  }

  const std::string& path_;
  int64_t line_ = 0;
  Mesh mesh_;
  std::vector<Vec2f> uvs_;
  std::vector<Vec3f> normals_;
  std::vector<Corner> corners_;
  size_t num_polygons_ = 0;
  bool first_vertex_colored_ = false;
  bool any_uv_ = false;
  int32_t current_texture_ = -1;
  MaterialTable materials_;
  NormalMerger normal_merger_;
};

// Per-vertex deduplication of the wedge UVs for writing: the wedges around a
// vertex usually share one value (or a few, at seams), so a short list per
// vertex finds repeats without a global hash table. Returns the distinct
// values (the vt lines) and, for each corner, its index among them.
std::vector<Vec2f> DedupeWedgeUvs(const Mesh& mesh, std::vector<uint32_t>* corner_vt) {
  std::vector<int32_t> head(mesh.NumVertices(), -1);
  std::vector<int32_t> next;
  std::vector<Vec2f> distinct;
  corner_vt->resize(mesh.wedge_uvs.size());
  for (size_t c = 0; c < mesh.wedge_uvs.size(); ++c) {
    const uint32_t v = mesh.faces[c / 3][c % 3];
    const Vec2f& uv = mesh.wedge_uvs[c];
    int32_t i = head[v];
    while (i >= 0 && distinct[i] != uv) i = next[i];
    if (i < 0) {
      i = static_cast<int32_t>(distinct.size());
      distinct.push_back(uv);
      next.push_back(head[v]);
      head[v] = i;
    }
    (*corner_vt)[c] = static_cast<uint32_t>(i);
  }
  return distinct;
}

std::string MaterialName(int32_t texture) {
  return texture < 0 ? "untextured" : "texture_" + std::to_string(texture);
}

}  // namespace

Mesh ReadObjMesh(const std::string& path) {
  return ObjReader(path).Read();
}

void WriteObjMesh(const Mesh& mesh, const std::string& path) {
  mesh.Validate(path);
  const bool textured = !mesh.textures.empty();
  const fs::path mtl_path = fs::path(path).replace_extension(".mtl");
  std::optional<AtomicOutputFile> mtl_out;
  bool any_untextured = false;
  if (textured && !mesh.face_texture.empty()) {
    for (int32_t t : mesh.face_texture) any_untextured |= t < 0;
  }
  if (textured) {
    mtl_out.emplace(mtl_path);
    io::ChunkedWriter m(mtl_out->stream());
    m.Put("# written by meshloc: one material per texture").EndLine();
    for (size_t t = 0; t < mesh.textures.size(); ++t) {
      m.Put("newmtl ").Put(MaterialName(static_cast<int32_t>(t))).EndLine();
      m.Put("Ka 1 1 1").EndLine().Put("Kd 1 1 1").EndLine().Put("map_Kd ").Put(mesh.textures[t].path).EndLine();
    }
    if (any_untextured) m.Put("newmtl untextured").EndLine().Put("Kd 0.8 0.8 0.8").EndLine();
    m.Flush();
  }

  AtomicOutputFile out(path);
  io::ChunkedWriter w(out.stream());
  w.Put("# written by meshloc").EndLine();
  if (textured) w.Put("mtllib ").Put(mtl_path.filename().string()).EndLine();
  for (size_t i = 0; i < mesh.NumVertices(); ++i) {
    const Vec3f& p = mesh.positions[i];
    w.Put("v ").Put(p.x()).Put(' ').Put(p.y()).Put(' ').Put(p.z());
    if (mesh.HasColors()) {
      for (int k = 0; k < 3; ++k) w.Put(' ').Put(static_cast<float>(mesh.colors[i][k]) / 255.0f);
    }
    w.EndLine();
  }
  std::vector<uint32_t> corner_vt;
  if (mesh.HasWedgeUvs()) {
    for (const Vec2f& uv : DedupeWedgeUvs(mesh, &corner_vt)) w.Put("vt ").Put(uv.x()).Put(' ').Put(uv.y()).EndLine();
  }
  if (mesh.HasNormals()) {
    for (const Vec3f& n : mesh.normals) w.Put("vn ").Put(n.x()).Put(' ').Put(n.y()).Put(' ').Put(n.z()).EndLine();
  }
  int32_t current = -2;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    if (textured) {
      const int32_t t = mesh.face_texture.empty() ? 0 : mesh.face_texture[f];
      if (t != current) {
        w.Put("usemtl ").Put(MaterialName(t)).EndLine();
        current = t;
      }
    }
    w.Put('f');
    for (int k = 0; k < 3; ++k) {
      w.Put(' ').PutInt(uint64_t{mesh.faces[f][k]} + 1);
      if (mesh.HasWedgeUvs() || mesh.HasNormals()) w.Put('/');
      if (mesh.HasWedgeUvs()) w.PutInt(uint64_t{corner_vt[3 * f + k]} + 1);
      if (mesh.HasNormals()) w.Put('/').PutInt(uint64_t{mesh.faces[f][k]} + 1);
    }
    w.EndLine();
  }
  w.Flush();
  // The MTL first, then the OBJ: the file make and the caches look for
  // appears last, when everything it references is in place.
  if (mtl_out) mtl_out->Commit();
  out.Commit();
}

}  // namespace meshloc::mesh
