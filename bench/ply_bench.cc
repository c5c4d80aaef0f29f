// PLY throughput: binary read and write of a ~1 GB mesh, big-endian read,
// and ASCII read and write of a ~130 MB mesh. Inputs are generated into
// $TMPDIR (default /tmp) on first use and removed at exit. Every file is
// read right after it was written, so reads come from the page cache: the
// numbers are the parser's throughput, not the disk's. Writes include the
// fsync of AtomicOutputFile::Commit.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "libmesh/ply_io.h"

namespace meshloc::mesh {
namespace {

// A side x side grid on a wavy surface with the attributes PoissonRecon
// writes: positions, normals, colors and a float `density` per vertex;
// faces as triangles. 4096 x 4096 gives 16.8 M vertices (31 bytes each) and
// 33.5 M faces (13 bytes each): a 956 MB binary file.
Mesh MakeGridMesh(int side) {
  Mesh mesh;
  const size_t n = static_cast<size_t>(side) * side;
  mesh.positions.resize(n);
  mesh.normals.resize(n);
  mesh.colors.resize(n);
  std::vector<float>& density = mesh.AddVertexScalar("density");
  density.resize(n);
  for (int r = 0; r < side; ++r) {
    for (int c = 0; c < side; ++c) {
      const size_t i = static_cast<size_t>(r) * side + c;
      const float x = 0.01f * static_cast<float>(c);
      const float y = 0.01f * static_cast<float>(r);
      const float z = 0.1f * std::sin(x) * std::cos(y);
      mesh.positions[i] = {x, y, z};
      mesh.normals[i] = Vec3f(-0.1f * std::cos(x) * std::cos(y), 0.1f * std::sin(x) * std::sin(y), 1.0f).normalized();
      mesh.colors[i] = {static_cast<uint8_t>(c), static_cast<uint8_t>(r), static_cast<uint8_t>(c ^ r)};
      density[i] = 5.0f + z;
    }
  }
  mesh.faces.reserve(2 * static_cast<size_t>(side - 1) * (side - 1));
  for (int r = 0; r + 1 < side; ++r) {
    for (int c = 0; c + 1 < side; ++c) {
      const uint32_t i = static_cast<uint32_t>(r * side + c);
      const uint32_t s = static_cast<uint32_t>(side);
      mesh.faces.push_back({i, i + 1, i + s});
      mesh.faces.push_back({i + 1, i + s + 1, i + s});
    }
  }
  return mesh;
}

// A folder under $TMPDIR (default /tmp) for the generated files, removed
// with everything in it when the process exits.
class BenchFolder {
 public:
  BenchFolder() {
    const char* tmp = std::getenv("TMPDIR");
    path_ = std::filesystem::path(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") /
            ("meshloc_ply_bench_" + std::to_string(::getpid()));
    std::filesystem::create_directories(path_);
  }
  ~BenchFolder() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

const std::filesystem::path& BenchDir() {
  static const BenchFolder folder;
  return folder.path();
}

constexpr int kLargeSide = 4096;   // ~1 GB binary
constexpr int kMediumSide = 2048;  // ~240 MB binary
constexpr int kAsciiSide = 1024;   // ~130 MB ASCII

// Writes the grid mesh of `side` in `format` once and returns its path.
std::string InputFile(int side, PlyFormat format) {
  const auto path = BenchDir() / ("grid_" + std::to_string(side) + "_" + PlyFormatToString(format) + ".ply");
  if (!std::filesystem::exists(path)) WritePlyMesh(MakeGridMesh(side), path.string(), {format});
  return path.string();
}

void ReadMesh(benchmark::State& state, int side, PlyFormat format) {
  const std::string path = InputFile(side, format);
  const auto bytes = static_cast<int64_t>(std::filesystem::file_size(path));
  size_t faces = 0;
  for (auto _ : state) {
    const Mesh mesh = ReadPlyMesh(path);
    faces = mesh.NumFaces();
    benchmark::DoNotOptimize(mesh.positions.data());
  }
  state.SetBytesProcessed(state.iterations() * bytes);
  state.counters["file_MB"] = static_cast<double>(bytes) / 1e6;
  state.counters["faces"] = static_cast<double>(faces);
}

void WriteMesh(benchmark::State& state, int side, PlyFormat format) {
  const Mesh mesh = MakeGridMesh(side);
  const std::string path = (BenchDir() / ("write_" + PlyFormatToString(format) + ".ply")).string();
  for (auto _ : state) WritePlyMesh(mesh, path, {format});
  const auto bytes = static_cast<int64_t>(std::filesystem::file_size(path));
  std::filesystem::remove(path);
  state.SetBytesProcessed(state.iterations() * bytes);
  state.counters["file_MB"] = static_cast<double>(bytes) / 1e6;
}

void BM_ReadBinaryLittleEndian1GB(benchmark::State& state) {
  ReadMesh(state, kLargeSide, PlyFormat::kBinaryLittleEndian);
}
void BM_WriteBinaryLittleEndian1GB(benchmark::State& state) {
  WriteMesh(state, kLargeSide, PlyFormat::kBinaryLittleEndian);
}
void BM_ReadBinaryBigEndian(benchmark::State& state) {
  ReadMesh(state, kMediumSide, PlyFormat::kBinaryBigEndian);
}
void BM_ReadAscii(benchmark::State& state) {
  ReadMesh(state, kAsciiSide, PlyFormat::kAscii);
}
void BM_WriteAscii(benchmark::State& state) {
  WriteMesh(state, kAsciiSide, PlyFormat::kAscii);
}

// Each iteration takes seconds; a few give a stable mean.
BENCHMARK(BM_ReadBinaryLittleEndian1GB)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(BM_WriteBinaryLittleEndian1GB)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);
BENCHMARK(BM_ReadBinaryBigEndian)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(BM_ReadAscii)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(BM_WriteAscii)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

}  // namespace
}  // namespace meshloc::mesh

BENCHMARK_MAIN();
