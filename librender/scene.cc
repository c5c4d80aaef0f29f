#include "librender/scene.h"

#include <tbb/task_arena.h>

#include <chrono>

#include "libmesh/error.h"
#include "libmesh/logging.h"

namespace meshloc::render {
namespace {

std::string EmbreeErrorName(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE:
      return "no error";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
      return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "unsupported CPU";
    case RTC_ERROR_CANCELLED:
      return "cancelled";
    default:
      return "unknown error";
  }
}

void ThrowOnEmbreeError(RTCDevice device, const std::string& source, const std::string& what) {
  const RTCError code = rtcGetDeviceError(device);
  if (code != RTC_ERROR_NONE) throw Error({source}, "Embree failed to " + what + ": " + EmbreeErrorName(code));
}

void LogEmbreeError(void* /*user*/, RTCError code, const char* message) {
  spdlog::debug("embree: {}: {}", EmbreeErrorName(code), message ? message : "");
}

}  // namespace

std::string BuildQualityToString(BuildQuality quality) {
  switch (quality) {
    case BuildQuality::kLow:
      return "low";
    case BuildQuality::kMedium:
      return "medium";
    case BuildQuality::kHigh:
      return "high";
  }
  return "medium";
}

BuildQuality BuildQualityFromString(const std::string& name) {
  if (name == "low") return BuildQuality::kLow;
  if (name == "medium") return BuildQuality::kMedium;
  if (name == "high") return BuildQuality::kHigh;
  throw Error({"", -1, "build_quality"}, "unknown build quality '" + name + "' (expected low, medium or high)");
}

void SceneOptions::Check() const {
  ThrowUnless(num_threads >= 0, {"", -1, "num_threads"}, "must be >= 0 (0 = all cores)");
}

Json SceneOptions::ToJson() const {
  return Json{{"build_quality", BuildQualityToString(build_quality)}, {"compact", compact}, {"robust", robust}};
}

void PadPositionsForSharing(mesh::Mesh* mesh) {
  if (mesh->positions.capacity() <= mesh->positions.size()) mesh->positions.reserve(mesh->positions.size() + 1);
}

Scene::Scene(const mesh::Mesh& mesh, const SceneOptions& options, const std::string& source)
    : mesh_(mesh), options_(options), source_(source) {
  options_.Check();
  ThrowUnless(mesh.NumFaces() > 0, {source}, "mesh has no faces: there is nothing to ray-cast");
  mesh.Validate(source);

  const auto start = std::chrono::steady_clock::now();
  const std::string config = options_.num_threads > 0 ? "threads=" + std::to_string(options_.num_threads) : "";
  device_ = rtcNewDevice(config.c_str());
  if (device_ == nullptr) throw Error({source}, "Embree could not create a device");
  rtcSetDeviceErrorFunction(device_, LogEmbreeError, nullptr);

  scene_ = rtcNewScene(device_);
  int flags = RTC_SCENE_FLAG_NONE;
  if (options_.compact) flags |= RTC_SCENE_FLAG_COMPACT;
  if (options_.robust) flags |= RTC_SCENE_FLAG_ROBUST;
  rtcSetSceneFlags(scene_, static_cast<RTCSceneFlags>(flags));
  switch (options_.build_quality) {
    case BuildQuality::kLow:
      rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_LOW);
      break;
    case BuildQuality::kMedium:
      rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_MEDIUM);
      break;
    case BuildQuality::kHigh:
      rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
      break;
  }

  RTCGeometry geometry = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
  const size_t nv = mesh.NumVertices();
  static_assert(sizeof(mesh::Vec3f) == 3 * sizeof(float), "positions must be packed float3");
  static_assert(sizeof(mesh::Face) == 3 * sizeof(uint32_t), "faces must be packed uint3");
  // Embree reads the last vertex with a 16-byte load: 4 bytes past the end
  // must belong to the allocation (see scene.h).
  if (mesh.positions.capacity() > nv) {
    rtcSetSharedGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, mesh.positions.data(), 0, sizeof(mesh::Vec3f), nv);
  } else {
    copied_positions_ = true;
    void* buffer =
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, sizeof(mesh::Vec3f), nv);
    if (buffer != nullptr) {
      // Element-wise: Eigen vectors are not TriviallyCopyable, so no memcpy.
      float* out = static_cast<float*>(buffer);
      for (size_t i = 0; i < nv; ++i) {
        out[3 * i] = mesh.positions[i].x();
        out[3 * i + 1] = mesh.positions[i].y();
        out[3 * i + 2] = mesh.positions[i].z();
      }
    }
  }
  rtcSetSharedGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, mesh.faces.data(), 0, sizeof(mesh::Face), mesh.NumFaces());
  ThrowOnEmbreeError(device_, source, "set the mesh buffers");
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(scene_, geometry);
  rtcReleaseGeometry(geometry);
  // The BVH build runs on TBB; the arena bounds it to num_threads.
  tbb::task_arena arena(options_.num_threads > 0 ? options_.num_threads : tbb::task_arena::automatic);
  arena.execute([&] { rtcCommitScene(scene_); });
  ThrowOnEmbreeError(device_, source, "build the BVH");
  build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

Scene::~Scene() {
  if (scene_ != nullptr) rtcReleaseScene(scene_);
  if (device_ != nullptr) rtcReleaseDevice(device_);
}

const std::vector<mesh::Vec3f>& Scene::VertexNormals() const {
  if (mesh_.HasNormals()) return mesh_.normals;
  std::call_once(normals_once_, [this] {
    computed_normals_.assign(mesh_.NumVertices(), mesh::Vec3f::Zero());
    for (const mesh::Face& f : mesh_.faces) {
      const mesh::Vec3f& a = mesh_.positions[f[0]];
      // The cross product's length is twice the area: area weighting.
      const mesh::Vec3f n = (mesh_.positions[f[1]] - a).cross(mesh_.positions[f[2]] - a);
      for (uint32_t v : f) computed_normals_[v] += n;
    }
    for (mesh::Vec3f& n : computed_normals_) {
      const float norm = n.norm();
      n = norm > 0.0f ? mesh::Vec3f(n / norm) : mesh::Vec3f::Zero();
    }
  });
  return computed_normals_;
}

mesh::Vec3f Scene::FaceNormal(uint32_t face) const {
  const mesh::Face& f = mesh_.faces[face];
  const mesh::Vec3f& a = mesh_.positions[f[0]];
  const mesh::Vec3f n = (mesh_.positions[f[1]] - a).cross(mesh_.positions[f[2]] - a);
  const float norm = n.norm();
  return norm > 0.0f ? mesh::Vec3f(n / norm) : mesh::Vec3f::Zero();
}

Json Scene::ReportJson() const {
  Json report = options_.ToJson();
  report["build_seconds"] = build_seconds_;
  report["copied_positions"] = copied_positions_;
  report["num_vertices"] = mesh_.NumVertices();
  report["num_faces"] = mesh_.NumFaces();
  return report;
}

uint32_t IntersectRay(const Scene& scene,
                      const mesh::Vec3f& origin,
                      const mesh::Vec3f& direction,
                      float tnear,
                      float tfar,
                      float* t,
                      float* u,
                      float* v) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = origin.x();
  rh.ray.org_y = origin.y();
  rh.ray.org_z = origin.z();
  rh.ray.dir_x = direction.x();
  rh.ray.dir_y = direction.y();
  rh.ray.dir_z = direction.z();
  rh.ray.tnear = tnear;
  rh.ray.tfar = tfar;
  rh.ray.time = 0.0f;
  rh.ray.mask = kRayMaskAll;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene.rtc_scene(), &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return kNoHit;
  *t = rh.ray.tfar;
  *u = rh.hit.u;
  *v = rh.hit.v;
  return rh.hit.primID;
}

}  // namespace meshloc::render
