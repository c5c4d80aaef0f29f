#include "librender/render_cache.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>

#include "libmesh/colmap_model.h"
#include "libmesh/depth_map_io.h"
#include "libmesh/error.h"
#include "libmesh/hash.h"
#include "libmesh/image_io.h"
#include "libmesh/logging.h"
#include "libmesh/mesh_io.h"
#include "libmesh/version.h"

namespace meshloc::render {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

struct ManifestEntry {
  std::string key;
  std::string file_hash;
};

// Every entry of every manifest*.json in `dir`; unreadable manifests are
// skipped with a warning (their products are then rendered again).
std::multimap<std::string, ManifestEntry> ReadManifests(const fs::path& dir) {
  std::multimap<std::string, ManifestEntry> entries;
  if (!fs::is_directory(dir)) return entries;
  for (const auto& file : fs::directory_iterator(dir)) {
    const std::string name = file.path().filename().string();
    if (!file.is_regular_file() || name.rfind("manifest", 0) != 0 || file.path().extension() != ".json") continue;
    try {
      const Json manifest = ReadJsonFile(file.path().string());
      for (const auto& [product, entry] : manifest.at("products").items()) {
        entries.emplace(product,
                        ManifestEntry{entry.at("key").get<std::string>(), entry.at("file_hash").get<std::string>()});
      }
    } catch (const std::exception& e) {
      spdlog::warn("ignoring unreadable render manifest {}: {}", file.path().string(), e.what());
    }
  }
  return entries;
}

std::vector<std::string> ReadImageList(const std::string& path) {
  std::ifstream in(path);
  ThrowUnless(in.good(), {path}, "cannot open the image list");
  std::vector<std::string> names;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream tokens(line);
    std::string name;
    if (!(tokens >> name) || name[0] == '#') continue;
    names.push_back(name);
  }
  return names;
}

}  // namespace

std::string ShardSuffix(const RenderJobOptions& options) {
  if (options.shard_count == 1) return "";
  return "-" + std::to_string(options.shard_index) + "-of-" + std::to_string(options.shard_count);
}

void RenderJobOptions::Check() const {
  ThrowUnless(!mesh_path.empty(), {"", -1, "mesh"}, "no mesh given");
  ThrowUnless(!model_path.empty(), {"", -1, "model"}, "no COLMAP model given");
  ThrowUnless(!output_dir.empty(), {"", -1, "output"}, "no output folder given");
  ThrowUnless(shard_count >= 1, {"", -1, "shard"}, "shard count must be >= 1");
  ThrowUnless(shard_index >= 0 && shard_index < shard_count,
              {"", -1, "shard"},
              "shard index must be in [0, " + std::to_string(shard_count) + ")");
  ThrowUnless(manifest_flush_images >= 1, {"", -1, "manifest_flush_images"}, "must be >= 1");
  ParseRenderStyles(styles);
  render.Check();
  scene.Check();
}

Json RenderJobReport::ToJson() const {
  Json shade = Json::object();
  for (const auto& [style, seconds] : shade_cpu_seconds_per_image) shade[style] = seconds;
  return Json{{"images_in_shard", images_in_shard},
              {"images_rendered", images_rendered},
              {"products_rendered", products_rendered},
              {"products_skipped", products_skipped},
              {"rays", rays},
              {"hits", hits},
              {"mesh_load_seconds", mesh_load_seconds},
              {"bvh_build_seconds", bvh_build_seconds},
              {"render_seconds", render_seconds},
              {"write_seconds", write_seconds},
              {"seconds", seconds},
              {"rays_per_second", render_seconds > 0 ? static_cast<double>(rays) / render_seconds : 0.0},
              {"images_per_second", seconds > 0 ? static_cast<double>(images_rendered) / seconds : 0.0},
              {"shade_cpu_seconds_per_image", shade},
              {"scene", scene}};
}

Json RenderStyleOptionsJson(RenderStyle style, const RenderOptions& options) {
  Json json{{"max_side", options.max_side}};
  auto bg = Json::array({options.background[0], options.background[1], options.background[2]});
  switch (style) {
    case RenderStyle::kDepth:
    case RenderStyle::kMask:
      break;
    case RenderStyle::kNormal:
      json["background"] = bg;
      break;
    case RenderStyle::kColored:
    case RenderStyle::kAo:
      json["background"] = bg;
      json["spp"] = options.spp;
      break;
    case RenderStyle::kTextured:
      json["background"] = bg;
      json["spp"] = options.spp;
      json["untextured_color"] =
          Json::array({options.untextured_color[0], options.untextured_color[1], options.untextured_color[2]});
      break;
    case RenderStyle::kTricolor:
      json["background"] = bg;
      json["spp"] = options.spp;
      json["tricolor"] = options.tricolor.ToJson();
      break;
  }
  return json;
}

std::string ProductPath(const std::string& image_name, RenderStyle style) {
  if (style == RenderStyle::kDepth) return image_name + ".depth.exr";
  return image_name + "." + RenderStyleToString(style) + ".png";
}

RenderJobReport RunRenderJob(const RenderJobOptions& options, const ProgressCallback& progress) {
  const auto start = Clock::now();
  options.Check();
  const std::vector<RenderStyle> styles = ParseRenderStyles(options.styles);
  const fs::path out_dir(options.output_dir);
  RenderJobReport report;

  const mesh::ColmapModel model = mesh::ReadColmapModel(options.model_path);
  std::vector<const mesh::ColmapImage*> images;
  if (options.image_list.empty()) {
    for (const auto& [id, image] : model.images) images.push_back(&image);
  } else {
    const auto ids = model.ImageIdsByName();
    const std::vector<std::string> names = ReadImageList(options.image_list);
    for (size_t i = 0; i < names.size(); ++i) {
      const auto it = ids.find(names[i]);
      ThrowUnless(it != ids.end(),
                  {options.image_list, -1, "image '" + names[i] + "'"},
                  "is not in the COLMAP model " + options.model_path);
      images.push_back(&model.images.at(it->second));
    }
  }
  std::sort(images.begin(), images.end(), [](auto* a, auto* b) { return a->name < b->name; });
  images.erase(std::unique(images.begin(), images.end()), images.end());
  std::vector<const mesh::ColmapImage*> shard;
  for (size_t i = options.shard_index; i < images.size(); i += options.shard_count) shard.push_back(images[i]);
  report.images_in_shard = shard.size();

  const std::string mesh_hash = HashFile(options.mesh_path);
  // The mesh is read only when some product is stale, so a run with nothing
  // to do costs a hash of the mesh file; textured products also key on the
  // texture files, whose names come from the mesh, so they read it up front.
  const bool wants_textured = std::find(styles.begin(), styles.end(), RenderStyle::kTextured) != styles.end();

  std::unique_ptr<mesh::Mesh> mesh_data;
  std::unique_ptr<Scene> scene;
  std::unique_ptr<Renderer> renderer;
  Json texture_hashes = Json::array();
  auto load_mesh = [&] {
    if (mesh_data) return;
    const auto t0 = Clock::now();
    mesh_data = std::make_unique<mesh::Mesh>(mesh::ReadMesh(options.mesh_path));
    PadPositionsForSharing(mesh_data.get());
    report.mesh_load_seconds = SecondsSince(t0);
    scene = std::make_unique<Scene>(*mesh_data, options.scene, options.mesh_path);
    report.bvh_build_seconds = scene->build_seconds();
    report.scene = scene->ReportJson();
    std::vector<MipTexture> textures;
    if (wants_textured) {
      textures = LoadTextures(*mesh_data, fs::path(options.mesh_path).parent_path().string());
    }
    renderer = std::make_unique<Renderer>(*scene, std::move(textures));
    for (RenderStyle style : styles) renderer->CheckStyle(style);
  };
  if (wants_textured) {
    load_mesh();
    const fs::path base = fs::path(options.mesh_path).parent_path();
    for (const auto& ref : mesh_data->textures) {
      fs::path p(ref.path);
      if (p.is_relative()) p = base / p;
      texture_hashes.push_back(HashFile(p.string()));
    }
  }

  fs::create_directories(out_dir);
  const std::multimap<std::string, ManifestEntry> previous = ReadManifests(out_dir);
  const fs::path manifest_path = out_dir / ("manifest" + ShardSuffix(options) + ".json");
  // The manifest is the folder's "done" file (the pipeline's make target),
  // so it is written last, after the report; the checkpoints written during
  // the run go to a separate file that lookups read too (it starts with
  // "manifest" and ends in .json) but make does not take as complete. A run
  // killed after a checkpoint, or between the manifest and the report, used
  // to leave a manifest.json that the next make took as done (the smoke
  // test's kill caught it without report.json).
  const fs::path checkpoint_path = out_dir / ("manifest" + ShardSuffix(options) + ".partial.json");
  // This shard's manifest keeps its earlier entries (images outside this
  // run's selection stay valid) and gains every product checked or rendered.
  Json products = Json::object();
  if (fs::exists(manifest_path)) {
    try {
      products = ReadJsonFile(manifest_path.string()).at("products");
    } catch (const std::exception&) {
      products = Json::object();
    }
  }
  auto write_manifest = [&](const fs::path& path) {
    Json manifest{{"tool", "ml-render"},
                  {"version", kMeshlocVersion},
                  {"mesh", options.mesh_path},
                  {"mesh_hash", mesh_hash},
                  {"model", options.model_path},
                  {"styles", options.styles},
                  {"shard", Json::array({options.shard_index, options.shard_count})},
                  {"render_options", options.render.ToJson()},
                  {"scene_options", options.scene.ToJson()},
                  {"products", products}};
    WriteJsonFile(manifest, path.string());
  };

  std::map<RenderStyle, double> shade_sum;
  uint64_t done = 0;
  uint64_t since_flush = 0;
  for (const mesh::ColmapImage* image : shard) {
    const auto cam_it = model.cameras.find(image->camera_id);
    ThrowUnless(cam_it != model.cameras.end(),
                {options.model_path, -1, "image '" + image->name + "'"},
                "names camera " + std::to_string(image->camera_id) + ", which the model does not have");
    const Camera& camera = cam_it->second;
    std::vector<RenderStyle> stale;
    std::map<RenderStyle, std::string> keys;
    for (RenderStyle style : styles) {
      Json key_json{{"mesh_hash", mesh_hash},
                    {"camera", camera.ToString()},
                    {"cam_from_world", image->cam_from_world.ToString()},
                    {"style", RenderStyleToString(style)},
                    {"options", RenderStyleOptionsJson(style, options.render)}};
      if (style == RenderStyle::kTextured) key_json["textures"] = texture_hashes;
      const std::string key = HashJson(key_json);
      keys[style] = key;
      const std::string rel = ProductPath(image->name, style);
      const fs::path file = out_dir / rel;
      bool fresh = false;
      const auto [lo, hi] = previous.equal_range(rel);
      for (auto it = lo; it != hi && !fresh; ++it) {
        fresh = it->second.key == key && fs::is_regular_file(file) && HashFile(file.string()) == it->second.file_hash;
        if (fresh) products[rel] = Json{{"key", key}, {"file_hash", it->second.file_hash}};
      }
      if (fresh) {
        ++report.products_skipped;
      } else {
        stale.push_back(style);
      }
    }
    if (!stale.empty()) {
      load_mesh();
      const auto t0 = Clock::now();
      const RenderOutput out = renderer->Render(camera, image->cam_from_world, stale, options.render);
      report.render_seconds += SecondsSince(t0);
      report.rays += out.stats.primary_rays + out.stats.extra_rays;
      report.hits += out.stats.hits;
      for (const auto& [style, seconds] : out.stats.shade_cpu_seconds) shade_sum[style] += seconds;
      const auto t1 = Clock::now();
      for (RenderStyle style : stale) {
        const std::string rel = ProductPath(image->name, style);
        const fs::path file = out_dir / rel;
        fs::create_directories(file.parent_path());
        if (style == RenderStyle::kDepth) {
          mesh::WriteDepthMap(ToDepthMap(out, mesh_hash, RenderStyleOptionsJson(style, options.render).dump()),
                              file.string());
        } else {
          mesh::WriteImage(out.images.at(style), file.string());
        }
        products[rel] = Json{{"key", keys[style]}, {"file_hash", HashFile(file.string())}};
        ++report.products_rendered;
      }
      report.write_seconds += SecondsSince(t1);
      ++report.images_rendered;
      if (++since_flush >= static_cast<uint64_t>(options.manifest_flush_images)) {
        write_manifest(checkpoint_path);
        since_flush = 0;
      }
    }
    if (progress) progress(++done, shard.size());
  }
  for (const auto& [style, seconds] : shade_sum) {
    report.shade_cpu_seconds_per_image[RenderStyleToString(style)] =
        report.images_rendered > 0 ? seconds / static_cast<double>(report.images_rendered) : 0.0;
  }
  report.seconds = SecondsSince(start);
  WriteJsonFile(report.ToJson(), (out_dir / ("report" + ShardSuffix(options) + ".json")).string());
  write_manifest(manifest_path);
  fs::remove(checkpoint_path);
  return report;
}

}  // namespace meshloc::render
