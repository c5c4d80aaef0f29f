// The reading half of libmesh/ply_io.h (writing is in ply_write.cc).
#include "libmesh/ply_io.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <optional>
#include <string_view>

#include "libmesh/error.h"
#include "libmesh/io_internal.h"
#include "libmesh/ply_parse_internal.h"

namespace meshloc::mesh {
namespace {

using io::FileReader;
using io::IsBlank;
using io::Load;
using io::NeedsSwap;
using io::ParseNumber;
using io::Tokenizer;
using io::TrimRight;
using ply_internal::Info;
using ply_internal::PlyType;
using ply_internal::VisitPlyType;

// A header line longer than this is not a header (e.g. a binary file that
// lacks end_header); ASCII data lines may be much longer (big polygons).
constexpr size_t kMaxHeaderLineBytes = size_t{1} << 20;
constexpr size_t kMaxDataLineBytes = size_t{256} << 20;

// ---------------------------------------------------------------- header --

struct PropertyDecl {
  std::string name;
  PlyType type = PlyType::kFloat;
  bool is_list = false;
  PlyType count_type = PlyType::kUchar;
  int64_t line = 0;  // header line that declared it, for errors
};

struct ElementDecl {
  std::string name;
  uint64_t count = 0;
  std::vector<PropertyDecl> properties;
  int64_t line = 0;
};

struct Header {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<ElementDecl> elements;
  std::vector<std::string> comments;
  std::vector<std::string> textures;  // "comment TextureFile <path>"
  uint64_t header_bytes = 0;
  int64_t num_lines = 0;
};

Header ParseHeader(FileReader& in, const std::string& path) {
  Header header;
  bool has_format = false;
  int64_t line_number = 0;
  std::string_view line;
  auto fail = [&](const std::string& message) -> void { throw Error({path, line_number}, message); };
  auto next_line = [&]() -> bool {
    ++line_number;
    return in.ReadLine(&line, kMaxHeaderLineBytes, line_number);
  };
  if (!next_line() || TrimRight(line) != "ply") fail("not a PLY file (the first line is not 'ply')");
  while (true) {
    if (!next_line()) fail("file ends before 'end_header'");
    Tokenizer tokens(line);
    std::vector<std::string_view> words;
    for (std::string_view w; tokens.Next(&w);) words.push_back(w);
    if (words.empty()) continue;
    const std::string_view keyword = words[0];
    if (keyword == "comment") {
      std::string_view text = line.substr(std::min(line.size(), line.find("comment") + 8));
      header.comments.emplace_back(text);
      if (words.size() >= 3 && words[1] == "TextureFile") {
        const size_t at = line.find("TextureFile") + 11;
        header.textures.emplace_back(io::Trim(line.substr(at)));
      }
    } else if (keyword == "obj_info") {
      continue;  // free-form producer information, like a comment
    } else if (keyword == "format") {
      if (has_format) fail("second 'format' line");
      if (words.size() != 3) fail("expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
      if (words[1] == "ascii") {
        header.format = PlyFormat::kAscii;
      } else if (words[1] == "binary_little_endian") {
        header.format = PlyFormat::kBinaryLittleEndian;
      } else if (words[1] == "binary_big_endian") {
        header.format = PlyFormat::kBinaryBigEndian;
      } else {
        fail("unknown format '" + std::string(words[1]) + "'");
      }
      has_format = true;
    } else if (keyword == "element") {
      if (words.size() != 3) fail("expected 'element <name> <count>'");
      ElementDecl element{std::string(words[1]), 0, {}, line_number};
      if (words[2].empty() || words[2][0] == '+' || !ParseNumber(words[2], &element.count)) {
        fail("element count '" + std::string(words[2]) + "' is not a non-negative integer");
      }
      // Other elements are skipped, so only these two must be unique.
      if (element.name == "vertex" || element.name == "face") {
        for (const auto& e : header.elements) {
          if (e.name == element.name) fail("element '" + element.name + "' declared twice");
        }
      }
      header.elements.push_back(std::move(element));
    } else if (keyword == "property") {
      if (header.elements.empty()) fail("property before any element");
      PropertyDecl prop;
      prop.line = line_number;
      auto parse_type = [&](std::string_view name, PlyType* type) {
        if (!ply_internal::ParsePlyType(name, type)) fail("unknown property type '" + std::string(name) + "'");
      };
      if (words.size() == 5 && words[1] == "list") {
        prop.is_list = true;
        parse_type(words[2], &prop.count_type);
        parse_type(words[3], &prop.type);
        if (!Info(prop.count_type).is_integer) {
          fail("list count type '" + std::string(words[2]) + "' is not an integer");
        }
        prop.name = words[4];
      } else if (words.size() == 3 && words[1] != "list") {
        parse_type(words[1], &prop.type);
        prop.name = words[2];
      } else {
        fail("expected 'property <type> <name>' or 'property list <count type> <type> <name>'");
      }
      auto& props = header.elements.back().properties;
      for (const auto& p : props) {
        if (p.name == prop.name) fail("property '" + prop.name + "' declared twice");
      }
      props.push_back(std::move(prop));
    } else if (keyword == "end_header") {
      if (!has_format) fail("missing 'format' line");
      header.header_bytes = in.offset();
      header.num_lines = line_number;
      return header;
    } else {
      fail("unknown header keyword '" + std::string(keyword) + "' (is 'end_header' missing?)");
    }
  }
}

// ------------------------------------------------------------------ plans --

// What a property is read into.
enum class Role : uint8_t { kSkip, kPosition, kNormal, kColor, kScalar, kIndices, kTexcoord, kTexnumber };

struct PropertyPlan {
  const PropertyDecl* decl;
  Role role = Role::kSkip;
  int component = 0;  // x/y/z or r/g/b index, or the index of the NamedScalar
  size_t offset = 0;  // byte offset in a fixed-size binary record
};

enum class ElementKind { kVertex, kFace, kOther };

struct ElementPlan {
  const ElementDecl* decl;
  ElementKind kind = ElementKind::kOther;
  std::vector<PropertyPlan> properties;
  std::vector<std::string> scalar_names;  // NamedScalars in component order
  bool fixed_size = true;                 // binary records have no lists
  size_t record_bytes = 0;                // binary record size if fixed_size
  uint64_t min_record_bytes = 0;          // smallest possible record (lists empty)
  bool has_normals = false, has_colors = false, has_texcoord = false, has_texnumber = false;
};

const PropertyDecl* FindProperty(const ElementDecl& e, std::string_view name) {
  for (const auto& p : e.properties) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

ElementPlan MakePlan(const ElementDecl& element, ElementKind kind, PlyFormat format, const std::string& path) {
  ElementPlan plan{&element, kind};
  auto fail_at = [&](int64_t line, const std::string& message) -> void {
    throw Error({path, line, "element '" + element.name + "'"}, message);
  };
  // A role group (x y z, nx ny nz, red green blue) is used only when all
  // three are present; a partial group falls back to named scalars.
  auto group_present = [&](const char* a, const char* b, const char* c) {
    return FindProperty(element, a) && FindProperty(element, b) && FindProperty(element, c);
  };
  const char* kGroups[3][3] = {{"x", "y", "z"}, {"nx", "ny", "nz"}, {"red", "green", "blue"}};
  const Role kGroupRoles[3] = {Role::kPosition, Role::kNormal, Role::kColor};
  bool group_used[3] = {false, false, false};
  if (kind == ElementKind::kVertex) {
    for (const char* axis : kGroups[0]) {
      if (!FindProperty(element, axis)) fail_at(element.line, std::string("has no property '") + axis + "'");
    }
    for (int g = 0; g < 3; ++g) group_used[g] = group_present(kGroups[g][0], kGroups[g][1], kGroups[g][2]);
    plan.has_normals = group_used[1];
    plan.has_colors = group_used[2];
  }
  const PropertyDecl* indices = nullptr;
  for (const auto& prop : element.properties) {
    PropertyPlan p{&prop};
    auto require_scalar = [&] {
      if (prop.is_list) fail_at(prop.line, "property '" + prop.name + "' must be a scalar, not a list");
    };
    if (kind == ElementKind::kVertex) {
      for (int g = 0; g < 3; ++g) {
        for (int c = 0; c < 3; ++c) {
          if (prop.name != kGroups[g][c]) continue;
          require_scalar();
          if (group_used[g]) {
            p.role = kGroupRoles[g];
            p.component = c;
          }
        }
      }
    } else if (kind == ElementKind::kFace) {
      if (prop.name == "vertex_indices" || prop.name == "vertex_index") {
        if (indices != nullptr) fail_at(prop.line, "both 'vertex_indices' and 'vertex_index' are declared");
        if (!prop.is_list) fail_at(prop.line, "property '" + prop.name + "' must be a list");
        if (!Info(prop.type).is_integer) fail_at(prop.line, "property '" + prop.name + "' must list integers");
        indices = &prop;
        p.role = Role::kIndices;
      } else if (prop.name == "texcoord") {
        if (!prop.is_list) fail_at(prop.line, "property 'texcoord' must be a list");
        p.role = Role::kTexcoord;
        plan.has_texcoord = true;
      } else if (prop.name == "texnumber") {
        require_scalar();
        if (!Info(prop.type).is_integer) fail_at(prop.line, "property 'texnumber' must be an integer");
        p.role = Role::kTexnumber;
        plan.has_texnumber = true;
      }
    }
    if (kind != ElementKind::kOther && p.role == Role::kSkip && !prop.is_list) {
      p.role = Role::kScalar;
      p.component = static_cast<int>(plan.scalar_names.size());
      plan.scalar_names.push_back(prop.name);
    }
    p.offset = plan.record_bytes;
    const size_t bytes = Info(prop.is_list ? prop.count_type : prop.type).size;
    plan.record_bytes += bytes;
    if (prop.is_list) plan.fixed_size = false;
    // ASCII: every value takes at least one character and one separator.
    plan.min_record_bytes += format == PlyFormat::kAscii ? 2 : bytes;
    plan.properties.push_back(p);
  }
  if (kind == ElementKind::kFace && indices == nullptr) fail_at(element.line, "has no 'vertex_indices' list");
  return plan;
}

// ---------------------------------------------------------------- reading --

struct ReadContext {
  const std::string& path;
  FileReader& in;
  bool ascii = false;
  int64_t line = 0;  // ASCII: 1-based number of the line being parsed
  const ElementDecl* element = nullptr;
  uint64_t index = 0;  // record being parsed

  [[noreturn]] void Fail(const std::string& message) const {
    throw Error({path, ascii ? line : -1, element->name + " " + std::to_string(index)}, message);
  }
};

// Values of one ASCII line, parsed in declaration order.
class AsciiSource {
 public:
  AsciiSource(const ReadContext& ctx, std::string_view line) : ctx_(ctx), tokens_(line) {}

  int64_t Integer(PlyType type) {
    const std::string_view token = Token(type);
    int64_t v = 0;
    if (!ParseNumber(token, &v)) Bad(token, type);
    if (v < Info(type).min || v > Info(type).max) {
      ctx_.Fail("value " + std::string(token) + " is out of range for " + Info(type).name);
    }
    return v;
  }
  double Real(PlyType type) {
    if (Info(type).is_integer) return static_cast<double>(Integer(type));
    const std::string_view token = Token(type);
    if (type == PlyType::kFloat) {
      // Parsing as float (not double, then rounding) keeps every float that
      // a shortest-representation writer produced bit-exact.
      float f = 0;
      if (!ParseNumber(token, &f)) Bad(token, type);
      return f;
    }
    double d = 0;
    if (!ParseNumber(token, &d)) Bad(token, type);
    return d;
  }
  uint64_t Count(PlyType count_type, PlyType /*item_type*/) {
    const int64_t n = Integer(count_type);
    if (n < 0) ctx_.Fail("negative list count " + std::to_string(n));
    if (static_cast<uint64_t>(n) > tokens_.MaxTokensLeft()) {
      ctx_.Fail("list count " + std::to_string(n) + " exceeds the values on the line");
    }
    return static_cast<uint64_t>(n);
  }
  void Skip(PlyType type, uint64_t n) {
    for (uint64_t i = 0; i < n; ++i) Token(type);
  }
  void Finish() {
    std::string_view extra;
    if (tokens_.Next(&extra)) {
      ctx_.Fail("more values on the line than the header declares ('" + std::string(extra) + "')");
    }
  }

 private:
  std::string_view Token(PlyType type) {
    std::string_view token;
    if (!tokens_.Next(&token)) {
      ctx_.Fail(std::string("too few values on the line (expected a ") + Info(type).name + ")");
    }
    return token;
  }
  [[noreturn]] void Bad(std::string_view token, PlyType type) {
    ctx_.Fail("'" + std::string(token) + "' is not a valid " + Info(type).name);
  }
  const ReadContext& ctx_;
  Tokenizer tokens_;
};

// Values of one binary record, in the file's byte order.
template <bool kSwap>
class BinarySource {
 public:
  explicit BinarySource(const ReadContext& ctx) : ctx_(ctx) {}

  int64_t Integer(PlyType type) {
    const char* p = Take(Info(type).size);
    return VisitPlyType(type, [&]<typename T>() { return static_cast<int64_t>(Load<T, kSwap>(p)); });
  }
  double Real(PlyType type) {
    const char* p = Take(Info(type).size);
    return VisitPlyType(type, [&]<typename T>() { return static_cast<double>(Load<T, kSwap>(p)); });
  }
  uint64_t Count(PlyType count_type, PlyType item_type) {
    const int64_t n = Integer(count_type);
    if (n < 0) ctx_.Fail("negative list count " + std::to_string(n));
    if (static_cast<uint64_t>(n) > ctx_.in.remaining() / Info(item_type).size) {
      ctx_.Fail("list of " + std::to_string(n) + " values runs past the end of the file (truncated?)");
    }
    return static_cast<uint64_t>(n);
  }
  void Skip(PlyType type, uint64_t n) {
    if (!ctx_.in.Skip(n * Info(type).size)) ctx_.Fail("file is truncated");
  }
  void Finish() {}

 private:
  const char* Take(size_t n) {
    if (!ctx_.in.Ensure(n)) ctx_.Fail("file is truncated");
    const char* p = ctx_.in.data();
    ctx_.in.Advance(n);
    return p;
  }
  const ReadContext& ctx_;
};

// Color components: integers clamp to [0, 255]; floats are in [0, 1].
uint8_t ColorFromReal(double v, bool is_integer) {
  if (!is_integer) v = std::round(v * 255.0);
  if (!(v > 0)) return 0;  // also NaN
  return v >= 255 ? uint8_t{255} : static_cast<uint8_t>(v);
}

// The vertex arrays of a Mesh or a PointCloud.
struct VertexArrays {
  std::vector<Vec3f>* positions;
  std::vector<Vec3f>* normals;
  std::vector<Rgb8>* colors;
  std::vector<NamedScalar>* scalars;
};

template <typename Source>
void ReadVertexRecord(Source& src, const ReadContext& ctx, const ElementPlan& plan, const VertexArrays& out) {
  const size_t i = ctx.index;
  for (const PropertyPlan& p : plan.properties) {
    const PropertyDecl& d = *p.decl;
    if (d.is_list) {
      src.Skip(d.type, src.Count(d.count_type, d.type));
      continue;
    }
    switch (p.role) {
      case Role::kPosition:
        (*out.positions)[i][p.component] = static_cast<float>(src.Real(d.type));
        break;
      case Role::kNormal:
        (*out.normals)[i][p.component] = static_cast<float>(src.Real(d.type));
        break;
      case Role::kColor:
        (*out.colors)[i][p.component] = ColorFromReal(src.Real(d.type), Info(d.type).is_integer);
        break;
      case Role::kScalar:
        (*out.scalars)[p.component].values[i] = static_cast<float>(src.Real(d.type));
        break;
      default:
        src.Skip(d.type, 1);
    }
  }
  src.Finish();
  if (!(*out.positions)[i].allFinite()) ctx.Fail("position is not finite");
  if (plan.has_normals && !(*out.normals)[i].allFinite()) ctx.Fail("normal is not finite");
}

// Collects one polygon and appends its fan triangulation to the mesh.
class FaceBuilder {
 public:
  FaceBuilder(const ElementPlan& plan, uint64_t num_vertices, Mesh* mesh)
      : plan_(plan), num_vertices_(num_vertices), mesh_(mesh), scalars_(plan.scalar_names.size()) {}

  template <typename Source>
  void ReadRecord(Source& src, const ReadContext& ctx) {
    for (const PropertyPlan& p : plan_.properties) {
      const PropertyDecl& d = *p.decl;
      if (d.is_list) {
        const uint64_t n = src.Count(d.count_type, d.type);
        if (p.role == Role::kIndices) {
          corners_.resize(n);
          for (auto& c : corners_) c = src.Integer(d.type);
        } else if (p.role == Role::kTexcoord) {
          uvs_.resize(n);
          for (auto& t : uvs_) t = static_cast<float>(src.Real(d.type));
        } else {
          src.Skip(d.type, n);
        }
      } else if (p.role == Role::kTexnumber) {
        texnumber_ = src.Integer(d.type);
      } else if (p.role == Role::kScalar) {
        scalars_[p.component] = static_cast<float>(src.Real(d.type));
      } else {
        src.Skip(d.type, 1);
      }
    }
    src.Finish();
    Emit(ctx);
  }

 private:
  void Emit(const ReadContext& ctx) {
    const size_t n = corners_.size();
    if (n < 3) ctx.Fail("has " + std::to_string(n) + " vertex indices; a face needs at least 3");
    for (int64_t c : corners_) {
      if (c < 0) ctx.Fail("vertex index " + std::to_string(c) + " is negative");
      if (static_cast<uint64_t>(c) >= num_vertices_) {
        ctx.Fail("vertex index " + std::to_string(c) + " out of range (" + std::to_string(num_vertices_) +
                 " vertices)");
      }
    }
    if (plan_.has_texcoord && uvs_.size() != 2 * n) {
      ctx.Fail("texcoord has " + std::to_string(uvs_.size()) + " values, expected 2 per corner (" +
               std::to_string(2 * n) + ")");
    }
    if (texnumber_ < -1 || texnumber_ > std::numeric_limits<int32_t>::max()) {
      ctx.Fail("texnumber " + std::to_string(texnumber_) + " is not a texture index");
    }
    for (size_t k = 1; k + 1 < n; ++k) {
      const size_t fan[3] = {0, k, k + 1};
      Face face;
      for (int j = 0; j < 3; ++j) {
        face[j] = static_cast<uint32_t>(corners_[fan[j]]);
        if (plan_.has_texcoord) mesh_->wedge_uvs.emplace_back(uvs_[2 * fan[j]], uvs_[2 * fan[j] + 1]);
      }
      mesh_->faces.push_back(face);
      if (plan_.has_texnumber) mesh_->face_texture.push_back(static_cast<int32_t>(texnumber_));
      for (size_t s = 0; s < scalars_.size(); ++s) mesh_->face_scalars[s].values.push_back(scalars_[s]);
    }
  }

  const ElementPlan& plan_;
  const uint64_t num_vertices_;
  Mesh* mesh_;
  std::vector<int64_t> corners_;
  std::vector<float> uvs_;
  int64_t texnumber_ = 0;
  std::vector<float> scalars_;
};

template <typename Source>
void SkipRecord(Source& src, const ElementPlan& plan) {
  for (const PropertyPlan& p : plan.properties) {
    const PropertyDecl& d = *p.decl;
    src.Skip(d.type, d.is_list ? src.Count(d.count_type, d.type) : 1);
  }
  src.Finish();
}

void ReadAsciiElement(ReadContext& ctx, const ElementPlan& plan, const VertexArrays& vertices, FaceBuilder* faces) {
  // An element without properties has empty records, which writers do not
  // emit as lines; blank lines are skipped anyway.
  if (plan.properties.empty()) return;
  std::string_view line;
  for (ctx.index = 0; ctx.index < ctx.element->count; ++ctx.index) {
    do {
      ++ctx.line;
      if (!ctx.in.ReadLine(&line, kMaxDataLineBytes, ctx.line)) {
        ctx.Fail("file ends before this record (the header declares " + std::to_string(ctx.element->count) + ")");
      }
    } while (IsBlank(line));
    AsciiSource src(ctx, line);
    if (plan.kind == ElementKind::kVertex) {
      ReadVertexRecord(src, ctx, plan, vertices);
    } else if (faces != nullptr) {
      faces->ReadRecord(src, ctx);
    } else {
      SkipRecord(src, plan);
    }
  }
}

template <typename T>
uint8_t ColorFrom(T v) {
  return ColorFromReal(static_cast<double>(v), std::is_integral_v<T>);
}

// Fixed-size binary vertex records: each property is copied as a strided
// column over a buffer of records, so the loop per (type, role) is tight.
template <bool kSwap>
void ReadVertexColumns(ReadContext& ctx, const ElementPlan& plan, const VertexArrays& out) {
  const size_t stride = plan.record_bytes;
  const uint64_t count = ctx.element->count;
  // Sub-blocks of ~64 KB keep the record bytes and the output columns in L2
  // across the per-property passes (the reader still reads 8 MB at a time).
  const size_t per_chunk = std::max<size_t>(1, (size_t{64} << 10) / stride);
  for (uint64_t done = 0; done < count;) {
    const size_t n = static_cast<size_t>(std::min<uint64_t>(per_chunk, count - done));
    if (!ctx.in.Ensure(n * stride)) {
      ctx.index = done + ctx.in.available() / stride;
      ctx.Fail("file is truncated");
    }
    const char* base = ctx.in.data();
    for (const PropertyPlan& p : plan.properties) {
      const char* src = base + p.offset;
      const int c = p.component;
      auto column = [&](auto&& store) {
        VisitPlyType(p.decl->type, [&]<typename T>() {
          for (size_t i = 0; i < n; ++i) store(done + i, Load<T, kSwap>(src + i * stride));
        });
      };
      switch (p.role) {
        case Role::kPosition:
          column([&](size_t i, auto v) { (*out.positions)[i][c] = static_cast<float>(v); });
          break;
        case Role::kNormal:
          column([&](size_t i, auto v) { (*out.normals)[i][c] = static_cast<float>(v); });
          break;
        case Role::kColor:
          column([&](size_t i, auto v) { (*out.colors)[i][c] = ColorFrom(v); });
          break;
        case Role::kScalar: {
          float* values = (*out.scalars)[c].values.data();
          column([&](size_t i, auto v) { values[i] = static_cast<float>(v); });
          break;
        }
        default:
          break;
      }
    }
    ctx.in.Advance(n * stride);
    done += n;
  }
}

// The common face layout `property list uchar int|uint vertex_indices` and
// nothing else: triangles are copied straight from the buffer. Any other
// record (a polygon, a bad index, the end of the file) goes through the
// general parser, which triangulates it or reports the error.
template <bool kSwap, typename Index>
void ReadTriangles(ReadContext& ctx, FaceBuilder& builder, uint64_t num_vertices, Mesh* mesh) {
  constexpr size_t kRecord = 1 + 3 * sizeof(Index);
  // Indices are compared as uint32: a negative int becomes >= 2^31.
  const uint64_t max_index = std::is_signed_v<Index> ? uint64_t{1} << 31 : uint64_t{1} << 32;
  const uint32_t limit = static_cast<uint32_t>(std::min(num_vertices, max_index));
  BinarySource<kSwap> src(ctx);
  const uint64_t count = ctx.element->count;
  uint64_t i = 0;
  while (i < count) {
    if (ctx.in.Ensure(kRecord)) {
      const char* p = ctx.in.data();
      const char* const start = p;
      const char* const end = p + ctx.in.available();
      while (i < count && static_cast<size_t>(end - p) >= kRecord && static_cast<uint8_t>(p[0]) == 3) {
        const Face f = {std::bit_cast<uint32_t>(Load<Index, kSwap>(p + 1)),
                        std::bit_cast<uint32_t>(Load<Index, kSwap>(p + 1 + sizeof(Index))),
                        std::bit_cast<uint32_t>(Load<Index, kSwap>(p + 1 + 2 * sizeof(Index)))};
        if (std::max({f[0], f[1], f[2]}) >= limit) break;
        mesh->faces.push_back(f);
        p += kRecord;
        ++i;
      }
      ctx.in.Advance(static_cast<size_t>(p - start));
      if (p != start) continue;
    }
    if (i == count) break;
    ctx.index = i++;
    builder.ReadRecord(src, ctx);
  }
}

template <bool kSwap>
void ReadBinaryElement(
    ReadContext& ctx, const ElementPlan& plan, const VertexArrays& vertices, FaceBuilder* faces, Mesh* mesh) {
  BinarySource<kSwap> src(ctx);
  const uint64_t count = ctx.element->count;
  if (plan.properties.empty()) return;  // records of zero bytes
  if (plan.kind == ElementKind::kVertex && plan.fixed_size) {
    ReadVertexColumns<kSwap>(ctx, plan, vertices);
    return;
  }
  if (faces != nullptr && plan.properties.size() == 1 && plan.properties[0].decl->count_type == PlyType::kUchar) {
    const PlyType index_type = plan.properties[0].decl->type;
    if (index_type == PlyType::kInt) {
      return ReadTriangles<kSwap, int32_t>(ctx, *faces, vertices.positions->size(), mesh);
    }
    if (index_type == PlyType::kUint) {
      return ReadTriangles<kSwap, uint32_t>(ctx, *faces, vertices.positions->size(), mesh);
    }
  }
  if (plan.kind == ElementKind::kOther && plan.fixed_size) {
    // Sizes were checked against the file size, so this cannot overflow.
    if (!ctx.in.Skip(count * plan.record_bytes)) {
      ctx.index = ctx.in.remaining() / std::max<size_t>(1, plan.record_bytes);
      ctx.Fail("file is truncated");
    }
    return;
  }
  for (ctx.index = 0; ctx.index < count; ++ctx.index) {
    if (plan.kind == ElementKind::kVertex) {
      ReadVertexRecord(src, ctx, plan, vertices);
    } else if (faces != nullptr) {
      faces->ReadRecord(src, ctx);
    } else {
      SkipRecord(src, plan);
    }
  }
}

// Reserves room for n elements and asks Linux to back the (untouched) array
// with transparent huge pages. Filling a 1 GB mesh otherwise spends about as
// long in 4 KB page faults as in parsing (measured: 36% of the time of a
// 1 GB binary read). Advisory only: an error from madvise changes nothing.
template <typename T>
void ReserveHuge(std::vector<T>* v, size_t n) {
  v->reserve(n);
  constexpr size_t kMinBytes = size_t{4} << 20;
  const size_t bytes = v->capacity() * sizeof(T);
  if (bytes < kMinBytes) return;
  const uintptr_t page = static_cast<uintptr_t>(::sysconf(_SC_PAGESIZE));
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(v->data()) + page - 1) & ~(page - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(v->data()) + bytes) & ~(page - 1);
  if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
}

// Reads the vertex element into `vertices` and, when `mesh` is given, the
// face element into mesh->faces and the face attributes.
void ReadPly(const std::string& path, const VertexArrays& vertices, Mesh* mesh) {
  FileReader in(path);
  const Header header = ParseHeader(in, path);
  std::vector<ElementPlan> plans;
  const ElementDecl* vertex = nullptr;
  for (const auto& e : header.elements) {
    ElementKind kind = ElementKind::kOther;
    if (e.name == "vertex") kind = ElementKind::kVertex;
    if (e.name == "face" && mesh != nullptr) kind = ElementKind::kFace;
    if (kind == ElementKind::kVertex) vertex = &e;
    plans.push_back(MakePlan(e, kind, header.format, path));
  }
  if (vertex == nullptr) throw Error({path, header.num_lines}, "no 'vertex' element in the header");
  if (vertex->count > std::numeric_limits<uint32_t>::max()) {
    throw Error({path, vertex->line, "element 'vertex'"}, "more than 2^32-1 vertices cannot be indexed");
  }
  // Check the declared counts against the bytes that follow the header before
  // allocating anything, so an absurd count fails instead of allocating TBs.
  const bool ascii = header.format == PlyFormat::kAscii;
  uint64_t budget = in.file_size() - header.header_bytes + (ascii ? 1 : 0);
  bool exact = !ascii;  // binary with fixed-size records so far: offsets are exact
  for (const auto& plan : plans) {
    const uint64_t min_bytes = plan.min_record_bytes;
    exact = exact && plan.fixed_size;
    if (min_bytes > 0 && plan.decl->count > budget / min_bytes) {
      if (exact) {
        throw Error({path, -1, plan.decl->name + " " + std::to_string(budget / min_bytes)},
                    "file is truncated: the data ends inside this record (the header declares " +
                        std::to_string(plan.decl->count) + " records of " + std::to_string(min_bytes) + " bytes)");
      }
      throw Error({path, plan.decl->line, "element '" + plan.decl->name + "'"},
                  "declares " + std::to_string(plan.decl->count) + " records of at least " + std::to_string(min_bytes) +
                      " bytes, but only " + std::to_string(in.file_size() - header.header_bytes) +
                      " bytes follow the header");
    }
    budget -= plan.decl->count * min_bytes;
  }

  const size_t nv = static_cast<size_t>(vertex->count);
  std::optional<FaceBuilder> faces;
  for (const auto& plan : plans) {
    if (plan.kind == ElementKind::kVertex) {
      ReserveHuge(vertices.positions, nv);
      vertices.positions->resize(nv);
      if (plan.has_normals) {
        ReserveHuge(vertices.normals, nv);
        vertices.normals->resize(nv);
      }
      if (plan.has_colors) {
        ReserveHuge(vertices.colors, nv);
        vertices.colors->resize(nv);
      }
      for (const auto& name : plan.scalar_names) {
        vertices.scalars->push_back({name, {}});
        ReserveHuge(&vertices.scalars->back().values, nv);
        vertices.scalars->back().values.resize(nv);
      }
    } else if (plan.kind == ElementKind::kFace) {
      // Reserve what the file can hold at most; polygons grow it further.
      const uint64_t triangle_bytes = ascii ? 8 : plan.min_record_bytes + 3 * Info(plan.properties[0].decl->type).size;
      const size_t reserve = static_cast<size_t>(std::min<uint64_t>(plan.decl->count, in.remaining() / triangle_bytes));
      ReserveHuge(&mesh->faces, reserve);
      if (plan.has_texcoord) ReserveHuge(&mesh->wedge_uvs, 3 * reserve);
      if (plan.has_texnumber) ReserveHuge(&mesh->face_texture, reserve);
      for (const auto& name : plan.scalar_names) mesh->face_scalars.push_back({name, {}});
      for (auto& s : mesh->face_scalars) ReserveHuge(&s.values, reserve);
      faces.emplace(plan, vertex->count, mesh);
    }
  }

  ReadContext ctx{path, in, ascii};
  ctx.line = header.num_lines;
  for (const auto& plan : plans) {
    ctx.element = plan.decl;
    FaceBuilder* face_builder = plan.kind == ElementKind::kFace ? &*faces : nullptr;
    if (ascii) {
      ReadAsciiElement(ctx, plan, vertices, face_builder);
    } else if (header.format == PlyFormat::kBinaryLittleEndian) {
      ReadBinaryElement<NeedsSwap(std::endian::little)>(ctx, plan, vertices, face_builder, mesh);
    } else {
      ReadBinaryElement<NeedsSwap(std::endian::big)>(ctx, plan, vertices, face_builder, mesh);
    }
  }
  if (mesh != nullptr) {
    for (const auto& t : header.textures) mesh->textures.push_back({t});
  }
}

}  // namespace

std::string PlyFormatToString(PlyFormat format) {
  switch (format) {
    case PlyFormat::kAscii:
      return "ascii";
    case PlyFormat::kBinaryLittleEndian:
      return "binary_little_endian";
    case PlyFormat::kBinaryBigEndian:
      break;
  }
  return "binary_big_endian";
}

PlyFormat PlyFormatFromString(const std::string& name) {
  for (PlyFormat f : {PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian, PlyFormat::kBinaryBigEndian}) {
    if (PlyFormatToString(f) == name) return f;
  }
  throw Error({}, "unknown PLY format '" + name + "' (expected ascii, binary_little_endian or binary_big_endian)");
}

PlyHeader ReadPlyHeader(const std::string& path) {
  FileReader in(path);
  const Header h = ParseHeader(in, path);
  PlyHeader out;
  out.format = h.format;
  out.comments = h.comments;
  out.header_bytes = static_cast<size_t>(h.header_bytes);
  for (const auto& e : h.elements) {
    PlyElement element{e.name, e.count, {}};
    for (const auto& p : e.properties) {
      element.properties.push_back({p.name, Info(p.type).name, p.is_list, p.is_list ? Info(p.count_type).name : ""});
    }
    out.elements.push_back(std::move(element));
  }
  return out;
}

Mesh ReadPlyMesh(const std::string& path) {
  Mesh mesh;
  ReadPly(path, {&mesh.positions, &mesh.normals, &mesh.colors, &mesh.vertex_scalars}, &mesh);
  mesh.Validate(path);
  return mesh;
}

PointCloud ReadPlyPointCloud(const std::string& path) {
  PointCloud cloud;
  ReadPly(path, {&cloud.positions, &cloud.normals, &cloud.colors, &cloud.scalars}, nullptr);
  cloud.Validate(path);
  return cloud;
}

}  // namespace meshloc::mesh
