// poisson_bench: ml-poisson's native engine against `colmap poisson_mesher`
// (PoissonRecon 8 inside COLMAP 3.8) on the same inputs, one thread each:
// wall and CPU time and peak memory (from /usr/bin/time -v around the tool,
// so both engines are measured the same way, process start and PLY I/O
// included), output size, and accuracy:
//
// * against the ground truth where there is one: the noisy unit sphere
//   (analytic), and a dataset's fused.ply when its ground-truth mesh is given
//   (the synthetic dataset's gt/scene.ply). Both directions, on area-uniform
//   surface samples near the data (within 1 % of the bounding-box diagonal
//   of an input point): mesh -> GT (accuracy) and GT -> mesh (completeness
//   of the surface the data saw). Restricted because the untrimmed surface
//   Poisson closes around an open scene far from any sample, and the GT
//   surface no camera saw, would otherwise dominate both; the mesh -> GT
//   mean over the whole surface is given as well, and for a dataset the
//   near-data mesh -> GT broken down by the samples' distance from the data
//   (a surface drawn across a hole lies far from every point);
// * between the two engines' meshes: the symmetric Chamfer distance, both
//   directions (mean and RMS of the sample-to-surface distances each way;
//   the symmetric mean is the average of the two means, the symmetric RMS
//   pools the squared distances of both sample sets), over the whole
//   surfaces and near the data;
// * needing no ground truth: from the input points to the mesh (how well the
//   surface fits the data; mean and 95th percentile) and the fraction of the
//   mesh's vertices farther than 1 % of the bounding-box diagonal from every
//   input point (the surface Poisson invents where there are no samples,
//   e.g. the closing surfaces of an open scan, which no engine constrains).
// Measures; asserts nothing.
//
//   poisson_bench [--points N] [--depths 8,10,12] [--threads 1] [--repeat 1] [--data DIR]
//                 [--work DIR] [--engines native,colmap] [--fused PLY [--gt MESH]]
//                 [--inputs sphere,kitten.xyz,building.ply,fused] [--samples N] [--degree 1|2]
//                 [--solver_iterations N] [--trim_offset K]
// --degree: the native engine's B-spline degree (passed to ml-poisson; use
// a separate --work folder per degree, the native meshes have one name);
// --solver_iterations: passed to the native runs (default: ml-poisson's).
// --trim_offset K: both engines trim their meshes at density depth - K
// (ml-poisson --trim; COLMAP's defaults, depth 13 and trim 10, are K = 3),
// so the accuracy is that of the surface a user keeps; by default nothing is
// trimmed. Use a separate --work folder (the meshes have one name).
// DIR defaults: $MESHLOC_TESTDATA (CGAL's kitten.xyz and building.ply are
// used when present) and $TMPDIR/poisson_bench; --fused adds a dataset's
// dense/fused.ply, --gt its ground-truth mesh (default: <dataset>/gt/scene.ply
// when it exists). Every run leaves its mesh, its report and its
// /usr/bin/time output (<mesh>.time) in the work folder; an engine left out
// of --engines is read back from there when its files exist (e.g. the slow
// colmap rows measured earlier), so its rows and the engine-to-engine
// distances are reported without rerunning it. A mesh our strict PLY reader
// rejects (COLMAP's PoissonRecon 8 writes a few NaN vertices at depth 12 on
// the synthetic fused.ply) is read through CGAL instead, without the faces
// that touch a non-finite vertex (counted in the cost table). --repeat N
// runs the selected engines N times, interleaved, and keeps each engine's
// run with the least CPU time (the machine is shared: best of N). The cost
// table notes the 1-minute load average at the start of each kept run and
// the phase of the native run during which its peak memory was reached.
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/IO/polygon_soup_io.h>
#include <CGAL/Orthogonal_k_neighbor_search.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/Simple_cartesian.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "libmesh/error.h"
#include "libmesh/json_io.h"
#include "libmesh/mesh_io.h"
#include "libmesh/ply_io.h"
#include "libmesh/point_cloud.h"
#include "libmesh/subprocess.h"

namespace fs = std::filesystem;
namespace mesh = meshloc::mesh;

namespace {

using K = CGAL::Simple_cartesian<double>;
using Triangles = std::vector<K::Triangle_3>;
using AabbTree = CGAL::AABB_tree<CGAL::AABB_traits<K, CGAL::AABB_triangle_primitive<K, Triangles::const_iterator>>>;
using KdSearch = CGAL::Orthogonal_k_neighbor_search<CGAL::Search_traits_3<K>>;

// Mean, RMS and 95th percentile of a set of distances (-1 when empty).
struct Stats {
  double mean = -1, rms = -1, p95 = -1;
  double mean_square = -1;
  size_t count = 0;
};

Stats Summarize(std::vector<double> d) {
  Stats s;
  if (d.empty()) return s;
  std::sort(d.begin(), d.end());
  double sum = 0, sum2 = 0;
  for (double v : d) {
    sum += v;
    sum2 += v * v;
  }
  s.count = d.size();
  s.mean = sum / d.size();
  s.mean_square = sum2 / d.size();
  s.rms = std::sqrt(s.mean_square);
  s.p95 = d[static_cast<size_t>(0.95 * (d.size() - 1))];
  return s;
}

// A mesh's non-degenerate triangles, an AABB tree over them for exact
// point-to-surface distances, and their cumulative areas for area-uniform
// sampling. Not copyable: the tree points into `triangles`.
struct Surface {
  Triangles triangles;
  std::vector<double> cumulative_area;
  std::unique_ptr<AabbTree> tree;
};

std::unique_ptr<Surface> MakeSurface(const mesh::Mesh& m) {
  auto s = std::make_unique<Surface>();
  s->triangles.reserve(m.NumFaces());
  double area = 0;
  for (const auto& f : m.faces) {
    auto P = [&](uint32_t v) {
      const auto& p = m.positions[v];
      return K::Point_3(p.x(), p.y(), p.z());
    };
    const K::Triangle_3 t(P(f[0]), P(f[1]), P(f[2]));
    if (t.is_degenerate()) continue;
    s->triangles.push_back(t);
    area += std::sqrt(t.squared_area());
    s->cumulative_area.push_back(area);
  }
  if (s->triangles.empty()) return nullptr;
  s->tree = std::make_unique<AabbTree>(s->triangles.begin(), s->triangles.end());
  s->tree->accelerate_distance_queries();
  return s;
}

// n points area-uniformly on the surface (fixed seed: the same mesh gives the
// same samples in every run).
std::vector<K::Point_3> SampleSurface(const Surface& s, size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double total = s.cumulative_area.back();
  std::vector<K::Point_3> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const size_t t =
        std::min<size_t>(std::lower_bound(s.cumulative_area.begin(), s.cumulative_area.end(), u(rng) * total) -
                             s.cumulative_area.begin(),
                         s.triangles.size() - 1);
    const double r1 = std::sqrt(u(rng)), r2 = u(rng);
    const K::Triangle_3& tri = s.triangles[t];
    const double a = 1 - r1, b = r1 * (1 - r2), c = r1 * r2;
    out.emplace_back(a * tri[0].x() + b * tri[1].x() + c * tri[2].x(),
                     a * tri[0].y() + b * tri[1].y() + c * tri[2].y(),
                     a * tri[0].z() + b * tri[1].z() + c * tri[2].z());
  }
  return out;
}

// Each point's distance to the surface.
std::vector<double> PointDistancesTo(const Surface& s, const std::vector<K::Point_3>& points) {
  std::vector<double> d;
  d.reserve(points.size());
  for (const auto& p : points) d.push_back(std::sqrt(s.tree->squared_distance(p)));
  return d;
}

Stats DistancesTo(const Surface& s, const std::vector<K::Point_3>& points) {
  return Summarize(PointDistancesTo(s, points));
}

// The symmetric Chamfer distance from the two one-sided statistics (equal
// sample counts): the mean of the two means, the RMS of the pooled squares.
Stats Symmetric(const Stats& ab, const Stats& ba) {
  Stats s;
  if (ab.count == 0 || ba.count == 0) return s;
  s.mean = 0.5 * (ab.mean + ba.mean);
  s.mean_square = 0.5 * (ab.mean_square + ba.mean_square);
  s.rms = std::sqrt(s.mean_square);
  s.count = ab.count + ba.count;
  return s;
}

// The points within `limit` of an input point; with `distances`, each
// kept point's distance to the nearest input point.
std::vector<K::Point_3> NearData(const std::vector<K::Point_3>& points,
                                 const KdSearch::Tree& kd,
                                 double limit,
                                 std::vector<double>* distances = nullptr) {
  std::vector<K::Point_3> out;
  if (distances) distances->clear();
  for (const auto& p : points) {
    KdSearch search(kd, p, 1);
    if (search.begin()->second > limit * limit) continue;
    out.push_back(p);
    if (distances) distances->push_back(std::sqrt(search.begin()->second));
  }
  return out;
}

// Upper ends of the distance-from-the-data bins of the mesh->GT breakdown,
// as fractions of the near-data limit.
constexpr double kNearBins[] = {0.05, 0.1, 0.25, 0.5, 1.0};
constexpr int kNumNearBins = 5;

// ReadPlyMesh, or for a file it rejects, CGAL's polygon-soup reader with the
// faces that touch a non-finite vertex left out (counted in *dropped).
mesh::Mesh ReadMeshLeniently(const std::string& path, size_t* dropped) {
  *dropped = 0;
  try {
    return mesh::ReadPlyMesh(path);
  } catch (const meshloc::Error& e) {
    std::cerr << "poisson_bench: " << e.what() << "; reading it through CGAL, without non-finite vertices\n";
  }
  std::vector<K::Point_3> points;
  std::vector<std::vector<std::size_t>> polygons;
  if (!CGAL::IO::read_polygon_soup(path, points, polygons)) {
    std::cerr << "poisson_bench: CGAL cannot read " << path << "\n";
    return {};
  }
  mesh::Mesh m;
  for (const auto& p : points) m.positions.emplace_back(p.x(), p.y(), p.z());
  for (const auto& poly : polygons) {
    bool finite = poly.size() == 3;
    for (std::size_t v : poly) finite = finite && v < points.size() && m.positions[v].allFinite();
    if (!finite) {
      ++*dropped;
      continue;
    }
    m.faces.push_back({static_cast<uint32_t>(poly[0]), static_cast<uint32_t>(poly[1]), static_cast<uint32_t>(poly[2])});
  }
  return m;
}

struct Run {
  std::string input, engine;
  int depth = 0;
  bool earlier = false;  // read back from the work folder, not run now
  double wall_s = -1, cpu_s = -1, peak_mb = -1;
  double load = -1;        // 1-minute load average when the run started (-1: not recorded)
  std::string peak_phase;  // the native report's phase during which the peak memory was reached
  size_t vertices = 0, faces = 0;
  double file_mb = 0;
  int reached_depth = -1, tree_depth = -1;  // from the native report (0 or absent: unknown)
  Stats vertex_error;                       // |‖v‖ − 1| over the vertices (sphere only)
  Stats to_gt, gt_to_mesh;                  // surface samples near the data, both directions
  Stats to_gt_whole;                        // mesh -> GT over the whole surface
  // mesh -> GT near the data by the samples' distance from the data
  // (kNearBins): the share of the near samples in each bin and their mean.
  double bin_share[kNumNearBins] = {}, bin_mean[kNumNearBins] = {};
  size_t dropped_faces = 0;          // faces on non-finite vertices (lenient read)
  Stats fit;                         // input points -> mesh
  double unsupported_fraction = -1;  // vertices > 1 % of the diagonal from every point
};

struct Comparison {
  std::string input;
  int depth = 0;
  Stats native_to_colmap, colmap_to_native, symmetric;
  Stats symmetric_near;  // both directions, samples near the data only
  double diagonal = 0;
};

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

constexpr const char* kLoadKey = "Load average (1 min) at start: ";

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

// Wall, CPU (user + sys of the tool and its children) and peak memory from
// /usr/bin/time -v's output.
void ParseTime(const std::string& output, Run* r) {
  r->wall_s = ElapsedSeconds(output);
  r->cpu_s = Field(output, "User time (seconds): ") + Field(output, "System time (seconds): ");
  r->peak_mb = Field(output, "Maximum resident set size (kbytes): ") / 1024.0;
  r->load = Field(output, kLoadKey);
}

// The 1-minute load average, recorded beside every run (the machine is
// shared: CPU times are comparable only at similar load).
double LoadAverage() {
  std::ifstream in("/proc/loadavg");
  double load = -1;
  in >> load;
  return load;
}

// The phase whose end first shows the process's final peak resident memory
// (peak_memory_bytes_after holds the running maximum after each phase).
std::string PeakPhase(const meshloc::Json& report) {
  if (!report.contains("peak_memory_bytes_after") || !report.contains("seconds")) return "";
  const size_t peak = report.value("peak_memory_bytes", size_t{0});
  const auto& after = report["peak_memory_bytes_after"];
  // The phases in the order they ran (the JSON object is sorted by name).
  for (const char* phase : {"setup", "octree", "solve", "extract", "attributes", "trim"}) {
    if (after.contains(phase) && after[phase].get<size_t>() >= peak) return phase;
  }
  return "";
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// "a / b" with 3 significant digits, empty when unmeasured.
std::string Pair(double a, double b) {
  if (a < 0) return "";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.3g / %.3g", a, b);
  return buf;
}

std::string Number(double v, const char* format = "%.3g") {
  if (v < 0) return "";
  char buf[32];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  size_t points = 300000;
  size_t samples = 200000;
  std::vector<int> depths = {8, 10, 12};
  std::vector<std::string> only_inputs;
  fs::path fused, gt;
  std::vector<std::string> engines = {"native", "colmap"};
  int threads = 1;
  int repeat = 1;
  int degree = 2;             // the native engine's B-spline degree (ml-poisson --degree)
  int solver_iterations = 0;  // ml-poisson --solver_iterations for the native engine (0: its default)
  int trim_offset = -1;       // trim both engines' meshes at depth - trim_offset (< 0: no trimming)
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
    else if (a == "--samples")
      samples = std::stoul(value());
    else if (a == "--depths") {
      depths.clear();
      for (const auto& d : Split(value())) depths.push_back(std::stoi(d));
    } else if (a == "--threads")
      threads = std::stoi(value());
    else if (a == "--degree")
      degree = std::stoi(value());
    else if (a == "--solver_iterations")
      solver_iterations = std::stoi(value());
    else if (a == "--trim_offset")
      trim_offset = std::stoi(value());
    else if (a == "--repeat")
      repeat = std::max(1, std::stoi(value()));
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
    else if (a == "--gt")
      gt = value();
    else if (a == "--inputs")
      only_inputs = Split(value());
    else if (a.rfind("--benchmark", 0) == 0)
      continue;  // run_benchmarks.sh's flag
    else {
      std::cerr << "poisson_bench: unknown argument " << a << "\n";
      return 2;
    }
  }
  if (!fused.empty() && gt.empty()) {
    // <dataset>/dense/fused.ply -> <dataset>/gt/scene.ply
    const fs::path guess = fs::absolute(fused).parent_path().parent_path() / "gt" / "scene.ply";
    if (fs::exists(guess)) gt = guess;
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
  std::vector<Comparison> comparisons;
  for (const auto& [label, path] : inputs) {
    const mesh::PointCloud cloud = mesh::ReadPointCloud(path);
    std::vector<K::Point_3> cloud_points;
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = -lo;
    for (const auto& p : cloud.positions) {
      cloud_points.emplace_back(p.x(), p.y(), p.z());
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const double diagonal = (hi - lo).cast<double>().norm();
    const KdSearch::Tree kd(cloud_points.begin(), cloud_points.end());
    // Up to 200 k evenly strided input points for the points -> mesh distance.
    std::vector<K::Point_3> fit_points;
    const size_t stride = std::max<size_t>(1, cloud_points.size() / 200000);
    for (size_t i = 0; i < cloud_points.size(); i += stride) fit_points.push_back(cloud_points[i]);
    // The ground truth: samples on it, and a surface to measure against.
    const bool is_sphere = label == "sphere";
    std::unique_ptr<Surface> gt_surface;
    std::vector<K::Point_3> gt_samples;
    if (is_sphere) {
      std::mt19937_64 rng(7);
      std::normal_distribution<double> gauss(0.0, 1.0);
      for (size_t i = 0; i < samples; ++i) {
        Eigen::Vector3d d(gauss(rng), gauss(rng), gauss(rng));
        d.normalize();
        gt_samples.emplace_back(d.x(), d.y(), d.z());
      }
    } else if (label == "fused" && !gt.empty()) {
      gt_surface = MakeSurface(mesh::ReadMesh(gt.string()));
      if (gt_surface) gt_samples = SampleSurface(*gt_surface, samples, 7);
      std::cerr << "fused: ground truth " << gt.string() << "\n";
    }
    const double near_limit = 0.01 * diagonal;
    const size_t gt_samples_all = gt_samples.size();
    gt_samples = NearData(gt_samples, kd, near_limit);
    if (gt_samples_all > 0)
      std::cerr << label << ": " << gt_samples.size() << " of " << gt_samples_all
                << " ground-truth samples near the data\n";

    for (int depth : depths) {
      std::map<std::string, std::unique_ptr<Surface>> surfaces;
      std::map<std::string, std::vector<K::Point_3>> mesh_samples, near_samples;
      // The selected engines run `repeat` times, interleaved (so both see
      // the same spread of machine load); the run with the least CPU time
      // counts (the outputs are deterministic, so the mesh is the same).
      std::map<std::string, std::string> best_output;
      std::map<std::string, double> best_cpu;
      for (int round = 0; round < repeat; ++round) {
        for (const std::string engine : {"native", "colmap"}) {
          if (std::find(engines.begin(), engines.end(), engine) == engines.end()) continue;
          const fs::path out = work / (label + "_" + engine + "_" + std::to_string(depth) + ".ply");
          std::vector<std::string> cmd = {"/usr/bin/time",
                                          "-v",
                                          (bin / "ml-poisson").string(),
                                          "--quiet",
                                          "--engine",
                                          engine,
                                          "--input",
                                          path,
                                          "--output",
                                          out.string(),
                                          "--depth",
                                          std::to_string(depth),
                                          "--threads",
                                          std::to_string(threads),
                                          "--color",
                                          "0"};
          if (engine == "native") cmd.insert(cmd.end(), {"--degree", std::to_string(degree)});
          if (trim_offset >= 0 && depth - trim_offset > 0) {
            cmd.insert(cmd.end(), {"--trim", std::to_string(depth - trim_offset)});
          }
          if (engine == "native" && solver_iterations > 0) {
            cmd.insert(cmd.end(), {"--solver_iterations", std::to_string(solver_iterations)});
          }
          const double load = LoadAverage();
          meshloc::ProcessResult result = meshloc::RunProcess(cmd);
          if (result.exit_code != 0) {
            std::cerr << "poisson_bench: " << meshloc::CommandLine(cmd) << " failed:\n" << result.output << "\n";
            continue;
          }
          result.output += std::string("\n") + kLoadKey + std::to_string(load) + "\n";
          Run timing;
          ParseTime(result.output, &timing);
          std::cerr << label << " d" << depth << " " << engine << " round " << round + 1 << ": " << timing.cpu_s
                    << " s cpu, load " << load << "\n";
          if (!best_cpu.count(engine) || timing.cpu_s < best_cpu[engine]) {
            best_cpu[engine] = timing.cpu_s;
            best_output[engine] = result.output;
          }
        }
      }
      for (const std::string engine : {"native", "colmap"}) {
        Run r;
        r.input = label;
        r.engine = engine;
        r.depth = depth;
        const fs::path out = work / (label + "_" + engine + "_" + std::to_string(depth) + ".ply");
        const fs::path time_file = out.string() + ".time";
        if (std::find(engines.begin(), engines.end(), engine) != engines.end()) {
          if (!best_output.count(engine)) continue;  // failed
          std::ofstream(time_file) << best_output[engine];
          ParseTime(best_output[engine], &r);
        } else if (fs::exists(out) && fs::exists(time_file)) {
          r.earlier = true;
          ParseTime(ReadText(time_file), &r);
        } else {
          continue;
        }
        const fs::path report = fs::path(out).replace_extension(".json");
        if (fs::exists(report)) {
          const meshloc::Json j = meshloc::ReadJsonFile(report.string());
          r.reached_depth = j.value("reached_depth", -1);
          r.tree_depth = j.value("tree_depth", -1);
          r.peak_phase = PeakPhase(j);
        }
        r.file_mb = static_cast<double>(fs::file_size(out)) / (1024.0 * 1024.0);
        const mesh::Mesh m = ReadMeshLeniently(out.string(), &r.dropped_faces);
        r.vertices = m.NumVertices();
        r.faces = m.NumFaces();
        std::unique_ptr<Surface> surface = MakeSurface(m);
        if (surface) {
          r.fit = DistancesTo(*surface, fit_points);
          const double limit2 = (0.01 * diagonal) * (0.01 * diagonal);
          size_t far = 0;
          for (const auto& p : m.positions) {
            KdSearch search(kd, K::Point_3(p.x(), p.y(), p.z()), 1);
            far += search.begin()->second > limit2;
          }
          r.unsupported_fraction = static_cast<double>(far) / std::max<size_t>(1, m.NumVertices());
          std::vector<K::Point_3> own = SampleSurface(*surface, samples, 11);
          std::vector<double> from_data;
          std::vector<K::Point_3> near = NearData(own, kd, near_limit, &from_data);
          if (is_sphere) {
            auto to_sphere = [](const std::vector<K::Point_3>& points) {
              std::vector<double> s;
              for (const auto& p : points)
                s.push_back(std::abs(std::sqrt(p.x() * p.x() + p.y() * p.y() + p.z() * p.z()) - 1.0));
              return Summarize(std::move(s));
            };
            std::vector<double> e;
            for (const auto& p : m.positions) e.push_back(std::abs(p.cast<double>().norm() - 1.0));
            r.vertex_error = Summarize(std::move(e));
            r.to_gt = to_sphere(near);
            r.to_gt_whole = to_sphere(own);
          } else if (gt_surface) {
            const std::vector<double> to_gt = PointDistancesTo(*gt_surface, near);
            r.to_gt = Summarize(to_gt);
            r.to_gt_whole = DistancesTo(*gt_surface, own);
            double count[kNumNearBins] = {};
            for (size_t i = 0; i < near.size(); ++i) {
              int b = 0;
              while (b + 1 < kNumNearBins && from_data[i] > kNearBins[b] * near_limit) ++b;
              count[b] += 1.0;
              r.bin_mean[b] += to_gt[i];
            }
            for (int b = 0; b < kNumNearBins; ++b) {
              r.bin_share[b] = near.empty() ? 0.0 : count[b] / static_cast<double>(near.size());
              r.bin_mean[b] = count[b] > 0 ? r.bin_mean[b] / count[b] : -1.0;
            }
          }
          if (!gt_samples.empty()) r.gt_to_mesh = DistancesTo(*surface, gt_samples);
          mesh_samples[engine] = std::move(own);
          near_samples[engine] = std::move(near);
          surfaces[engine] = std::move(surface);
        }
        std::cerr << label << " d" << depth << " " << engine << (r.earlier ? " (earlier run)" : "") << ": " << r.wall_s
                  << " s wall, " << r.cpu_s << " s cpu, " << r.peak_mb << " MB, fit " << r.fit.mean << " / "
                  << r.fit.p95 << ", unsupported " << r.unsupported_fraction << ", to GT " << r.to_gt.mean
                  << ", GT to mesh " << r.gt_to_mesh.mean << "\n";
        runs.push_back(std::move(r));
      }
      if (surfaces.count("native") && surfaces.count("colmap")) {
        Comparison c;
        c.input = label;
        c.depth = depth;
        c.diagonal = diagonal;
        c.native_to_colmap = DistancesTo(*surfaces["colmap"], mesh_samples["native"]);
        c.colmap_to_native = DistancesTo(*surfaces["native"], mesh_samples["colmap"]);
        c.symmetric = Symmetric(c.native_to_colmap, c.colmap_to_native);
        c.symmetric_near = Symmetric(DistancesTo(*surfaces["colmap"], near_samples["native"]),
                                     DistancesTo(*surfaces["native"], near_samples["colmap"]));
        std::cerr << label << " d" << depth << " Chamfer native<->colmap: mean " << c.symmetric.mean << ", RMS "
                  << c.symmetric.rms << "\n";
        comparisons.push_back(c);
      }
    }
  }

  std::printf("Cost (wall and CPU s, peak MB: /usr/bin/time -v around ml-poisson; * = read back from --work)\n");
  if (trim_offset >= 0) {
    std::printf("Both engines' meshes trimmed at density depth - %d (ml-poisson --trim)\n", trim_offset);
  }
  std::printf("\n");
  std::printf(
      "| input | depth | engine | wall s | cpu s | peak MB | peak during | vertices | faces | file MB | reached / tree "
      "depth | faces dropped (NaN) | load |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Run& r : runs) {
    std::printf(
        "| %s | %d | %s%s | %.2f | %.2f | %.0f | %s | %zu | %zu | %.1f | %s | %s | %s |\n",
        r.input.c_str(),
        r.depth,
        r.engine.c_str(),
        r.earlier ? "*" : "",
        r.wall_s,
        r.cpu_s,
        r.peak_mb,
        r.peak_phase.c_str(),
        r.vertices,
        r.faces,
        r.file_mb,
        r.reached_depth <= 0 ? "" : (std::to_string(r.reached_depth) + " / " + std::to_string(r.tree_depth)).c_str(),
        r.dropped_faces == 0 ? "" : std::to_string(r.dropped_faces).c_str(),
        Number(r.load, "%.1f").c_str());
  }
  // Native / colmap per input and depth: the goals are CPU <= 0.5 and peak
  // memory <= 1.
  std::printf(
      "\nNative / colmap (CPU time, peak memory)\n\n| input | depth | cpu ratio | peak ratio |\n|---|---|---|---|\n");
  for (const Run& n : runs) {
    if (n.engine != "native") continue;
    for (const Run& c : runs) {
      if (c.engine != "colmap" || c.input != n.input || c.depth != n.depth || c.cpu_s <= 0 || c.peak_mb <= 0) continue;
      std::printf("| %s | %d | %.2f | %.2f |\n", n.input.c_str(), n.depth, n.cpu_s / c.cpu_s, n.peak_mb / c.peak_mb);
    }
  }
  std::printf(
      "\nAccuracy (world units; %zu surface samples per mesh; vertex error = |‖v‖ − 1| on the sphere; "
      "GT distances on the samples within 1 %% of the diagonal of an input point, \"whole\": all samples)\n\n",
      samples);
  std::printf(
      "| input | depth | engine | vertex err mean / p95 | mesh→GT mean / RMS | GT→mesh mean / RMS | mesh↔GT "
      "symmetric mean | mesh→GT whole mean | points→mesh mean / p95 | unsupported vertices |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Run& r : runs) {
    // Accuracy and completeness near the data in one number (the mean of
    // the two directions' means): a surface drawn across a hole raises the
    // first and lowers the second.
    const bool both = r.to_gt.mean >= 0 && r.gt_to_mesh.mean >= 0;
    std::printf("| %s | %d | %s | %s | %s | %s | %s | %s | %s | %s |\n",
                r.input.c_str(),
                r.depth,
                r.engine.c_str(),
                Pair(r.vertex_error.mean, r.vertex_error.p95).c_str(),
                Pair(r.to_gt.mean, r.to_gt.rms).c_str(),
                Pair(r.gt_to_mesh.mean, r.gt_to_mesh.rms).c_str(),
                both ? Number(0.5 * (r.to_gt.mean + r.gt_to_mesh.mean)).c_str() : "",
                Number(r.to_gt_whole.mean).c_str(),
                Pair(r.fit.mean, r.fit.p95).c_str(),
                r.unsupported_fraction < 0 ? "" : (Number(100.0 * r.unsupported_fraction, "%.1f") + " %").c_str());
  }
  // Where the near-data mesh->GT error comes from: a surface drawn across a
  // hole lies far from every point, so an engine that closes more holes
  // (lower GT->mesh) has more of its near samples in the far bins, and its
  // overall mean can be higher while every bin's is lower.
  bool any_bins = false;
  for (const Run& r : runs) any_bins = any_bins || (r.to_gt.mean >= 0 && r.vertex_error.mean < 0);
  if (any_bins) {
    std::printf(
        "\nMesh→GT near the data by the distance of the mesh sample from the nearest input point (fraction of the "
        "near limit, 1 %% of the diagonal): share of the near samples, mean distance to GT\n\n| input | depth | "
        "engine |");
    for (int b = 0; b < kNumNearBins; ++b) std::printf(" ≤ %.2f |", kNearBins[b]);
    std::printf("\n|---|---|---|");
    for (int b = 0; b < kNumNearBins; ++b) std::printf("---|");
    std::printf("\n");
    for (const Run& r : runs) {
      if (r.to_gt.mean < 0 || r.vertex_error.mean >= 0) continue;
      std::printf("| %s | %d | %s |", r.input.c_str(), r.depth, r.engine.c_str());
      for (int b = 0; b < kNumNearBins; ++b) {
        std::printf(" %.1f %%, %s |", 100.0 * r.bin_share[b], Number(r.bin_mean[b]).c_str());
      }
      std::printf("\n");
    }
  }
  std::printf("\nBetween the engines (Chamfer; relative = symmetric RMS / input bounding-box diagonal)\n\n");
  std::printf(
      "| input | depth | native→colmap mean / RMS | colmap→native mean / RMS | symmetric mean / RMS | relative RMS "
      "| near the data: symmetric mean / RMS |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const Comparison& c : comparisons) {
    std::printf("| %s | %d | %s | %s | %s | %s | %s |\n",
                c.input.c_str(),
                c.depth,
                Pair(c.native_to_colmap.mean, c.native_to_colmap.rms).c_str(),
                Pair(c.colmap_to_native.mean, c.colmap_to_native.rms).c_str(),
                Pair(c.symmetric.mean, c.symmetric.rms).c_str(),
                Number(c.symmetric.rms / c.diagonal, "%.2g").c_str(),
                Pair(c.symmetric_near.mean, c.symmetric_near.rms).c_str());
  }
  return 0;
}
