// Accumulates the synthetic scene's triangles patch by patch, each patch
// tessellated to a target edge length and mapped onto one texture-atlas
// chart.
//
// Every patch has its own vertices (no sharing across patches), so a patch's
// vertices carry exactly one chart and one normal: flat surfaces get their
// plane's normal, curved ones (cylinders, crowns) smooth normals. Surface
// ("material") coordinates are in metres on the chart's surface; they turn
// into texture coordinates in Finish, once the atlas is packed.
//
// Orientation: every Add* call takes its corners counter-clockwise as seen
// from the side the surface faces (mesh::Mesh convention).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <memory>
#include <vector>

#include "libmesh/mesh.h"
#include "libsynth/procedural_texture.h"

namespace meshloc::synth {

// An orthonormal frame: point (a, b, c) of the frame is
// origin + a * x + b * y + c * z.
struct Frame {
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();
  Eigen::Vector3f x = Eigen::Vector3f::UnitX();
  Eigen::Vector3f y = Eigen::Vector3f::UnitY();
  Eigen::Vector3f z = Eigen::Vector3f::UnitZ();
  Eigen::Vector3f operator()(float a, float b, float c) const { return origin + a * x + b * y + c * z; }
};

class MeshBuilder {
 public:
  // `tessellation_m` > 0: the target edge length of subdivided patches.
  MeshBuilder(TextureAtlas* atlas, float tessellation_m);

  float tessellation_m() const { return tessellation_m_; }
  void set_tessellation_m(float tessellation_m) { tessellation_m_ = tessellation_m; }
  TextureAtlas& atlas() { return *atlas_; }
  size_t NumVertices() const { return positions_.size(); }
  size_t NumFaces() const { return faces_.size(); }

  // A planar grid: the point at (s, t) is origin + s * axis_s + t * axis_t
  // (unit, orthogonal axes; the surface faces axis_s x axis_t). The grid
  // lines are `s_breaks` x `t_breaks` (ascending), each interval subdivided
  // to the tessellation, so cells of neighbouring intervals share their
  // vertices; cell (i, j) of the break intervals is emitted when keep(i, j).
  // Surface coordinates of (s, t) are material_origin + (s, t).
  void AddGrid(const Eigen::Vector3f& origin,
               const Eigen::Vector3f& axis_s,
               const Eigen::Vector3f& axis_t,
               const std::vector<float>& s_breaks,
               const std::vector<float>& t_breaks,
               const std::function<bool(int, int)>& keep,
               int chart,
               const Eigen::Vector2f& material_origin = Eigen::Vector2f::Zero());

  // A planar quad (corners counter-clockwise from the front), bilinearly
  // subdivided when `subdivide`, with surface coordinates per corner.
  void AddQuad(const std::array<Eigen::Vector3f, 4>& corners,
               const std::array<Eigen::Vector2f, 4>& material,
               int chart,
               bool subdivide = true);
  // A planar triangle, subdivided into n^2 triangles (n from its longest edge).
  void AddTriangle(const std::array<Eigen::Vector3f, 3>& corners,
                   const std::array<Eigen::Vector2f, 3>& material,
                   int chart);

  // The planar quad p0..p3 with its own new chart (surface coordinates: the
  // quad's edge p0->p1 along x, p0->p3 along y, offset by material_origin).
  // The quad must be a rectangle (walls, box faces).
  void AddChartedRect(const std::array<Eigen::Vector3f, 4>& corners,
                      int texture,
                      float texel_m,
                      std::shared_ptr<const SurfacePainter> painter,
                      const Eigen::Vector2f& material_origin,
                      bool subdivide = true);

  // The box [lo, hi] of `frame`: faces in the order -x, +x, -y, +y, -z, +z,
  // each emitted when bit k of `face_mask` is set, each with its own chart
  // (surface coordinates offset per face so that faces do not repeat).
  void AddBox(const Frame& frame,
              const Eigen::Vector3f& lo,
              const Eigen::Vector3f& hi,
              unsigned face_mask,
              int texture,
              float texel_m,
              std::shared_ptr<const SurfacePainter> painter,
              const Eigen::Vector2f& material_origin);

  // The same box with every face mapped onto the existing chart `chart`
  // (surface coordinates: the chart's origin + the face's own extent; the
  // chart must be at least as large as the largest face). For small
  // repeated parts (window sills) whose textures may repeat.
  void AddBoxOnChart(
      const Frame& frame, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, unsigned face_mask, int chart);

  // A vertical cylinder (frustum when top_radius != radius) from
  // `base` up `height`, `segments` around, with its own chart (surface x =
  // arc length at the base radius, y = height); the top cap when `top_cap`.
  // `inward`: the wall faces the axis (the inside of a basin).
  void AddCylinder(const Eigen::Vector3f& base,
                   float radius,
                   float top_radius,
                   float height,
                   int segments,
                   bool top_cap,
                   int texture,
                   float texel_m,
                   std::shared_ptr<const SurfacePainter> painter,
                   const Eigen::Vector2f& material_origin,
                   bool inward = false);

  // A horizontal ring between radii r_in < r_out at `center` (its z), facing
  // up, with its own chart (surface coordinates: x, y relative to the
  // centre + r_out).
  void AddAnnulus(const Eigen::Vector3f& center,
                  float r_in,
                  float r_out,
                  int segments,
                  int texture,
                  float texel_m,
                  std::shared_ptr<const SurfacePainter> painter,
                  const Eigen::Vector2f& material_origin);

  // A lumpy ellipsoid (tree crowns): radii scaled by 1 + lumpiness * noise
  // of the direction; its own chart (longitude x latitude arc lengths).
  void AddEllipsoid(const Eigen::Vector3f& center,
                    const Eigen::Vector3f& radii,
                    float lumpiness,
                    uint64_t seed,
                    int texture,
                    float texel_m,
                    std::shared_ptr<const SurfacePainter> painter,
                    const Eigen::Vector2f& material_origin);

  // The mesh: positions, faces, normals, wedge UVs from the packed atlas
  // (call atlas.Pack() first) and face_texture = each chart's texture.
  // Colors and texture references are left to the caller.
  mesh::Mesh Finish() const;

 private:
  uint32_t AddVertex(const Eigen::Vector3f& p, const Eigen::Vector3f& n, const Eigen::Vector2f& m, int chart);
  void AddFace(uint32_t a, uint32_t b, uint32_t c) { faces_.push_back({a, b, c}); }
  // Smooth normals for the vertices from `first_vertex` on, from the faces
  // from `first_face` on (area-weighted).
  void SmoothNormals(size_t first_vertex, size_t first_face);
  int Segments(float length) const;

  TextureAtlas* atlas_;
  float tessellation_m_;
  std::vector<Eigen::Vector3f> positions_;
  std::vector<Eigen::Vector3f> normals_;
  std::vector<Eigen::Vector2f> material_;
  std::vector<int> chart_;
  std::vector<mesh::Face> faces_;
};

}  // namespace meshloc::synth
