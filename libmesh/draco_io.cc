#include "libmesh/draco_io.h"

#include <draco/compression/decode.h>
#include <draco/compression/expert_encode.h>
#include <draco/mesh/mesh.h>
#include <draco/metadata/geometry_metadata.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string_view>
#include <unordered_map>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/io_internal.h"

namespace meshloc::mesh {
namespace {

using draco::AttributeValueIndex;
using draco::GeometryAttribute;
using draco::PointIndex;

// Names of our bookkeeping attributes and metadata entries (see draco_io.h).
constexpr const char* kNameEntry = "name";
constexpr const char* kVertexIndexName = "meshloc_vertex_index";
constexpr const char* kFaceTextureName = "meshloc_face_texture";
constexpr const char* kNumTexturesEntry = "meshloc_num_textures";
constexpr const char* kTextureEntryPrefix = "meshloc_texture_";

void CheckBits(int bits, const char* field) {
  if (bits < 0 || bits > 30) {
    throw Error({"", -1, std::string("DracoOptions.") + field},
                "is " + std::to_string(bits) + "; use 0 (lossless) or 1..30 bits");
  }
}

// ------------------------------------------------------------- encode ----

template <typename T>
int AddAttribute(draco::PointCloud* pc,
                 GeometryAttribute::Type type,
                 int components,
                 draco::DataType data_type,
                 bool normalized,
                 const T* values,
                 size_t num_values,
                 const std::vector<uint32_t>* point_to_value,
                 const std::string& name = {}) {
  GeometryAttribute ga;
  ga.Init(type, nullptr, static_cast<uint8_t>(components), data_type, normalized, sizeof(T) * components, 0);
  const int id = pc->AddAttribute(ga, point_to_value == nullptr, static_cast<uint32_t>(num_values));
  draco::PointAttribute* att = pc->attribute(id);
  if (num_values > 0) att->buffer()->Write(0, values, sizeof(T) * components * num_values);
  if (point_to_value != nullptr) {
    att->SetExplicitMapping(pc->num_points());
    for (uint32_t p = 0; p < point_to_value->size(); ++p) {
      att->SetPointMapEntry(PointIndex(p), AttributeValueIndex((*point_to_value)[p]));
    }
  }
  if (!name.empty()) {
    auto metadata = std::make_unique<draco::AttributeMetadata>();
    metadata->AddEntryString(kNameEntry, name);
    pc->AddAttributeMetadata(id, std::move(metadata));
  }
  return id;
}

// Attribute ids of a cloud/mesh under construction, to set quantization.
struct AttributeIds {
  int position = -1;
  int normal = -1;
  int texcoord = -1;
  std::vector<int> float_scalars;
};

void AddPerVertexAttributes(const std::vector<Vec3f>& positions,
                            const std::vector<Vec3f>& normals,
                            const std::vector<Rgb8>& colors,
                            const std::vector<NamedScalar>& scalars,
                            const std::vector<uint32_t>* point_to_vertex,
                            draco::PointCloud* pc,
                            AttributeIds* ids) {
  const size_t n = positions.size();
  ids->position = AddAttribute(
      pc, GeometryAttribute::POSITION, 3, draco::DT_FLOAT32, false, positions.data()->data(), n, point_to_vertex);
  if (!normals.empty()) {
    ids->normal = AddAttribute(
        pc, GeometryAttribute::NORMAL, 3, draco::DT_FLOAT32, false, normals.data()->data(), n, point_to_vertex);
  }
  if (!colors.empty()) {
    AddAttribute(pc, GeometryAttribute::COLOR, 3, draco::DT_UINT8, true, colors.data()->data(), n, point_to_vertex);
  }
  for (const NamedScalar& s : scalars) {
    ids->float_scalars.push_back(AddAttribute(
        pc, GeometryAttribute::GENERIC, 1, draco::DT_FLOAT32, false, s.values.data(), n, point_to_vertex, s.name));
  }
}

bool IsLossless(const DracoOptions& o) {
  return o.position_quantization_bits == 0 && o.normal_quantization_bits == 0 && o.texcoord_quantization_bits == 0 &&
         o.scalar_quantization_bits == 0;
}

void Configure(const AttributeIds& ids, const DracoOptions& options, draco::ExpertEncoder* encoder) {
  const int speed = 10 - options.compression_level;
  encoder->SetSpeedOptions(speed, speed);
  const auto quantize = [&](int id, int bits) {
    if (id >= 0 && bits > 0) encoder->SetAttributeQuantization(id, bits);
  };
  quantize(ids.position, options.position_quantization_bits);
  quantize(ids.normal, options.normal_quantization_bits);
  quantize(ids.texcoord, options.texcoord_quantization_bits);
  for (int id : ids.float_scalars) quantize(id, options.scalar_quantization_bits);
}

void WriteBuffer(const draco::EncoderBuffer& buffer, const std::string& path) {
  AtomicOutputFile out(path);
  out.stream().write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  out.Commit();
}

// Draco points for a mesh with wedge UVs: one point per distinct (vertex,
// uv, face texture) combination. Points 0..nv-1 are the vertices themselves
// (with the values of their first corner), seam copies follow, so sequential
// decoding sees the vertices in their original order.
struct WedgePoints {
  std::vector<uint32_t> point_to_vertex;
  std::vector<Vec2f> uv;
  std::vector<int32_t> texture;
  std::vector<uint32_t> corner_to_point;
};

WedgePoints MakeWedgePoints(const Mesh& mesh) {
  const size_t nv = mesh.NumVertices();
  WedgePoints w;
  w.point_to_vertex.resize(nv);
  for (uint32_t v = 0; v < nv; ++v) w.point_to_vertex[v] = v;
  w.uv.assign(nv, Vec2f::Zero());
  w.texture.assign(nv, -1);
  std::vector<int32_t> next(nv, -1);  // next point of the same vertex
  std::vector<uint8_t> used(nv, 0);
  w.corner_to_point.resize(3 * mesh.NumFaces());
  for (size_t c = 0; c < w.corner_to_point.size(); ++c) {
    const uint32_t v = mesh.faces[c / 3][c % 3];
    const Vec2f& uv = mesh.wedge_uvs[c];
    const int32_t tex = mesh.face_texture.empty() ? (mesh.textures.empty() ? -1 : 0) : mesh.face_texture[c / 3];
    if (!used[v]) {
      used[v] = 1;
      w.uv[v] = uv;
      w.texture[v] = tex;
      w.corner_to_point[c] = v;
      continue;
    }
    int32_t p = static_cast<int32_t>(v);
    int32_t last = p;
    while (p >= 0 && !(w.uv[p] == uv && w.texture[p] == tex)) {
      last = p;
      p = next[p];
    }
    if (p < 0) {
      p = static_cast<int32_t>(w.point_to_vertex.size());
      w.point_to_vertex.push_back(v);
      w.uv.push_back(uv);
      w.texture.push_back(tex);
      next.push_back(-1);
      next[last] = p;
    }
    w.corner_to_point[c] = static_cast<uint32_t>(p);
  }
  return w;
}

// ------------------------------------------------------------- decode ----

std::string ReadDracoFile(const std::string& path) {
  std::string data = io::ReadWholeFile(path);
  if (data.empty()) throw Error({path}, "file is empty (not a Draco file)");
  return data;
}

std::string AttributeName(const draco::PointCloud& pc, int att_id) {
  const draco::AttributeMetadata* metadata = pc.GetAttributeMetadataByAttributeId(att_id);
  std::string name;
  if (metadata != nullptr) metadata->GetEntryString(kNameEntry, &name);
  return name;
}

// Reads attribute `att` for `point` as `n` floats; throws if it cannot.
void GetFloats(
    const draco::PointAttribute& att, PointIndex point, int n, float* out, const std::string& path, const char* what) {
  if (att.num_components() < n || !att.ConvertValue<float>(att.mapped_index(point), static_cast<int8_t>(n), out)) {
    throw Error({path, -1, std::string(what) + " of point " + std::to_string(point.value())},
                "cannot be read as " + std::to_string(n) + " numbers");
  }
}

// The per-point attributes of a decoded geometry, in meshloc's terms.
struct DecodedAttributes {
  const draco::PointAttribute* position = nullptr;
  const draco::PointAttribute* normal = nullptr;
  const draco::PointAttribute* color = nullptr;
  const draco::PointAttribute* texcoord = nullptr;
  const draco::PointAttribute* vertex_index = nullptr;
  const draco::PointAttribute* face_texture = nullptr;
  std::vector<std::pair<std::string, const draco::PointAttribute*>> scalars;
};

DecodedAttributes FindAttributes(const draco::PointCloud& pc, const std::string& path) {
  DecodedAttributes a;
  a.position = pc.GetNamedAttribute(GeometryAttribute::POSITION);
  if (a.position == nullptr) throw Error({path}, "Draco data has no position attribute");
  if (a.position->num_components() < 3) {
    throw Error({path, -1, "position attribute"},
                "has " + std::to_string(a.position->num_components()) + " components, need 3");
  }
  a.normal = pc.GetNamedAttribute(GeometryAttribute::NORMAL);
  a.color = pc.GetNamedAttribute(GeometryAttribute::COLOR);
  a.texcoord = pc.GetNamedAttribute(GeometryAttribute::TEX_COORD);
  if (a.color != nullptr && a.color->num_components() < 3) {
    throw Error({path, -1, "color attribute"}, "has fewer than 3 components");
  }
  for (int id = 0; id < pc.num_attributes(); ++id) {
    const draco::PointAttribute* att = pc.attribute(id);
    if (att->attribute_type() != GeometryAttribute::GENERIC) continue;
    std::string name = AttributeName(pc, id);
    if (name == kVertexIndexName) {
      a.vertex_index = att;
    } else if (name == kFaceTextureName) {
      a.face_texture = att;
    } else if (att->num_components() == 1) {
      a.scalars.emplace_back(name.empty() ? "generic_" + std::to_string(id) : name, att);
    } else {
      spdlog::warn("{}: skipping generic attribute {} ('{}') with {} components (only scalars are kept)",
                   path,
                   id,
                   name,
                   att->num_components());
    }
  }
  return a;
}

// Reads the per-vertex values of `points` (one representative point per
// output element) into positions, normals, colors and scalars.
void ReadPerVertex(const DecodedAttributes& a,
                   const std::vector<PointIndex>& points,
                   const std::string& path,
                   std::vector<Vec3f>* positions,
                   std::vector<Vec3f>* normals,
                   std::vector<Rgb8>* colors,
                   std::vector<NamedScalar>* scalars) {
  const size_t n = points.size();
  positions->resize(n);
  for (size_t i = 0; i < n; ++i) GetFloats(*a.position, points[i], 3, (*positions)[i].data(), path, "position");
  if (a.normal != nullptr) {
    normals->resize(n);
    for (size_t i = 0; i < n; ++i) GetFloats(*a.normal, points[i], 3, (*normals)[i].data(), path, "normal");
  }
  if (a.color != nullptr) {
    colors->resize(n);
    const bool bytes = a.color->data_type() == draco::DT_UINT8;
    for (size_t i = 0; i < n; ++i) {
      float c[3];
      if (bytes) {
        const uint8_t* p = a.color->GetAddressOfMappedIndex(points[i]);
        for (int k = 0; k < 3; ++k) (*colors)[i][k] = p[k];
        continue;
      }
      if (a.color->data_type() != draco::DT_FLOAT32 && a.color->data_type() != draco::DT_FLOAT64) {
        throw Error({path, -1, "color attribute"}, "unsupported data type (need uint8 or float in [0, 1])");
      }
      GetFloats(*a.color, points[i], 3, c, path, "color");
      for (int k = 0; k < 3; ++k) {
        (*colors)[i][k] = static_cast<uint8_t>(std::lround(std::clamp(c[k], 0.0f, 1.0f) * 255.0f));
      }
    }
  }
  for (const auto& [name, att] : a.scalars) {
    NamedScalar s{name, std::vector<float>(n)};
    for (size_t i = 0; i < n; ++i) GetFloats(*att, points[i], 1, &s.values[i], path, name.c_str());
    scalars->push_back(std::move(s));
  }
}

// Groups Draco points into mesh vertices (see draco_io.h): by our vertex
// index attribute when present, else by the tuple of value indices of every
// per-vertex attribute. Returns the vertex of each point and fills
// `representatives` with one point per vertex.
std::vector<uint32_t> GroupPoints(const draco::PointCloud& pc,
                                  const DecodedAttributes& a,
                                  const std::string& path,
                                  std::vector<PointIndex>* representatives) {
  const uint32_t np = pc.num_points();
  std::vector<uint32_t> vertex_of(np);
  representatives->clear();
  if (a.vertex_index != nullptr) {
    std::vector<uint32_t> ids(np);
    for (uint32_t p = 0; p < np; ++p) {
      if (!a.vertex_index->ConvertValue<uint32_t>(a.vertex_index->mapped_index(PointIndex(p)), 1, &ids[p])) {
        throw Error({path, -1, std::string(kVertexIndexName) + " of point " + std::to_string(p)}, "cannot be read");
      }
    }
    std::vector<uint32_t> sorted = ids;
    std::sort(sorted.begin(), sorted.end());
    sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
    representatives->assign(sorted.size(), PointIndex(0));
    for (uint32_t p = 0; p < np; ++p) {
      const auto v = static_cast<uint32_t>(std::lower_bound(sorted.begin(), sorted.end(), ids[p]) - sorted.begin());
      vertex_of[p] = v;
    }
    for (uint32_t p = np; p-- > 0;) (*representatives)[vertex_of[p]] = PointIndex(p);
    return vertex_of;
  }
  std::vector<const draco::PointAttribute*> keyed = {a.position, a.normal, a.color};
  for (const auto& s : a.scalars) keyed.push_back(s.second);
  keyed.erase(std::remove(keyed.begin(), keyed.end(), nullptr), keyed.end());
  const bool identity = std::all_of(keyed.begin(), keyed.end(), [](auto* att) { return att->is_mapping_identity(); });
  if (identity) {
    representatives->resize(np);
    for (uint32_t p = 0; p < np; ++p) {
      vertex_of[p] = p;
      (*representatives)[p] = PointIndex(p);
    }
    return vertex_of;
  }
  const size_t k = keyed.size();
  std::vector<uint32_t> keys(np * k);
  for (uint32_t p = 0; p < np; ++p) {
    for (size_t j = 0; j < k; ++j) keys[p * k + j] = keyed[j]->mapped_index(PointIndex(p)).value();
  }
  std::unordered_map<std::string_view, uint32_t> vertex_of_key;
  vertex_of_key.reserve(np);
  for (uint32_t p = 0; p < np; ++p) {
    const std::string_view key(reinterpret_cast<const char*>(&keys[p * k]), k * sizeof(uint32_t));
    const auto [it, inserted] = vertex_of_key.emplace(key, static_cast<uint32_t>(representatives->size()));
    if (inserted) representatives->push_back(PointIndex(p));
    vertex_of[p] = it->second;
  }
  return vertex_of;
}

std::vector<TextureRef> ReadTextures(const draco::PointCloud& pc) {
  std::vector<TextureRef> textures;
  const draco::GeometryMetadata* metadata = pc.GetMetadata();
  int32_t count = 0;
  if (metadata == nullptr || !metadata->GetEntryInt(kNumTexturesEntry, &count)) return textures;
  for (int32_t t = 0; t < count; ++t) {
    TextureRef ref;
    metadata->GetEntryString(kTextureEntryPrefix + std::to_string(t), &ref.path);
    textures.push_back(ref);
  }
  return textures;
}

draco::DecoderBuffer MakeBuffer(const std::string& data) {
  draco::DecoderBuffer buffer;
  buffer.Init(data.data(), data.size());
  return buffer;
}

}  // namespace

void DracoOptions::Check() const {
  CheckBits(position_quantization_bits, "position_quantization_bits");
  CheckBits(normal_quantization_bits, "normal_quantization_bits");
  CheckBits(texcoord_quantization_bits, "texcoord_quantization_bits");
  CheckBits(scalar_quantization_bits, "scalar_quantization_bits");
  if (compression_level < 0 || compression_level > 10) {
    throw Error({"", -1, "DracoOptions.compression_level"},
                "is " + std::to_string(compression_level) + "; use 0 (fastest) .. 10 (smallest)");
  }
}

void WriteDracoMesh(const Mesh& mesh, const std::string& path, const DracoOptions& options) {
  options.Check();
  mesh.Validate(path);
  if (!mesh.face_scalars.empty()) {
    spdlog::warn(
        "{}: Draco has no per-face attributes; {} face scalar(s) are not written", path, mesh.face_scalars.size());
  }
  draco::Mesh dm;
  AttributeIds ids;
  const bool wedges = mesh.HasWedgeUvs();
  if (!wedges && !mesh.textures.empty()) {
    spdlog::warn("{}: the mesh has textures but no texture coordinates; the texture references are not written", path);
  }
  if (!wedges) {
    dm.set_num_points(static_cast<uint32_t>(mesh.NumVertices()));
    AddPerVertexAttributes(mesh.positions, mesh.normals, mesh.colors, mesh.vertex_scalars, nullptr, &dm, &ids);
    dm.SetNumFaces(mesh.NumFaces());
    for (uint32_t f = 0; f < mesh.NumFaces(); ++f) {
      const Face& face = mesh.faces[f];
      dm.SetFace(draco::FaceIndex(f), {PointIndex(face[0]), PointIndex(face[1]), PointIndex(face[2])});
    }
  } else {
    const WedgePoints w = MakeWedgePoints(mesh);
    dm.set_num_points(static_cast<uint32_t>(w.point_to_vertex.size()));
    AddPerVertexAttributes(
        mesh.positions, mesh.normals, mesh.colors, mesh.vertex_scalars, &w.point_to_vertex, &dm, &ids);
    ids.texcoord = AddAttribute(
        &dm, GeometryAttribute::TEX_COORD, 2, draco::DT_FLOAT32, false, w.uv.data()->data(), w.uv.size(), nullptr);
    AddAttribute(&dm,
                 GeometryAttribute::GENERIC,
                 1,
                 draco::DT_UINT32,
                 false,
                 w.point_to_vertex.data(),
                 w.point_to_vertex.size(),
                 nullptr,
                 kVertexIndexName);
    if (!mesh.textures.empty()) {
      AddAttribute(&dm,
                   GeometryAttribute::GENERIC,
                   1,
                   draco::DT_INT32,
                   false,
                   w.texture.data(),
                   w.texture.size(),
                   nullptr,
                   kFaceTextureName);
      draco::GeometryMetadata* metadata = dm.metadata();  // created by the attributes' names above
      metadata->AddEntryInt(kNumTexturesEntry, static_cast<int32_t>(mesh.textures.size()));
      for (size_t t = 0; t < mesh.textures.size(); ++t) {
        metadata->AddEntryString(kTextureEntryPrefix + std::to_string(t), mesh.textures[t].path);
      }
    }
    dm.SetNumFaces(mesh.NumFaces());
    for (uint32_t f = 0; f < mesh.NumFaces(); ++f) {
      const uint32_t* c = &w.corner_to_point[3 * size_t{f}];
      dm.SetFace(draco::FaceIndex(f), {PointIndex(c[0]), PointIndex(c[1]), PointIndex(c[2])});
    }
  }
  draco::ExpertEncoder encoder(dm);
  Configure(ids, options, &encoder);
  if (wedges) {
    // Sequential encoding would store every per-vertex value once per point
    // (seam copies included); Edgebreaker shares them.
    encoder.SetEncodingMethod(draco::MESH_EDGEBREAKER_ENCODING);
  } else if (IsLossless(options)) {
    encoder.SetEncodingMethod(draco::MESH_SEQUENTIAL_ENCODING);
  }
  draco::EncoderBuffer buffer;
  const draco::Status status = encoder.EncodeToBuffer(&buffer);
  if (!status.ok()) throw Error({path}, std::string("Draco encoding failed: ") + status.error_msg());
  WriteBuffer(buffer, path);
}

void WriteDracoPointCloud(const PointCloud& cloud, const std::string& path, const DracoOptions& options) {
  options.Check();
  cloud.Validate(path);
  if (cloud.HasVisibility()) spdlog::warn("{}: Draco files do not hold visibility lists; not written", path);
  draco::PointCloud pc;
  pc.set_num_points(static_cast<uint32_t>(cloud.NumPoints()));
  AttributeIds ids;
  AddPerVertexAttributes(cloud.positions, cloud.normals, cloud.colors, cloud.scalars, nullptr, &pc, &ids);
  draco::ExpertEncoder encoder(pc);
  Configure(ids, options, &encoder);
  // The k-d tree method reorders points and needs quantized positions.
  if (IsLossless(options)) encoder.SetEncodingMethod(draco::POINT_CLOUD_SEQUENTIAL_ENCODING);
  draco::EncoderBuffer buffer;
  const draco::Status status = encoder.EncodeToBuffer(&buffer);
  if (!status.ok()) throw Error({path}, std::string("Draco encoding failed: ") + status.error_msg());
  WriteBuffer(buffer, path);
}

Mesh ReadDracoMesh(const std::string& path) {
  const std::string data = ReadDracoFile(path);
  draco::DecoderBuffer buffer = MakeBuffer(data);
  const auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok()) throw Error({path}, std::string("not a Draco file: ") + type.status().error_msg());
  if (type.value() != draco::TRIANGULAR_MESH) {
    throw Error({path}, "Draco file holds a point cloud, not a mesh (read it as a point cloud)");
  }
  buffer = MakeBuffer(data);
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
  if (!decoded.ok()) throw Error({path}, std::string("cannot decode Draco mesh: ") + decoded.status().error_msg());
  const draco::Mesh& dm = *decoded.value();
  const DecodedAttributes a = FindAttributes(dm, path);

  Mesh mesh;
  std::vector<PointIndex> representatives;
  const std::vector<uint32_t> vertex_of = GroupPoints(dm, a, path, &representatives);
  ReadPerVertex(a, representatives, path, &mesh.positions, &mesh.normals, &mesh.colors, &mesh.vertex_scalars);
  const uint32_t nf = dm.num_faces();
  mesh.faces.resize(nf);
  if (a.texcoord != nullptr) mesh.wedge_uvs.resize(3 * size_t{nf});
  mesh.textures = ReadTextures(dm);
  const bool face_textures = a.face_texture != nullptr && !mesh.textures.empty();
  if (face_textures) mesh.face_texture.resize(nf);
  for (uint32_t f = 0; f < nf; ++f) {
    const draco::Mesh::Face& face = dm.face(draco::FaceIndex(f));
    for (int k = 0; k < 3; ++k) {
      if (face[k].value() >= dm.num_points()) {
        throw Error({path, -1, "face " + std::to_string(f)}, "references a point out of range");
      }
      mesh.faces[f][k] = vertex_of[face[k].value()];
      if (a.texcoord != nullptr) GetFloats(*a.texcoord, face[k], 2, mesh.wedge_uvs[3 * f + k].data(), path, "uv");
    }
    if (face_textures) {
      int32_t t = -1;
      a.face_texture->ConvertValue<int32_t>(a.face_texture->mapped_index(face[0]), 1, &t);
      mesh.face_texture[f] = t;
    }
  }
  mesh.Validate(path);
  return mesh;
}

PointCloud ReadDracoPointCloud(const std::string& path) {
  const std::string data = ReadDracoFile(path);
  draco::DecoderBuffer buffer = MakeBuffer(data);
  draco::Decoder decoder;
  auto decoded = decoder.DecodePointCloudFromBuffer(&buffer);
  if (!decoded.ok()) {
    throw Error({path}, std::string("cannot decode Draco point cloud: ") + decoded.status().error_msg());
  }
  const draco::PointCloud& pc = *decoded.value();
  const DecodedAttributes a = FindAttributes(pc, path);
  std::vector<PointIndex> points(pc.num_points());
  for (uint32_t p = 0; p < pc.num_points(); ++p) points[p] = PointIndex(p);
  PointCloud cloud;
  ReadPerVertex(a, points, path, &cloud.positions, &cloud.normals, &cloud.colors, &cloud.scalars);
  cloud.Validate(path);
  return cloud;
}

}  // namespace meshloc::mesh
