// poisson_bench: ml-poisson's native engine against `colmap poisson_mesher`
// (PoissonRecon 8 inside COLMAP 3.8) on the same inputs, one thread each:
// wall and CPU time and peak memory (from /usr/bin/time -v around the tool,
// so both engines are measured the same way, process start and PLY I/O
// included), output size, accuracy against the analytic surface where there
// is one (a noisy unit sphere), the symmetric RMS distance between the two
// engines' meshes, and for every input two distances that need no ground
// truth: from the input points to the mesh (how well the surface fits the
// data; mean and 95th percentile) and the fraction of the mesh's vertices
// farther than 1 % of the bounding-box diagonal from every input point (the
// surface Poisson invents where there are no samples, e.g. the closing
// surfaces of an open scan, which no engine constrains and which dominate
// the engine-to-engine distance there). Measures; asserts nothing.
//
//   poisson_bench [--points N] [--depths 8,10,12] [--threads 1] [--data DIR]
//                 [--work DIR] [--engines native,colmap] [--fused PLY]
//                 [--inputs sphere,kitten.xyz,building.ply,fused]
// DIR defaults: $MESHLOC_TESTDATA (CGAL's kitten.xyz and building.ply are
// used when present) and $TMPDIR/poisson_bench; --fused adds a dataset's
// dense/fused.ply (e.g. the synthetic dataset's).
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Orthogonal_k_neighbor_search.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/Simple_cartesian.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "libmesh/mesh_distance.h"
#include "libmesh/mesh_io.h"
#include "libmesh/ply_io.h"
#include "libmesh/point_cloud.h"
#include "libmesh/subprocess.h"

namespace fs = std::filesystem;
namespace mesh = meshloc::mesh;

namespace {

struct Run {
  std::string input, engine;
  int depth = 0;
  double wall_s = 0, cpu_s = 0, peak_mb = 0;
  size_t vertices = 0, faces = 0;
  double file_mb = 0;
  double mean_error = -1, p95_error = -1;  // vs the analytic sphere
  double fit_mean = -1, fit_p95 = -1;      // input points -> mesh
  double unsupported_fraction = -1;        // vertices > 1 % of the diagonal from every point
  mesh::Mesh mesh;
};

using K = CGAL::Simple_cartesian<double>;
using Triangles = std::vector<K::Triangle_3>;
using AabbTree = CGAL::AABB_tree<CGAL::AABB_traits<K, CGAL::AABB_triangle_primitive<K, Triangles::const_iterator>>>;
using KdSearch = CGAL::Orthogonal_k_neighbor_search<CGAL::Search_traits_3<K>>;

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return -1;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * (v.size() - 1))];
}

// Distances from (up to 200 k evenly strided) input points to the mesh, and
// the fraction of mesh vertices whose nearest input point is farther than
// 1 % of the points' bounding-box diagonal.
void MeasureFit(const std::vector<K::Point_3>& points, double diagonal, Run* r) {
  Triangles triangles;
  for (const auto& f : r->mesh.faces) {
    auto P = [&](uint32_t v) {
      const auto& p = r->mesh.positions[v];
      return K::Point_3(p.x(), p.y(), p.z());
    };
    const K::Triangle_3 t(P(f[0]), P(f[1]), P(f[2]));
    if (!t.is_degenerate()) triangles.push_back(t);
  }
  if (triangles.empty()) return;
  AabbTree tree(triangles.begin(), triangles.end());
  tree.accelerate_distance_queries();
  const size_t stride = std::max<size_t>(1, points.size() / 200000);
  std::vector<double> d;
  for (size_t i = 0; i < points.size(); i += stride) d.push_back(std::sqrt(tree.squared_distance(points[i])));
  double sum = 0;
  for (double v : d) sum += v;
  r->fit_mean = sum / d.size();
  r->fit_p95 = Percentile(d, 0.95);
  KdSearch::Tree kd(points.begin(), points.end());
  const double limit2 = (0.01 * diagonal) * (0.01 * diagonal);
  size_t far = 0;
  for (const auto& p : r->mesh.positions) {
    KdSearch search(kd, K::Point_3(p.x(), p.y(), p.z()), 1);
    far += search.begin()->second > limit2;
  }
  r->unsupported_fraction = static_cast<double>(far) / std::max<size_t>(1, r->mesh.NumVertices());
}

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

// The unit sphere with Gaussian noise sigma along the normal, exact normals.
void WriteNoisySphere(size_t n, double sigma, const std::string& path) {
  std::mt19937 rng(42);
  std::normal_distribution<double> gauss(0.0, 1.0);
  mesh::PointCloud cloud;
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
    d.normalize();
    cloud.positions.push_back(((1.0 + sigma * gauss(rng)) * d).cast<float>());
    cloud.normals.push_back(d.cast<float>());
  }
  mesh::WritePlyPointCloud(cloud, path);
}

double Field(const std::string& output, const std::string& key) {
  const size_t at = output.find(key);
  if (at == std::string::npos) return -1;
  return std::atof(output.c_str() + at + key.size());
}

double ElapsedSeconds(const std::string& output) {
  const std::string key = "Elapsed (wall clock) time (h:mm:ss or m:ss): ";
  const size_t at = output.find(key);
  if (at == std::string::npos) return -1;
  std::string v = output.substr(at + key.size(), output.find('\n', at) - at - key.size());
  double total = 0;
  std::stringstream ss(v);
  std::string part;
  while (std::getline(ss, part, ':')) total = total * 60 + std::atof(part.c_str());
  return total;
}

}  // namespace

int main(int argc, char** argv) {
  size_t points = 300000;
  std::vector<int> depths = {8, 10, 12};
  std::vector<std::string> only_inputs;
  fs::path fused;
  std::vector<std::string> engines = {"native", "colmap"};
  int threads = 1;
  const char* env_data = std::getenv("MESHLOC_TESTDATA");
  fs::path data = env_data ? env_data : "";
  const char* tmp = std::getenv("TMPDIR");
  fs::path work = fs::path(tmp ? tmp : "/tmp") / "poisson_bench";
  fs::path bin = fs::path(argv[0]).parent_path().parent_path() / "bin";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
    if (a == "--points")
      points = std::stoul(value());
    else if (a == "--depths") {
      depths.clear();
      for (const auto& d : Split(value())) depths.push_back(std::stoi(d));
    } else if (a == "--threads")
      threads = std::stoi(value());
    else if (a == "--data")
      data = value();
    else if (a == "--work")
      work = value();
    else if (a == "--bin")
      bin = value();
    else if (a == "--engines")
      engines = Split(value());
    else if (a == "--fused")
      fused = value();
    else if (a == "--inputs")
      only_inputs = Split(value());
    else if (a.rfind("--benchmark", 0) == 0)
      continue;  // run_benchmarks.sh's flag
    else {
      std::cerr << "poisson_bench: unknown argument " << a << "\n";
      return 2;
    }
  }
  fs::create_directories(work);
  std::vector<std::pair<std::string, std::string>> inputs;
  const std::string sphere = (work / "sphere.ply").string();
  // sigma = 1e-3 of the radius.
  WriteNoisySphere(points, 1e-3, sphere);
  inputs.push_back({"sphere", sphere});
  for (const char* name : {"kitten.xyz", "building.ply"}) {
    const fs::path p = data / "cgal" / "points_3" / name;
    if (!data.empty() && fs::exists(p)) inputs.push_back({name, p.string()});
  }
  if (!fused.empty()) inputs.push_back({"fused", fused.string()});
  if (!only_inputs.empty()) {
    std::erase_if(inputs, [&](const auto& in) {
      return std::find(only_inputs.begin(), only_inputs.end(), in.first) == only_inputs.end();
    });
  }

  std::vector<Run> runs;
  for (const auto& [label, path] : inputs) {
    const mesh::PointCloud cloud = mesh::ReadPointCloud(path);
    std::vector<K::Point_3> points;
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = -lo;
    for (const auto& p : cloud.positions) {
      points.emplace_back(p.x(), p.y(), p.z());
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const double diagonal = (hi - lo).cast<double>().norm();
    for (int depth : depths) {
      for (const std::string& engine : engines) {
        Run r;
        r.input = label;
        r.engine = engine;
        r.depth = depth;
        const std::string out = (work / (label + "_" + engine + "_" + std::to_string(depth) + ".ply")).string();
        const std::vector<std::string> cmd = {"/usr/bin/time",
                                              "-v",
                                              (bin / "ml-poisson").string(),
                                              "--quiet",
                                              "--engine",
                                              engine,
                                              "--input",
                                              path,
                                              "--output",
                                              out,
                                              "--depth",
                                              std::to_string(depth),
                                              "--threads",
                                              std::to_string(threads),
                                              "--color",
                                              "0"};
        const meshloc::ProcessResult result = meshloc::RunProcess(cmd);
        if (result.exit_code != 0) {
          std::cerr << "poisson_bench: " << meshloc::CommandLine(cmd) << " failed:\n" << result.output << "\n";
          continue;
        }
        r.wall_s = ElapsedSeconds(result.output);
        r.cpu_s = Field(result.output, "User time (seconds): ") + Field(result.output, "System time (seconds): ");
        r.peak_mb = Field(result.output, "Maximum resident set size (kbytes): ") / 1024.0;
        r.file_mb = static_cast<double>(fs::file_size(out)) / (1024.0 * 1024.0);
        r.mesh = mesh::ReadPlyMesh(out);
        r.vertices = r.mesh.NumVertices();
        r.faces = r.mesh.NumFaces();
        MeasureFit(points, diagonal, &r);
        if (label == "sphere") {
          std::vector<double> e;
          for (const auto& p : r.mesh.positions) e.push_back(std::abs(p.cast<double>().norm() - 1.0));
          std::sort(e.begin(), e.end());
          double sum = 0;
          for (double v : e) sum += v;
          r.mean_error = e.empty() ? -1 : sum / e.size();
          r.p95_error = e.empty() ? -1 : e[static_cast<size_t>(0.95 * (e.size() - 1))];
        }
        std::cerr << label << " d" << depth << " " << engine << ": " << r.wall_s << " s wall, " << r.cpu_s << " s cpu, "
                  << r.peak_mb << " MB, fit " << r.fit_mean << " / " << r.fit_p95 << ", unsupported "
                  << r.unsupported_fraction << "\n";
        runs.push_back(std::move(r));
      }
    }
  }

  std::printf(
      "| input | depth | engine | wall s | cpu s | peak MB | vertices | faces | file MB | mean err | p95 err | "
      "points->mesh mean | p95 | unsupported vertices | RMS dist to colmap |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  // Runs of one engine only (e.g. the slow colmap rows measured earlier
  // into the same --work folder) compare against the other engine's mesh
  // left there.
  std::vector<Run> earlier;
  if (std::find(engines.begin(), engines.end(), "colmap") == engines.end()) {
    for (const Run& r : runs) {
      const fs::path path = work / (r.input + "_colmap_" + std::to_string(r.depth) + ".ply");
      if (!fs::exists(path)) continue;
      Run c;
      c.input = r.input;
      c.engine = "colmap";
      c.depth = r.depth;
      c.mesh = mesh::ReadPlyMesh(path.string());
      c.faces = c.mesh.NumFaces();
      earlier.push_back(std::move(c));
    }
  }
  for (const Run& r : runs) {
    std::string chamfer = "";
    if (r.engine == "native") {
      std::vector<const Run*> others;
      for (const Run& c : runs) others.push_back(&c);
      for (const Run& c : earlier) others.push_back(&c);
      for (const Run* other : others) {
        const Run& c = *other;
        if (c.engine == "colmap" && c.input == r.input && c.depth == r.depth && c.faces > 0 && r.faces > 0) {
          mesh::MeshDistanceOptions options;
          options.num_samples = 200000;
          const mesh::MeshDistance d = mesh::MeasureMeshDistance(c.mesh, r.mesh, options);
          char buf[64];
          std::snprintf(buf, sizeof(buf), "%.3g (%.2g of diag)", d.rms, d.rms_relative);
          chamfer = buf;
        }
      }
    }
    std::printf("| %s | %d | %s | %.2f | %.2f | %.0f | %zu | %zu | %.1f | %s | %s | %.3g | %.3g | %.1f %% | %s |\n",
                r.input.c_str(),
                r.depth,
                r.engine.c_str(),
                r.wall_s,
                r.cpu_s,
                r.peak_mb,
                r.vertices,
                r.faces,
                r.file_mb,
                r.mean_error < 0 ? "" : (std::ostringstream() << r.mean_error).str().c_str(),
                r.p95_error < 0 ? "" : (std::ostringstream() << r.p95_error).str().c_str(),
                r.fit_mean,
                r.fit_p95,
                100.0 * r.unsupported_fraction,
                chamfer.c_str());
  }
  return 0;
}
