#include "librender/render_cache.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <stdexcept>

#include "libmesh/colmap_model.h"
#include "libmesh/depth_map_io.h"
#include "libmesh/image_io.h"
#include "libmesh/ply_io.h"
#include "tests/librender/test_scenes.h"
#include "tests/support/test_support.h"

namespace meshloc::render {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A sphere seen by `n` cameras on a ring, written as PLY + text COLMAP model.
struct Dataset {
  meshloc::testing::ScratchDir dir;
  std::string mesh_path;
  std::string model_path;
  mesh::ColmapModel model;

  explicit Dataset(int n) {
    mesh::Mesh sphere = test_scenes::MakeSphere({0, 0, 0}, 1.0f, 20, 40);
    sphere.colors.assign(sphere.positions.size(), {200, 100, 50});
    mesh_path = dir.File("sphere.ply");
    mesh::WritePlyMesh(sphere, mesh_path);
    model_path = dir.File("sparse");
    fs::create_directories(model_path);
    model.cameras[1] = test_scenes::MakePinhole(64, 48, 50.0);
    model.cameras[1].camera_id = 1;
    for (int i = 0; i < n; ++i) {
      mesh::ColmapImage image;
      image.image_id = i + 1;
      image.camera_id = 1;
      image.name = "db/" + std::to_string(i) + ".jpg";
      image.cam_from_world = test_scenes::LookingDownZ({0.1 * i, 0, -4});
      model.images[image.image_id] = image;
    }
    Write();
  }
  void Write() { mesh::WriteColmapModel(model, model_path, mesh::ColmapModelFormat::kText); }

  RenderJobOptions Options(const std::string& styles) const {
    RenderJobOptions options;
    options.mesh_path = mesh_path;
    options.model_path = model_path;
    options.output_dir = dir.File("renders");
    options.styles = styles;
    options.render.max_side = 32;
    options.render.num_threads = 1;
    return options;
  }
};

TEST(RunRenderJob, WritesProductsManifestAndReport) {
  Dataset data(3);
  const RenderJobOptions options = data.Options("depth,colored,tricolor");
  const RenderJobReport report = RunRenderJob(options);
  EXPECT_EQ(report.images_in_shard, 3u);
  EXPECT_EQ(report.products_rendered, 9u);
  EXPECT_EQ(report.products_skipped, 0u);
  const fs::path out = options.output_dir;
  const mesh::DepthMap depth = mesh::ReadDepthMap((out / "db/1.jpg.depth.exr").string());
  EXPECT_EQ(depth.camera.width, 32u);
  EXPECT_EQ(depth.camera.height, 24u);
  EXPECT_FALSE(depth.mesh_hash.empty());
  // The centre pixel sees the sphere at z-depth 3 (camera at z = -4, shifted 0.1 in x).
  EXPECT_NEAR(depth.At(16, 12), 3.0f + (1.0f - std::sqrt(1.0f - 0.1f * 0.1f)), 2e-2f);
  const mesh::ImageU8 colored = mesh::ReadImageU8((out / "db/0.jpg.colored.png").string());
  EXPECT_EQ(colored.at(16, 12, 0), 200);
  EXPECT_TRUE(fs::exists(out / "db/2.jpg.tricolor.png"));
  EXPECT_TRUE(fs::exists(out / "manifest.json"));
  const Json report_json = ReadJsonFile((out / "report.json").string());
  EXPECT_GE(report_json.at("bvh_build_seconds").get<double>(), 0.0);
  EXPECT_GT(report_json.at("rays_per_second").get<double>(), 0.0);
}

TEST(RunRenderJob, SecondRunRedoesNothingAndOneChangedCameraRedoesOneProduct) {
  Dataset data(4);
  const RenderJobOptions options = data.Options("depth");
  EXPECT_EQ(RunRenderJob(options).products_rendered, 4u);
  const RenderJobReport again = RunRenderJob(options);
  EXPECT_EQ(again.products_rendered, 0u);
  EXPECT_EQ(again.products_skipped, 4u);
  EXPECT_EQ(again.mesh_load_seconds, 0.0);  // nothing stale: the mesh was not even read

  data.model.images[3].cam_from_world = test_scenes::LookingDownZ({0.0, 0.2, -4});
  data.Write();
  const RenderJobReport changed = RunRenderJob(options);
  EXPECT_EQ(changed.products_rendered, 1u);
  EXPECT_EQ(changed.products_skipped, 3u);

  // A style-specific option change only invalidates that style.
  RenderJobOptions with_tricolor = data.Options("depth,tricolor");
  EXPECT_EQ(RunRenderJob(with_tricolor).products_rendered, 4u);  // the new tricolor products
  with_tricolor.render.tricolor.blue_intensity = 0.7f;
  const RenderJobReport retuned = RunRenderJob(with_tricolor);
  EXPECT_EQ(retuned.products_rendered, 4u);
  EXPECT_EQ(retuned.products_skipped, 4u);
}

// An interrupted run leaves its checkpoint, never the manifest (the
// pipeline's "done" file); the next run resumes from the checkpoint and
// writes the manifest only at the end, after the report.
TEST(RunRenderJob, InterruptedRunLeavesACheckpointButNoManifest) {
  Dataset data(4);
  RenderJobOptions options = data.Options("depth");
  options.manifest_flush_images = 1;
  const fs::path out = options.output_dir;
  const auto stop_after_two = [](uint64_t done, uint64_t) {
    if (done == 2) throw std::runtime_error("interrupted");
  };
  EXPECT_THROW(RunRenderJob(options, stop_after_two), std::runtime_error);
  EXPECT_FALSE(fs::exists(out / "manifest.json"));
  EXPECT_FALSE(fs::exists(out / "report.json"));
  EXPECT_TRUE(fs::exists(out / "manifest.partial.json"));
  const RenderJobReport resumed = RunRenderJob(options);
  EXPECT_EQ(resumed.products_skipped, 2u);
  EXPECT_EQ(resumed.products_rendered, 2u);
  EXPECT_TRUE(fs::exists(out / "manifest.json"));
  EXPECT_TRUE(fs::exists(out / "report.json"));
  EXPECT_FALSE(fs::exists(out / "manifest.partial.json"));
  EXPECT_EQ(RunRenderJob(options).products_skipped, 4u);
}

// A product whose file changed (truncated, overwritten) no longer passes.
TEST(RunRenderJob, ChangedProductFileIsRenderedAgain) {
  Dataset data(2);
  const RenderJobOptions options = data.Options("depth,mask");
  RunRenderJob(options);
  meshloc::testing::WriteTextFile((fs::path(options.output_dir) / "db/0.jpg.mask.png").string(), "garbage");
  fs::remove(fs::path(options.output_dir) / "db/1.jpg.depth.exr");
  const RenderJobReport report = RunRenderJob(options);
  EXPECT_EQ(report.products_rendered, 2u);
  EXPECT_EQ(report.products_skipped, 2u);
}

TEST(RunRenderJob, ShardsPartitionTheImagesAndShareTheCache) {
  Dataset data(5);
  RenderJobOptions options = data.Options("depth");
  options.shard_count = 2;
  options.shard_index = 0;
  EXPECT_EQ(RunRenderJob(options).products_rendered, 3u);  // images 0, 2, 4 by name
  options.shard_index = 1;
  EXPECT_EQ(RunRenderJob(options).products_rendered, 2u);
  EXPECT_TRUE(fs::exists(fs::path(options.output_dir) / "manifest-0-of-2.json"));
  EXPECT_TRUE(fs::exists(fs::path(options.output_dir) / "manifest-1-of-2.json"));
  // One unsharded run afterwards finds everything done through both manifests.
  const RenderJobReport whole = RunRenderJob(data.Options("depth"));
  EXPECT_EQ(whole.products_rendered, 0u);
  EXPECT_EQ(whole.products_skipped, 5u);
}

TEST(RunRenderJob, ImageListSelectsImagesAndUnknownNamesFail) {
  Dataset data(3);
  RenderJobOptions options = data.Options("depth");
  options.image_list = data.dir.File("list.txt");
  meshloc::testing::WriteTextFile(options.image_list, "# db images\ndb/2.jpg\n\ndb/0.jpg extra tokens\n");
  EXPECT_EQ(RunRenderJob(options).products_rendered, 2u);
  meshloc::testing::WriteTextFile(options.image_list, "db/9.jpg\n");
  EXPECT_THAT([&] { RunRenderJob(options); },
              ::testing::ThrowsMessage<Error>(::testing::AllOf(HasSubstr("list.txt"), HasSubstr("db/9.jpg"))));
}

TEST(RunRenderJob, MissingCameraIdIsAnError) {
  Dataset data(1);
  meshloc::testing::WriteTextFile(data.model_path + "/images.txt", "1 1 0 0 0 0 0 4 7 db/0.jpg\n\n");
  EXPECT_THAT([&] { RunRenderJob(data.Options("depth")); },
              ::testing::ThrowsMessage<Error>(::testing::AllOf(HasSubstr("images.txt"), HasSubstr("camera"))));
}

TEST(RunRenderJob, TexturedWithoutUvsIsAnErrorAndWritesNothing) {
  Dataset data(1);
  const RenderJobOptions options = data.Options("depth,textured");
  EXPECT_THAT([&] { RunRenderJob(options); },
              ::testing::ThrowsMessage<Error>(::testing::AllOf(HasSubstr("sphere.ply"), HasSubstr("textured"))));
  EXPECT_FALSE(fs::exists(fs::path(options.output_dir) / "db/0.jpg.depth.exr"));
}

TEST(RunRenderJob, BadOptionsNameTheField) {
  Dataset data(1);
  RenderJobOptions options = data.Options("depth");
  options.shard_index = 2;
  options.shard_count = 2;
  EXPECT_THAT([&] { RunRenderJob(options); }, ::testing::ThrowsMessage<Error>(HasSubstr("shard")));
}

}  // namespace
}  // namespace meshloc::render
