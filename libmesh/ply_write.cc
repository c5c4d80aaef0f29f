// The writing half of libmesh/ply_io.h: PLY files in the layout described
// there, built record by record in a large buffer and handed to the
// AtomicOutputFile's stream in multi-MB writes.
#include <algorithm>
#include <bit>
#include <initializer_list>
#include <limits>
#include <vector>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/io_internal.h"
#include "libmesh/ply_io.h"

namespace meshloc::mesh {
namespace {

using io::ChunkedWriter;
using io::Store;

// Room for one ASCII value and its separator.
constexpr size_t kMaxAsciiValue = io::kMaxNumberChars + 1;

// Writes values in one of the three encodings; Put* return the new end.
class RecordWriter {
 public:
  explicit RecordWriter(PlyFormat format)
      : ascii_(format == PlyFormat::kAscii),
        swap_(!ascii_ &&
              io::NeedsSwap(format == PlyFormat::kBinaryLittleEndian ? std::endian::little : std::endian::big)) {}
  bool ascii() const { return ascii_; }

  template <typename T>
  char* Put(char* p, T v) const {
    if (!ascii_) {
      Store(v, swap_, p);
      return p + sizeof(T);
    }
    // Shortest round-trip representation: reading it back gives the same float.
    p = io::ToChars(p, v);
    *p = ' ';
    return p + 1;
  }
  char* EndRecord(char* p) const {
    if (!ascii_) return p;
    p[-1] = '\n';  // replaces the last separator
    return p;
  }

 private:
  bool ascii_;
  bool swap_;
};

void CheckPropertyName(const std::string& name,
                       std::initializer_list<const char*> reserved,
                       const std::string& kind,
                       const std::string& path) {
  const ErrorLocation where{path, -1, kind + " '" + name + "'"};
  if (name.empty()) throw Error(where, "empty property name");
  for (char ch : name) {
    if (static_cast<unsigned char>(ch) <= ' ') throw Error(where, "property name contains whitespace");
  }
  for (const char* r : reserved) {
    if (name == r) throw Error(where, "name is reserved for a PLY property with another meaning");
  }
}

void CheckScalarNames(const std::vector<NamedScalar>& scalars,
                      std::initializer_list<const char*> reserved,
                      const std::string& kind,
                      const std::string& path) {
  for (size_t i = 0; i < scalars.size(); ++i) {
    CheckPropertyName(scalars[i].name, reserved, kind, path);
    for (size_t j = 0; j < i; ++j) {
      if (scalars[j].name == scalars[i].name) {
        throw Error({path, -1, kind + " '" + scalars[i].name + "'"}, "duplicate name");
      }
    }
  }
}

constexpr std::initializer_list<const char*> kReservedVertexNames = {
    "x", "y", "z", "nx", "ny", "nz", "red", "green", "blue"};

// The vertex arrays of a Mesh or a PointCloud, for writing.
struct VertexColumns {
  const std::vector<Vec3f>& positions;
  const std::vector<Vec3f>& normals;
  const std::vector<Rgb8>& colors;
  const std::vector<NamedScalar>& scalars;
};

// Validates the options and the vertex scalar names, and returns the header
// up to and including the vertex element.
std::string VertexHeader(const VertexColumns& v,
                         const PlyWriteOptions& options,
                         const std::vector<TextureRef>& textures,
                         const std::string& path) {
  options.Check();
  CheckScalarNames(v.scalars, kReservedVertexNames, "vertex scalar", path);
  std::string h = "ply\nformat " + PlyFormatToString(options.format) + " 1.0\n";
  for (const auto& c : options.comments) h += "comment " + c + "\n";
  for (const auto& t : textures) h += "comment TextureFile " + t.path + "\n";
  h += "element vertex " + std::to_string(v.positions.size()) + "\n";
  h += "property float x\nproperty float y\nproperty float z\n";
  if (!v.normals.empty()) h += "property float nx\nproperty float ny\nproperty float nz\n";
  if (!v.colors.empty()) h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const auto& s : v.scalars) h += "property float " + s.name + "\n";
  return h;
}

void WriteVertices(const VertexColumns& v, const RecordWriter& w, ChunkedWriter* out) {
  const size_t max_record = (3 + 3 + 3 + v.scalars.size()) * kMaxAsciiValue;
  const bool normals = !v.normals.empty();
  const bool colors = !v.colors.empty();
  for (size_t i = 0; i < v.positions.size(); ++i) {
    char* p = out->Reserve(max_record);
    for (int c = 0; c < 3; ++c) p = w.Put(p, v.positions[i][c]);
    if (normals) {
      for (int c = 0; c < 3; ++c) p = w.Put(p, v.normals[i][c]);
    }
    if (colors) {
      for (int c = 0; c < 3; ++c) p = w.Put(p, v.colors[i][c]);
    }
    for (const auto& s : v.scalars) p = w.Put(p, s.values[i]);
    out->Commit(w.EndRecord(p));
  }
}

}  // namespace

void PlyWriteOptions::Check() const {
  for (size_t i = 0; i < comments.size(); ++i) {
    if (comments[i].find_first_of("\r\n") != std::string::npos) {
      throw Error({}, "PlyWriteOptions.comments[" + std::to_string(i) + "] contains a line break");
    }
  }
}

void WritePlyMesh(const Mesh& mesh, const std::string& path, const PlyWriteOptions& options) {
  const VertexColumns v{mesh.positions, mesh.normals, mesh.colors, mesh.vertex_scalars};
  std::string header = VertexHeader(v, options, mesh.textures, path);
  CheckScalarNames(mesh.face_scalars, {"vertex_indices", "vertex_index", "texcoord", "texnumber"}, "face scalar", path);
  for (const auto& t : mesh.textures) {
    const ErrorLocation where{path, -1, "texture '" + t.path + "'"};
    if (t.path.empty() || t.path.find_first_of("\r\n") != std::string::npos || t.path.front() == ' ' ||
        t.path.back() == ' ' || t.path.front() == '\t' || t.path.back() == '\t') {
      throw Error(where, "texture path cannot be stored in a PLY comment (empty, line break or edge whitespace)");
    }
  }
  mesh.Validate(path);

  // `list uchar int` is what PoissonRecon, MeshLab and COLMAP write and every
  // reader accepts; meshes beyond int's range fall back to uint.
  const bool int_indices = mesh.NumVertices() <= static_cast<size_t>(std::numeric_limits<int32_t>::max());
  header += "element face " + std::to_string(mesh.NumFaces()) + "\n";
  header += int_indices ? "property list uchar int vertex_indices\n" : "property list uchar uint vertex_indices\n";
  if (mesh.HasWedgeUvs()) header += "property list uchar float texcoord\n";
  if (!mesh.face_texture.empty()) header += "property int texnumber\n";
  for (const auto& s : mesh.face_scalars) header += "property float " + s.name + "\n";
  header += "end_header\n";

  AtomicOutputFile file(path);
  ChunkedWriter out(file.stream());
  out.Put(header);
  const RecordWriter w(options.format);
  WriteVertices(v, w, &out);
  const size_t max_record = (4 + 7 + 1 + mesh.face_scalars.size()) * kMaxAsciiValue;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    char* p = out.Reserve(max_record);
    p = w.Put(p, uint8_t{3});
    for (uint32_t index : mesh.faces[f]) p = w.Put(p, index);
    if (mesh.HasWedgeUvs()) {
      p = w.Put(p, uint8_t{6});
      for (int k = 0; k < 3; ++k) {
        p = w.Put(p, mesh.wedge_uvs[3 * f + k].x());
        p = w.Put(p, mesh.wedge_uvs[3 * f + k].y());
      }
    }
    if (!mesh.face_texture.empty()) p = w.Put(p, mesh.face_texture[f]);
    for (const auto& s : mesh.face_scalars) p = w.Put(p, s.values[f]);
    out.Commit(w.EndRecord(p));
  }
  out.Flush();
  file.Commit();
}

void WritePlyPointCloud(const PointCloud& cloud, const std::string& path, const PlyWriteOptions& options) {
  const VertexColumns v{cloud.positions, cloud.normals, cloud.colors, cloud.scalars};
  const std::string header = VertexHeader(v, options, {}, path) + "end_header\n";
  cloud.Validate(path);
  AtomicOutputFile file(path);
  ChunkedWriter out(file.stream());
  out.Put(header);
  WriteVertices(v, RecordWriter(options.format), &out);
  out.Flush();
  file.Commit();
}

}  // namespace meshloc::mesh
