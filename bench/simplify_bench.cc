// simplify_bench: meshloc's quadric simplifier against meshoptimizer's
// meshopt_simplify, CGAL's edge_collapse (Lindstrom-Turk and Garland-Heckbert
// policies) and OpenMesh's Decimater (quadric + normal flipping), on the same
// inputs and the same face targets; prints a Markdown table of time and the
// symmetric RMS / max distance to the input (libmesh/mesh_distance.h, the
// same samples for every engine).
//
// The engines run in interleaved rounds (one run of each per round, best
// CPU time kept), so that a change of a shared machine's load hits all of
// them alike. Times cover the simplification call only: building CGAL's and OpenMesh's
// half-edge meshes from the indexed mesh, and back, is not counted (meshloc
// and meshoptimizer build their adjacency inside the timed call).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_plane_policies.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/LindstromTurk_cost.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/LindstromTurk_placement.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>
#include <meshoptimizer.h>

#include <CLI/CLI.hpp>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "libmesh/mesh.h"
#include "libmesh/mesh_distance.h"
#include "libmesh/mesh_io.h"
#include "libmesh/simplify.h"
#include "tests/libmesh/simplify_test_shapes.h"

namespace {

using meshloc::mesh::Face;
using meshloc::mesh::Mesh;
using meshloc::mesh::Vec3f;

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
namespace sms = CGAL::Surface_mesh_simplification;
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<>;

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// CPU seconds of the process: on a machine shared with other jobs the wall
// time of a one-thread run mostly measures the others; its CPU time does not.
double CpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// CGAL 5.5's Count_stop_predicate counts edges; this one counts live faces.
struct FaceCountStop {
  size_t target_faces;
  template <typename F, typename Profile>
  bool operator()(const F& /*cost*/, const Profile& profile, size_t /*initial_edges*/, size_t /*edges*/) const {
    return profile.surface_mesh().number_of_faces() <= target_faces;
  }
};

SurfaceMesh ToCgal(const Mesh& m) {
  SurfaceMesh sm;
  std::vector<SurfaceMesh::Vertex_index> v;
  for (const Vec3f& p : m.positions) v.push_back(sm.add_vertex(Kernel::Point_3(p.x(), p.y(), p.z())));
  for (const Face& f : m.faces) sm.add_face(v[f[0]], v[f[1]], v[f[2]]);
  return sm;
}

Mesh FromCgal(SurfaceMesh& sm) {
  sm.collect_garbage();
  Mesh m;
  for (const auto v : sm.vertices()) {
    const auto& p = sm.point(v);
    m.positions.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
  for (const auto f : sm.faces()) {
    Face t{};
    int k = 0;
    for (const auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) t[k++ % 3] = static_cast<uint32_t>(v.idx());
    m.faces.push_back(t);
  }
  return m;
}

struct Run {
  Mesh mesh;
  double seconds = 0;      // wall
  double cpu_seconds = 0;  // process CPU
};

using Engine = std::function<Run(const Mesh&, int64_t target, int threads)>;

// Sweeps of meshloc's final fit (SimplifyOptions::fit_passes), set by --fit_passes.
int g_fit_passes = meshloc::mesh::SimplifyOptions().fit_passes;

Run RunMeshlocWith(meshloc::mesh::SimplifyCost cost, const Mesh& in, int64_t target, int threads) {
  meshloc::mesh::SimplifyOptions options;
  options.cost = cost;
  options.target_faces = target;
  options.fit_passes = g_fit_passes;
  options.num_threads = threads;
  meshloc::mesh::SimplifyReport report;
  Run run;
  const double cpu = CpuSeconds();
  run.mesh = meshloc::mesh::SimplifyMesh(in, options, &report);
  run.cpu_seconds = CpuSeconds() - cpu;
  run.seconds = report.seconds;
  return run;
}

Run RunMeshloc(const Mesh& in, int64_t target, int threads) {
  return RunMeshlocWith(meshloc::mesh::SimplifyCost::kLindstromTurk, in, target, threads);
}

Run RunMeshlocGarlandHeckbert(const Mesh& in, int64_t target, int threads) {
  return RunMeshlocWith(meshloc::mesh::SimplifyCost::kGarlandHeckbert, in, target, threads);
}

Run RunMeshopt(const Mesh& in, int64_t target, int /*threads*/) {
  std::vector<unsigned int> indices(3 * in.NumFaces()), out(3 * in.NumFaces());
  std::copy(&in.faces[0][0], &in.faces[0][0] + indices.size(), indices.begin());
  const auto start = std::chrono::steady_clock::now();
  const double cpu = CpuSeconds();
  // target_error 1 (the whole extent): the face count alone stops it.
  const size_t n = meshopt_simplify(out.data(),
                                    indices.data(),
                                    indices.size(),
                                    &in.positions[0].x(),
                                    in.NumVertices(),
                                    sizeof(Vec3f),
                                    static_cast<size_t>(3 * target),
                                    1.0f,
                                    0,
                                    nullptr);
  Run run;
  run.seconds = Seconds(start);
  run.cpu_seconds = CpuSeconds() - cpu;
  run.mesh.positions = in.positions;
  for (size_t i = 0; i < n; i += 3) run.mesh.faces.push_back({out[i], out[i + 1], out[i + 2]});
  return run;
}

Run RunCgalLindstromTurk(const Mesh& in, int64_t target, int /*threads*/) {
  SurfaceMesh sm = ToCgal(in);
  const auto start = std::chrono::steady_clock::now();
  const double cpu = CpuSeconds();
  sms::edge_collapse(sm,
                     FaceCountStop{static_cast<size_t>(target)},
                     CGAL::parameters::get_cost(sms::LindstromTurk_cost<SurfaceMesh>())
                         .get_placement(sms::LindstromTurk_placement<SurfaceMesh>()));
  Run run;
  run.seconds = Seconds(start);
  run.cpu_seconds = CpuSeconds() - cpu;
  run.mesh = FromCgal(sm);
  return run;
}

Run RunCgalGarlandHeckbert(const Mesh& in, int64_t target, int /*threads*/) {
  SurfaceMesh sm = ToCgal(in);
  const auto start = std::chrono::steady_clock::now();
  const double cpu = CpuSeconds();
  sms::GarlandHeckbert_plane_policies<SurfaceMesh, Kernel> policies(sm);
  sms::edge_collapse(sm,
                     FaceCountStop{static_cast<size_t>(target)},
                     CGAL::parameters::get_cost(policies.get_cost()).get_placement(policies.get_placement()));
  Run run;
  run.seconds = Seconds(start);
  run.cpu_seconds = CpuSeconds() - cpu;
  run.mesh = FromCgal(sm);
  return run;
}

Run RunOpenMesh(const Mesh& in, int64_t target, int /*threads*/) {
  OmMesh om;
  std::vector<OmMesh::VertexHandle> v;
  for (const Vec3f& p : in.positions) v.push_back(om.add_vertex(OmMesh::Point(p.x(), p.y(), p.z())));
  for (const Face& f : in.faces) om.add_face(v[f[0]], v[f[1]], v[f[2]]);
  om.request_face_normals();
  om.update_face_normals();
  const auto start = std::chrono::steady_clock::now();
  const double cpu = CpuSeconds();
  OpenMesh::Decimater::DecimaterT<OmMesh> decimater(om);
  OpenMesh::Decimater::ModQuadricT<OmMesh>::Handle quadric;
  OpenMesh::Decimater::ModNormalFlippingT<OmMesh>::Handle normal_flipping;
  decimater.add(quadric);
  decimater.add(normal_flipping);
  decimater.module(quadric).unset_max_err();
  decimater.initialize();
  decimater.decimate_to_faces(0, static_cast<size_t>(target));
  om.garbage_collection();
  Run run;
  run.seconds = Seconds(start);
  run.cpu_seconds = CpuSeconds() - cpu;
  for (const auto vh : om.vertices()) {
    const auto& p = om.point(vh);
    run.mesh.positions.emplace_back(p[0], p[1], p[2]);
  }
  for (const auto fh : om.faces()) {
    Face t{};
    int k = 0;
    for (const auto vh : om.fv_range(fh)) t[k++ % 3] = static_cast<uint32_t>(vh.idx());
    run.mesh.faces.push_back(t);
  }
  return run;
}

// A bumpy, noisy sphere: the tests' icosphere subdivided `levels` times with
// radial waves and a little deterministic noise (the synthetic input).
Mesh MakeBumpySphere(int levels) {
  Mesh m = meshloc::testing::MakeIcosphere(levels);
  uint64_t state = 12345;
  for (Vec3f& p : m.positions) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    const float noise = (static_cast<float>(state >> 40) / static_cast<float>(1 << 24) - 0.5f) * 2e-3f;
    p *= 1.0f + 0.08f * std::sin(9.0f * p.x()) * std::sin(7.0f * p.y()) + 0.04f * std::cos(13.0f * p.z()) + noise;
  }
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  std::string dragon = std::string(MESHLOC_TESTDATA_DIR) + "/dragon/dragon_vrip.ply";
  if (const char* env = std::getenv("MESHLOC_TESTDATA")) dragon = std::string(env) + "/dragon/dragon_vrip.ply";
  int repeat = 3, slow_repeat = 1, sphere_levels = 7;
  int64_t samples = 1000000;
  std::vector<double> ratios = {0.1, 0.01};
  std::vector<std::string> engines = {"meshoptimizer", "meshloc", "meshloc-gh", "cgal-lt", "cgal-gh", "openmesh"};
  bool no_dragon = false, no_synthetic = false, no_two_threads = false;
  CLI::App app("meshloc's simplifier against meshoptimizer, CGAL and OpenMesh; prints a Markdown table.",
               "simplify_bench");
  app.allow_extras();  // scripts/run_benchmarks.sh passes Google Benchmark flags to every bench
  app.add_option("--dragon", dragon, "the Stanford dragon PLY");
  app.add_option("--repeat", repeat, "runs of meshloc and meshoptimizer (best time kept)")->check(CLI::PositiveNumber);
  app.add_option("--slow_repeat", slow_repeat, "runs of CGAL and OpenMesh (best time kept)")
      ->check(CLI::PositiveNumber);
  app.add_option("--samples", samples, "distance samples on each mesh")->check(CLI::PositiveNumber);
  app.add_option("--ratios", ratios, "face ratios to simplify to");
  app.add_option("--engines", engines, "engines to run")
      ->check(CLI::IsMember({"meshloc", "meshloc-gh", "meshoptimizer", "cgal-lt", "cgal-gh", "openmesh"}));
  app.add_option("--sphere_levels", sphere_levels, "subdivision levels of the synthetic sphere (20 * 4^L faces)");
  app.add_option("--fit_passes", g_fit_passes, "sweeps of meshloc's final fit (0 = none)")->check(CLI::Range(0, 100));
  app.add_flag("--no_dragon", no_dragon, "skip the dragon");
  app.add_flag("--no_synthetic", no_synthetic, "skip the synthetic sphere");
  app.add_flag("--no_two_threads", no_two_threads, "skip meshloc's two-thread runs");
  CLI11_PARSE(app, argc, argv);

  std::vector<std::pair<std::string, Mesh>> inputs;
  if (!no_dragon) inputs.emplace_back("dragon", meshloc::mesh::ReadMesh(dragon));
  if (!no_synthetic) inputs.emplace_back("bumpy sphere", MakeBumpySphere(sphere_levels));
  meshloc::mesh::MeshDistanceOptions distance_options;
  distance_options.num_samples = samples;

  std::printf(
      "| input | engine | faces in -> out | 1 thread wall (s) | 1 thread CPU (s) | 2 threads wall (CPU) (s) | "
      "CPU / meshopt CPU | 2 threads wall / meshopt wall | RMS | max | RMS / diag | max / diag |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& [name, mesh] : inputs) {
    for (double ratio : ratios) {
      const auto target = static_cast<int64_t>(std::llround(ratio * static_cast<double>(mesh.NumFaces())));
      // Each engine's function, whether it runs in parallel, whether it is slow.
      struct Slot {
        std::string name;
        Engine engine;
        bool parallel = false, slow = false;
        Run best;
        double two_threads = std::numeric_limits<double>::infinity(), two_threads_cpu = 0;
      };
      std::vector<Slot> slots;
      for (const std::string& engine_name : engines) {
        Slot slot;
        slot.name = engine_name;
        if (engine_name == "meshloc") {
          slot.engine = RunMeshloc;
          slot.parallel = true;
        } else if (engine_name == "meshloc-gh") {
          slot.engine = RunMeshlocGarlandHeckbert;
          slot.parallel = true;
        } else if (engine_name == "meshoptimizer") {
          slot.engine = RunMeshopt;
        } else if (engine_name == "cgal-lt") {
          slot.engine = RunCgalLindstromTurk;
          slot.slow = true;
        } else if (engine_name == "cgal-gh") {
          slot.engine = RunCgalGarlandHeckbert;
          slot.slow = true;
        } else {
          slot.engine = RunOpenMesh;
          slot.slow = true;
        }
        slot.best.cpu_seconds = std::numeric_limits<double>::infinity();
        slots.push_back(std::move(slot));
      }
      // Rounds of one run per engine, so that a change of the machine's load
      // hits every engine alike; the best CPU time of the rounds is kept.
      // Two threads: the best wall time, and that run's process CPU time (on
      // a shared machine a wall time near the CPU time means the second
      // thread found no free core).
      for (int round = 0; round < std::max(repeat, slow_repeat); ++round) {
        for (Slot& slot : slots) {
          if (round >= (slot.slow ? slow_repeat : repeat)) continue;
          Run run = slot.engine(mesh, target, 1);
          if (run.cpu_seconds < slot.best.cpu_seconds) slot.best = std::move(run);
          if (slot.parallel && !no_two_threads) {
            const Run two = slot.engine(mesh, target, 2);
            if (two.seconds < slot.two_threads) {
              slot.two_threads = two.seconds;
              slot.two_threads_cpu = two.cpu_seconds;
            }
          }
        }
      }
      // The ratios refer to meshoptimizer's one-thread run (CPU and wall time
      // of its best round), wherever it is in --engines.
      double meshopt_seconds = 0, meshopt_wall = 0;
      for (const Slot& slot : slots) {
        if (slot.name == "meshoptimizer") {
          meshopt_seconds = slot.best.cpu_seconds;
          meshopt_wall = slot.best.seconds;
        }
      }
      for (Slot& slot : slots) {
        const std::string& engine_name = slot.name;
        const bool parallel = slot.parallel;
        const Run& best = slot.best;
        const double two_threads = slot.two_threads, two_threads_cpu = slot.two_threads_cpu;
        const meshloc::mesh::MeshDistance d = meshloc::mesh::MeasureMeshDistance(mesh, best.mesh, distance_options);
        char ratio_text[32] = "";
        if (meshopt_seconds > 0)
          std::snprintf(ratio_text, sizeof(ratio_text), "%.2fx", best.cpu_seconds / meshopt_seconds);
        char two_text[32] = "", two_ratio_text[32] = "";
        if (parallel && !no_two_threads) {
          std::snprintf(two_text, sizeof(two_text), "%.3f (CPU %.3f)", two_threads, two_threads_cpu);
          if (meshopt_wall > 0)
            std::snprintf(two_ratio_text, sizeof(two_ratio_text), "%.2fx", two_threads / meshopt_wall);
        }
        std::printf("| %s | %s | %zu -> %zu | %.3f | %.3f | %s | %s | %s | %.3g | %.3g | %.3g | %.3g |\n",
                    name.c_str(),
                    engine_name.c_str(),
                    mesh.NumFaces(),
                    best.mesh.NumFaces(),
                    best.seconds,
                    best.cpu_seconds,
                    two_text,
                    ratio_text,
                    two_ratio_text,
                    d.rms,
                    d.max,
                    d.rms_relative,
                    d.max_relative);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
