#include "libmesh/poisson.h"

#include <sys/resource.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <sstream>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"
#include "libmesh/mesh_io.h"
#include "libmesh/ply_io.h"
#include "libmesh/poisson_extract.h"
#include "libmesh/poisson_octree.h"
#include "libmesh/poisson_solver.h"
#include "libmesh/subprocess.h"

namespace meshloc::mesh {
namespace {

namespace pr = poisson;
using Vec3d = Eigen::Vector3d;

class PhaseTimer {
 public:
  explicit PhaseTimer(PoissonReport* report) : report_(report), start_(Clock::now()), phase_start_(start_) {}
  void Phase(const std::string& name) {
    const auto now = Clock::now();
    report_->seconds.emplace_back(name, std::chrono::duration<double>(now - phase_start_).count());
    report_->peak_memory_after.emplace_back(name, PeakMemoryBytes());
    phase_start_ = now;
  }
  void Total() { report_->seconds.emplace_back("total", std::chrono::duration<double>(Clock::now() - start_).count()); }

 private:
  using Clock = std::chrono::steady_clock;
  PoissonReport* report_;
  Clock::time_point start_, phase_start_;
};

// Per-depth sample colours splatted trilinearly into the corners of the
// nodes each sample passes through: the count (the colours' weight) and the
// colour sums.
struct CornerSplats {
  std::vector<std::vector<float>> count;
  std::vector<std::vector<Eigen::Vector3f>> color;
};

CornerSplats SplatColors(const pr::Octree& tree, const pr::Samples& samples, const std::vector<Rgb8>& colors) {
  CornerSplats splats;
  const int max_depth = tree.max_depth;
  splats.count.resize(max_depth + 1);
  splats.color.resize(max_depth + 1);
  for (int d = 0; d <= max_depth; ++d) {
    splats.count[d].assign(tree.levels[d].corner_keys.size(), 0.0f);
    splats.color[d].assign(tree.levels[d].corner_keys.size(), Eigen::Vector3f::Zero());
  }
  // Serial: a fixed summation order, independent of the thread count.
  std::array<int32_t, pr::kMaxDepth + 1> path;
  for (size_t s = 0; s < samples.positions.size(); ++s) {
    const Vec3d& p = samples.positions[s];
    const Eigen::Vector3f color(colors[s][0], colors[s][1], colors[s][2]);
    const int leaf = tree.Descend(p, &path);
    for (int d = 0; d <= leaf; ++d) {
      const auto cell = pr::CellOf(p, d);
      const auto corners = tree.levels[d].NodeCorners(path[d]);
      double weights[8];
      pr::CornerWeights(p, cell, d, weights);
      for (int i = 0; i < 8; ++i) {
        const float w = static_cast<float>(weights[i]);
        splats.count[d][corners[i]] += w;
        splats.color[d][corners[i]] += w * color;
      }
    }
  }
  return splats;
}

}  // namespace

std::string PoissonEngineToString(PoissonEngine engine) {
  return engine == PoissonEngine::kNative ? "native" : "colmap";
}

PoissonEngine PoissonEngineFromString(const std::string& name) {
  if (name == "native") return PoissonEngine::kNative;
  if (name == "colmap") return PoissonEngine::kColmap;
  throw Error({"", -1, "engine"}, "unknown Poisson engine '" + name + "' (expected native or colmap)");
}

void PoissonOptions::Check() const {
  ThrowUnless(
      depth >= 1 && depth <= pr::kMaxDepth, {"", -1, "depth"}, "must be in [1, 16], got " + std::to_string(depth));
  ThrowUnless(full_depth >= 0 && full_depth <= depth, {"", -1, "full_depth"}, "must be in [0, depth]");
  ThrowUnless(std::isfinite(point_weight) && point_weight >= 0.0, {"", -1, "point_weight"}, "must be >= 0");
  ThrowUnless(std::isfinite(samples_per_node) && samples_per_node >= 1.0, {"", -1, "samples_per_node"}, "must be >= 1");
  ThrowUnless(std::isfinite(scale) && scale >= 1.0, {"", -1, "scale"}, "must be >= 1");
  ThrowUnless(std::isfinite(color) && color >= 0.0, {"", -1, "color"}, "must be >= 0");
  ThrowUnless(std::isfinite(trim) && trim >= 0.0 && trim < 17.0, {"", -1, "trim"}, "must be in [0, 17)");
  ThrowUnless(
      island_area_fraction >= 0.0 && island_area_fraction < 1.0, {"", -1, "island_area_fraction"}, "must be in [0, 1)");
  ThrowUnless(max_solver_iterations >= 0, {"", -1, "max_solver_iterations"}, "must be >= 0 (0 = the degree's default)");
  ThrowUnless(solver_tolerance > 0.0 && solver_tolerance < 1.0, {"", -1, "solver_tolerance"}, "must be in (0, 1)");
  ThrowUnless(degree == 1 || degree == 2, {"", -1, "degree"}, "must be 1 or 2, got " + std::to_string(degree));
  ThrowUnless(num_threads >= 0, {"", -1, "num_threads"}, "must be >= 0 (0 = all cores)");
  ThrowUnless(!colmap_path.empty(), {"", -1, "colmap_path"}, "must not be empty");
}

Json PoissonReport::ToJson() const {
  Json seconds_json = Json::object();
  for (const auto& [name, s] : seconds) seconds_json[name] = s;
  Json peak_after = Json::object();
  for (const auto& [name, bytes] : peak_memory_after) peak_after[name] = bytes;
  return Json{{"engine", engine},
              {"degree", degree},
              {"input_points", input_points},
              {"skipped_normals", skipped_normals},
              {"used_points", used_points},
              {"requested_depth", requested_depth},
              {"reached_depth", reached_depth},
              {"tree_depth", tree_depth},
              {"nodes_per_depth", nodes_per_depth},
              {"tree_memory_bytes", tree_memory_bytes},
              {"unknowns_per_depth", unknowns_per_depth},
              {"solver_iterations_per_depth", iterations_per_depth},
              {"initial_residual_per_depth", initial_residual_per_depth},
              {"final_residual_per_depth", final_residual_per_depth},
              {"iso_value", iso_value},
              {"vertices_before_trim", vertices_before_trim},
              {"faces_before_trim", faces_before_trim},
              {"vertices", vertices},
              {"faces", faces},
              {"trim", trim.ToJson()},
              {"seconds", seconds_json},
              {"peak_memory_bytes", peak_memory_bytes},
              {"peak_memory_bytes_after", peak_after}};
}

size_t PeakMemoryBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<size_t>(usage.ru_maxrss) * 1024;
}

Mesh ReconstructPoisson(const PointCloud& cloud,
                        const PoissonOptions& options,
                        PoissonReport* report,
                        const std::string& source) {
  options.Check();
  PoissonReport local;
  PoissonReport& rep = report ? *report : local;
  rep = PoissonReport{};
  rep.engine = "native";
  rep.degree = options.degree;
  rep.input_points = cloud.NumPoints();
  rep.requested_depth = options.depth;
  ThrowUnless(cloud.NumPoints() > 0, {source, -1, ""}, "the point cloud is empty");
  ThrowUnless(cloud.HasNormals(),
              {source, -1, "property 'nx'"},
              "the points have no normals (nx ny nz); estimate them first (ml-poisson --estimate_normals K)");
  ThrowUnless(cloud.normals.size() == cloud.NumPoints(), {source, -1, "normals"}, "one normal per point expected");

  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  Mesh result;
  arena.execute([&] {
    PhaseTimer timer(&rep);
    // Samples with a usable normal; positions mapped into the unit cube.
    std::vector<size_t> used;
    used.reserve(cloud.NumPoints());
    for (size_t i = 0; i < cloud.NumPoints(); ++i) {
      const Vec3f& p = cloud.positions[i];
      const Vec3f& n = cloud.normals[i];
      const bool finite = p.allFinite() && n.allFinite();
      if (!finite || !(n.squaredNorm() > 0.0f)) {
        ++rep.skipped_normals;
        continue;
      }
      used.push_back(i);
    }
    rep.used_points = used.size();
    ThrowUnless(!used.empty(), {source, -1, "normals"}, "no point has a usable (non-zero, finite) normal");
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = Eigen::Vector3d::Constant(-INFINITY);
    for (size_t i : used) {
      lo = lo.cwiseMin(cloud.positions[i].cast<double>());
      hi = hi.cwiseMax(cloud.positions[i].cast<double>());
    }
    const double extent = (hi - lo).maxCoeff();
    ThrowUnless(extent > 0.0 && std::isfinite(extent),
                {source, -1, ""},
                "the points span no volume (all " + std::to_string(used.size()) + " usable points coincide)");
    const double side = extent * options.scale;
    const Eigen::Vector3d origin = 0.5 * (lo + hi) - Eigen::Vector3d::Constant(0.5 * side);
    pr::Samples samples;
    const size_t ns = used.size();
    samples.positions.resize(ns);
    samples.normals.resize(ns);
    tbb::parallel_for(size_t{0}, ns, [&](size_t s) {
      samples.positions[s] = (cloud.positions[used[s]].cast<double>() - origin) / side;
      samples.normals[s] = cloud.normals[used[s]].cast<double>().normalized();
    });

    // Samples in the Morton order of their finest cells, then each one's
    // splat depth and area from a smooth density estimate
    // (pr::EstimateSplatDepths).
    const int max_depth = options.depth;
    std::vector<uint64_t> keys(ns);
    tbb::parallel_for(size_t{0}, ns, [&](size_t s) {
      const auto c = pr::CellOf(samples.positions[s], max_depth);
      keys[s] = pr::MortonEncode(c[0], c[1], c[2]);
    });
    std::vector<uint32_t> order(ns);
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return keys[a] < keys[b]; });
    // From here on the samples are in this (Morton) order: every later pass
    // over them (the tree build, the splats, the solver's per-sample loops)
    // then walks the tree's nodes in order instead of at random (fused.ply
    // at depth 8: 3.58 -> 2.78 s CPU together with the solver's cheaper
    // powers of two). Sums over the samples change at rounding level only.
    // One array at a time, so the extra memory is one array, not four.
    const auto permute = [&](auto* values) {
      std::remove_reference_t<decltype(*values)> sorted(ns);
      for (size_t s = 0; s < ns; ++s) sorted[s] = (*values)[order[s]];
      values->swap(sorted);
    };
    permute(&used);
    permute(&samples.positions);
    permute(&samples.normals);
    std::vector<uint64_t>().swap(keys);
    pr::EstimateSplatDepths(samples.positions, max_depth, options.samples_per_node, &samples.depths, &samples.areas);
    int reached = 0;
    for (int d : samples.depths) reached = std::max(reached, d);
    rep.reached_depth = reached;
    // Every region refines to the depth its samples support: the tree goes
    // as deep as the deepest sample (and at least to full_depth), and the
    // extraction works on the adaptive leaves (poisson_extract.h), so a few
    // deep samples refine only their own neighbourhood.
    const int tree_depth = std::max(reached, std::min(options.full_depth, max_depth));
    rep.tree_depth = tree_depth;
    timer.Phase("setup");

    pr::Octree tree = pr::BuildOctree(samples.positions, samples.depths, tree_depth, options.full_depth);
    for (const auto& level : tree.levels) rep.nodes_per_depth.push_back(level.keys.size());
    rep.tree_memory_bytes = tree.MemoryBytes();
    timer.Phase("octree");

    pr::SolverOptions solver_options;
    solver_options.point_weight = options.point_weight;
    solver_options.samples_per_node = options.samples_per_node;
    solver_options.max_iterations =
        options.max_solver_iterations > 0 ? options.max_solver_iterations : (options.degree == 2 ? 8 : 40);
    solver_options.tolerance = options.solver_tolerance;
    solver_options.full_depth = options.full_depth;
    solver_options.degree = options.degree;
    std::vector<pr::LevelReport> levels;
    pr::Solution solution = pr::SolveScreenedPoisson(tree, samples, solver_options, &levels);
    for (const auto& l : levels) {
      rep.unknowns_per_depth.push_back(l.unknowns);
      rep.iterations_per_depth.push_back(l.iterations);
      rep.initial_residual_per_depth.push_back(l.initial_residual);
      rep.final_residual_per_depth.push_back(l.final_residual);
    }
    // Iso-value: the area-weighted mean of the implicit function at the
    // samples (KH06 sec. 4.3), the same quadrature of the surface as the
    // screening's (poisson_solver.h). The plain mean over the samples (as
    // PoissonRecon averages) was measured with both screenings: with
    // equal screening weights it undid part of their bias (dense samples
    // set the level: fused d10 mesh->GT near the data 0.187 -> 0.161 m, but
    // GT->mesh 1.25 -> 1.64 m); with area-weighted screening the area mean
    // is better on every accuracy row (fused d10 0.184 -> 0.172 m near the
    // data, GT->mesh 0.366 -> 0.340 m; building d8 points->mesh 0.0640 ->
    // 0.0637), the points->mesh fit of fused slightly worse (0.0353 ->
    // 0.0393, COLMAP 0.065). (Degree 2: the solve evaluated f at every
    // sample's leaf already.)
    std::vector<double> at_samples(ns);
    tbb::parallel_for(size_t{0}, ns, [&](size_t s) {
      const double f =
          solution.degree == 2 ? solution.at_samples[s] : pr::EvaluateImplicit(tree, solution, samples.positions[s]);
      at_samples[s] = f * samples.areas[s];
    });
    std::vector<double>().swap(solution.at_samples);
    double weighted = 0.0, total_area = 0.0;
    for (size_t s = 0; s < ns; ++s) {
      weighted += at_samples[s];
      total_area += samples.areas[s];
    }
    rep.iso_value = weighted / total_area;
    timer.Phase("solve");

    std::vector<Vec3d> unit_positions;
    pr::ExtractReport extract_report;
    ExtractIsoSurface(
        tree, solution, samples.positions, rep.iso_value, &unit_positions, &result.faces, &extract_report);
    timer.Phase("extract");

    // The vertices in world units, and their density: the depth the
    // samples around the vertex support, the samples' own estimate
    // (pr::EstimateDensityDepths) evaluated there, as PoissonRecon's
    // --density. (Before, the finest depth whose trilinearly splatted count
    // at the vertex reached samples_per_node: a count over one cell, which
    // dropped in every small gap of an MVS cloud; at depth 12 on fused.ply
    // with --trim 9 it cut 1 754 islands and kept less of the sampled
    // surface than COLMAP, see docs/POISSON.md.)
    const size_t nv = unit_positions.size();
    result.positions.resize(nv);
    tbb::parallel_for(
        size_t{0}, nv, [&](size_t v) { result.positions[v] = (origin + side * unit_positions[v]).cast<float>(); });
    {
      const std::vector<double> depth =
          pr::EstimateDensityDepths(samples.positions, max_depth, options.samples_per_node, unit_positions);
      std::vector<float>& density = result.AddVertexScalar("density");
      density.resize(nv);
      for (size_t v = 0; v < nv; ++v) density[v] = static_cast<float>(std::max(0.0, depth[v]));
    }
    // Colours: splatted at every depth, blended with weight color^depth.
    CornerSplats splats;
    if (cloud.HasColors() && options.color > 0.0) {
      std::vector<Rgb8> used_colors(ns);
      for (size_t s = 0; s < ns; ++s) used_colors[s] = cloud.colors[used[s]];
      splats = SplatColors(tree, samples, used_colors);
      result.colors.resize(nv);
      tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
        const Vec3d& p = unit_positions[v];
        std::array<int32_t, pr::kMaxDepth + 1> path;
        const int leaf = tree.Descend(p, &path);
        Eigen::Vector3d color_sum = Eigen::Vector3d::Zero();
        double color_weight = 0.0;
        for (int d = 0; d <= leaf; ++d) {
          const auto cell = pr::CellOf(p, d);
          const auto corners = tree.levels[d].NodeCorners(path[d]);
          double count = 0.0;
          Eigen::Vector3d color = Eigen::Vector3d::Zero();
          double weights[8];
          pr::CornerWeights(p, cell, d, weights);
          for (int i = 0; i < 8; ++i) {
            const double w = weights[i];
            count += w * splats.count[d][corners[i]];
            color += w * splats.color[d][corners[i]].cast<double>();
          }
          if (count > 0.0) {
            const double pull = std::pow(options.color, d);
            color_sum += pull * color;
            color_weight += pull * count;
          }
        }
        const Eigen::Vector3d c =
            color_weight > 0.0 ? Eigen::Vector3d(color_sum / color_weight) : Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k) result.colors[v][k] = static_cast<uint8_t>(std::clamp(std::lround(c[k]), 0L, 255L));
      });
    }
    rep.vertices_before_trim = result.NumVertices();
    rep.faces_before_trim = result.NumFaces();
    timer.Phase("attributes");
    // The trim copies the mesh; the tree, the solution, the splats and the
    // samples are not needed any more, so they go first (p11 with trim 7:
    // peak 1109 -> 913 MB).
    tree = pr::Octree{};
    solution = pr::Solution{};
    splats = CornerSplats{};
    samples = pr::Samples{};
    std::vector<Vec3d>().swap(unit_positions);

    if (options.trim > 0.0) {
      SurfaceTrimOptions trim_options;
      trim_options.threshold = options.trim;
      trim_options.island_area_fraction = options.island_area_fraction;
      result = TrimSurface(result, trim_options, &rep.trim, source);
    } else {
      rep.trim.vertices_before = rep.trim.vertices_after = result.NumVertices();
      rep.trim.faces_before = rep.trim.faces_after = result.NumFaces();
    }
    timer.Phase("trim");
    timer.Total();
  });
  rep.vertices = result.NumVertices();
  rep.faces = result.NumFaces();
  rep.peak_memory_bytes = PeakMemoryBytes();
  return result;
}

void RunColmapPoisson(const std::string& input_path,
                      const std::string& output_path,
                      const PoissonOptions& options,
                      PoissonReport* report) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  // PoissonRecon inside COLMAP reads binary or ASCII PLY only, and demands
  // red/green/blue when colours are requested: other formats go through a
  // temporary PLY beside the output, and colours are switched off for
  // points without them.
  std::string ply_input = input_path;
  std::filesystem::path temp_input;
  bool has_normals = false, has_colors = false;
  if (std::filesystem::path(input_path).extension() != ".ply") {
    const PointCloud cloud = ReadPointCloud(input_path);
    has_normals = cloud.HasNormals();
    has_colors = cloud.HasColors();
    ThrowUnless(
        has_normals, {input_path, -1, "normals"}, "the points have no normals, which colmap poisson_mesher needs");
    const std::filesystem::path out(output_path);
    temp_input = out.parent_path() / ("." + out.stem().string() + ".colmap-input.ply");
    WritePlyPointCloud(cloud, temp_input.string());
    ply_input = temp_input.string();
  } else {
    const PlyHeader header = ReadPlyHeader(input_path);
    for (const auto& element : header.elements) {
      if (element.name != "vertex") continue;
      for (const auto& p : element.properties) {
        has_normals = has_normals || p.name == "nx";
        has_colors = has_colors || p.name == "red";
      }
    }
    ThrowUnless(has_normals,
                {input_path, -1, "property 'nx'"},
                "the points have no normals (nx ny nz), which colmap poisson_mesher needs");
  }
  struct RemoveTemp {
    std::filesystem::path path;
    ~RemoveTemp() {
      std::error_code ec;
      if (!path.empty()) std::filesystem::remove(path, ec);
    }
  } remove_temp{temp_input};
  auto format = [](double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  };
  WriteFileAtomicWith(output_path, [&](const std::filesystem::path& temp_path) {
    const std::vector<std::string> argv = {options.colmap_path,
                                           "poisson_mesher",
                                           "--input_path",
                                           ply_input,
                                           "--output_path",
                                           temp_path.string(),
                                           "--PoissonMeshing.depth",
                                           std::to_string(options.depth),
                                           "--PoissonMeshing.trim",
                                           format(options.trim),
                                           "--PoissonMeshing.point_weight",
                                           format(options.point_weight),
                                           "--PoissonMeshing.color",
                                           format(has_colors ? options.color : 0.0),
                                           "--PoissonMeshing.num_threads",
                                           std::to_string(options.num_threads > 0 ? options.num_threads : -1)};
    const ProcessResult result = RunProcessOrThrow(argv, "colmap poisson_mesher on " + input_path);
    // colmap reports some failures (unreadable PLY) on stderr with exit 0.
    const std::string tail =
        result.output.size() > 400 ? result.output.substr(result.output.size() - 400) : result.output;
    ThrowUnless(std::filesystem::exists(temp_path),
                {input_path, -1, ""},
                "colmap poisson_mesher wrote no mesh; its output ends: " + tail);
  });
  if (report != nullptr) {
    *report = PoissonReport{};
    report->engine = "colmap";
    report->requested_depth = options.depth;
    const PlyHeader out = ReadPlyHeader(output_path);
    for (const auto& element : out.elements) {
      if (element.name == "vertex") report->vertices = element.count;
      if (element.name == "face") report->faces = element.count;
    }
    report->seconds.emplace_back("colmap",
                                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    // The child's peak: getrusage of the waited-for children.
    rusage usage{};
    getrusage(RUSAGE_CHILDREN, &usage);
    report->peak_memory_bytes = static_cast<size_t>(usage.ru_maxrss) * 1024;
  }
}

}  // namespace meshloc::mesh
