#include "libmesh/remesh.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/remesh.h>
#include <CGAL/Surface_mesh.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "libmesh/error.h"

namespace meshloc::mesh {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using Triangle = Kernel::Triangle_3;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, std::vector<Triangle>::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

// Colors and scalars of the input at `p`'s nearest surface point.
void TransferAttributes(const Mesh& input, Mesh* out) {
  const size_t num_scalars = input.vertex_scalars.size();
  if (!input.HasColors() && num_scalars == 0) return;
  std::vector<Triangle> triangles;
  std::vector<uint32_t> face_of;
  for (size_t f = 0; f < input.NumFaces(); ++f) {
    const Face& t = input.faces[f];
    std::array<Point, 3> p;
    for (int k = 0; k < 3; ++k) {
      const Vec3f& x = input.positions[t[k]];
      p[k] = Point(x.x(), x.y(), x.z());
    }
    if (CGAL::collinear(p[0], p[1], p[2])) continue;
    triangles.emplace_back(p[0], p[1], p[2]);
    face_of.push_back(static_cast<uint32_t>(f));
  }
  if (triangles.empty()) return;
  Tree tree(triangles.begin(), triangles.end());
  tree.accelerate_distance_queries();
  if (input.HasColors()) out->colors.resize(out->NumVertices());
  out->vertex_scalars.resize(num_scalars);
  for (size_t k = 0; k < num_scalars; ++k) {
    out->vertex_scalars[k].name = input.vertex_scalars[k].name;
    out->vertex_scalars[k].values.resize(out->NumVertices());
  }
  for (size_t v = 0; v < out->NumVertices(); ++v) {
    const Vec3f& x = out->positions[v];
    const auto [closest, it] = tree.closest_point_and_primitive(Point(x.x(), x.y(), x.z()));
    const size_t i = static_cast<size_t>(it - triangles.begin());
    const Face& t = input.faces[face_of[i]];
    // Barycentric coordinates of the closest point (it lies in the triangle).
    const Eigen::Vector3d a = input.positions[t[0]].cast<double>();
    const Eigen::Vector3d e1 = input.positions[t[1]].cast<double>() - a;
    const Eigen::Vector3d e2 = input.positions[t[2]].cast<double>() - a;
    const Eigen::Vector3d q = Eigen::Vector3d(closest.x(), closest.y(), closest.z()) - a;
    const double d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2);
    const double denom = d11 * d22 - d12 * d12;
    double w1 = denom > 0 ? (d22 * q.dot(e1) - d12 * q.dot(e2)) / denom : 0;
    double w2 = denom > 0 ? (d11 * q.dot(e2) - d12 * q.dot(e1)) / denom : 0;
    w1 = std::clamp(w1, 0.0, 1.0);
    w2 = std::clamp(w2, 0.0, 1.0 - w1);
    const double w0 = 1 - w1 - w2;
    if (input.HasColors()) {
      for (int c = 0; c < 3; ++c) {
        const double value = w0 * input.colors[t[0]][c] + w1 * input.colors[t[1]][c] + w2 * input.colors[t[2]][c];
        out->colors[v][c] = static_cast<uint8_t>(std::lround(std::clamp(value, 0.0, 255.0)));
      }
    }
    for (size_t k = 0; k < num_scalars; ++k) {
      const std::vector<float>& s = input.vertex_scalars[k].values;
      out->vertex_scalars[k].values[v] = static_cast<float>(w0 * s[t[0]] + w1 * s[t[1]] + w2 * s[t[2]]);
    }
  }
}

}  // namespace

void RemeshOptions::Check() const {
  ThrowUnless(std::isfinite(edge_length) && edge_length > 0,
              {"", -1, "RemeshOptions"},
              "edge_length must be > 0, got " + std::to_string(edge_length));
  ThrowUnless(iterations >= 1, {"", -1, "RemeshOptions"}, "iterations must be >= 1");
}

Json RemeshReport::ToJson() const {
  return Json{{"input_vertices", input_vertices},
              {"input_faces", input_faces},
              {"output_vertices", output_vertices},
              {"output_faces", output_faces},
              {"mean_edge_length", mean_edge_length},
              {"seconds", seconds}};
}

Mesh IsotropicRemesh(const Mesh& input, const RemeshOptions& options, RemeshReport* report, const std::string& source) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  input.Validate(source);
  SurfaceMesh sm;
  std::vector<SurfaceMesh::Vertex_index> vertices;
  vertices.reserve(input.NumVertices());
  for (const Vec3f& p : input.positions) vertices.push_back(sm.add_vertex(Point(p.x(), p.y(), p.z())));
  for (size_t f = 0; f < input.NumFaces(); ++f) {
    const Face& t = input.faces[f];
    const auto face = sm.add_face(vertices[t[0]], vertices[t[1]], vertices[t[2]]);
    ThrowUnless(face != SurfaceMesh::null_face(),
                {source, -1, "face " + std::to_string(f)},
                "not a manifold, consistently oriented triangle mesh here (isotropic remeshing needs one)");
  }
  namespace pmp = CGAL::Polygon_mesh_processing;
  pmp::isotropic_remeshing(
      faces(sm), options.edge_length, sm, CGAL::parameters::number_of_iterations(options.iterations));
  sm.collect_garbage();

  Mesh out;
  std::vector<uint32_t> index(sm.number_of_vertices() + sm.number_of_removed_vertices());
  for (const auto v : sm.vertices()) {
    index[v.idx()] = static_cast<uint32_t>(out.positions.size());
    const Point& p = sm.point(v);
    out.positions.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
  for (const auto f : sm.faces()) {
    Face t;
    int k = 0;
    for (const auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
      if (k < 3) t[k] = index[v.idx()];
      ++k;
    }
    if (k == 3) out.faces.push_back(t);
  }
  TransferAttributes(input, &out);
  if (input.HasNormals()) {
    out.normals.assign(out.NumVertices(), Vec3f::Zero());
    for (const Face& t : out.faces) {
      const Vec3f n = (out.positions[t[1]] - out.positions[t[0]]).cross(out.positions[t[2]] - out.positions[t[0]]);
      for (uint32_t v : t) out.normals[v] += n;
    }
    for (Vec3f& n : out.normals) {
      const float len = n.norm();
      n = len > 0 ? Vec3f(n / len) : Vec3f(0, 0, 1);
    }
  }
  if (report != nullptr) {
    report->input_vertices = static_cast<int64_t>(input.NumVertices());
    report->input_faces = static_cast<int64_t>(input.NumFaces());
    report->output_vertices = static_cast<int64_t>(out.NumVertices());
    report->output_faces = static_cast<int64_t>(out.NumFaces());
    double sum = 0;
    int64_t n = 0;
    for (const auto e : sm.edges()) {
      sum += std::sqrt(CGAL::squared_distance(sm.point(sm.vertex(e, 0)), sm.point(sm.vertex(e, 1))));
      ++n;
    }
    report->mean_edge_length = n > 0 ? sum / static_cast<double>(n) : 0;
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return out;
}

}  // namespace meshloc::mesh
