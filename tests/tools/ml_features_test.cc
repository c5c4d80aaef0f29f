// ml-features -> ml-retrieve -> ml-match end to end on images drawn in code:
// two "places" (textures), two database views and one query view of each.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "libloc/feature_io.h"
#include "libmesh/camera.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/image_io.h"
#include "libmesh/json_io.h"
#include "tests/libloc/synthetic_images.h"
#include "tests/support/test_support.h"

namespace meshloc {
namespace {

using ::testing::HasSubstr;
using testing::RunCommand;
using testing::ScratchDir;

std::string Q(const std::string& path) {
  return "'" + path + "'";
}

std::string Tool(const std::string& name, const std::string& args) {
  return testing::ToolPath(name) + " --quiet " + args + " 2>&1";
}

struct Dataset {
  ScratchDir dir;
  std::string images = dir.File("images");
  std::string db_list = dir.File("db.txt");
  std::string queries = dir.File("queries.txt");
  std::string gt_pairs = dir.File("gt_pairs.txt");
  Dataset() {
    std::filesystem::create_directories(images + "/db");
    std::filesystem::create_directories(images + "/query");
    std::string list;
    std::vector<mesh::QueryEntry> query_entries;
    std::vector<mesh::ImagePair> gt;
    for (int place = 0; place < 2; ++place) {
      const loc::testing::DiscTexture texture(320, 240, 150, 100 + place);
      for (int view = 0; view < 3; ++view) {
        // Views of one place: small rotations and shifts of its texture.
        const mesh::ImageU8 image = texture.Render(320, 240, 0.05 * view, 1.0 - 0.05 * view, {4.0 * view, -3.0 * view});
        const std::string name = view < 2 ? "db/p" + std::to_string(place) + "_" + std::to_string(view) + ".png"
                                          : "query/p" + std::to_string(place) + ".png";
        mesh::WriteImage(image, images + "/" + name);
        if (view < 2) {
          list += name + "\n";
        } else {
          query_entries.push_back({name, Camera::Create(CameraModelId::kPinhole, 320, 240, {300, 300, 160, 120})});
          gt.emplace_back(name, "db/p" + std::to_string(place) + "_0.png");
        }
      }
    }
    testing::WriteTextFile(db_list, "# database images\n" + list);
    mesh::WriteQueryList(query_entries, queries);
    mesh::WritePairs(gt, gt_pairs);
  }
};

TEST(MlFeatures, FeaturesRetrievalMatchingEndToEnd) {
  Dataset d;
  const std::string db = d.dir.File("db.h5"), q = d.dir.File("q.h5");
  auto r = RunCommand(Tool("ml-features",
                           "--images " + Q(d.images) + " --list " + Q(d.db_list) + " --output " + Q(db) +
                               " --root_sift --max_side 200 --max_keypoints 500 --threads 2"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunCommand(Tool("ml-features",
                      "--images " + Q(d.images) + " --queries " + Q(d.queries) + " --output " + Q(q) + " --root_sift"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json sidecar = ReadJsonFile(db + ".options.json");
  EXPECT_EQ(sidecar["tool"], "ml-features");
  EXPECT_EQ(sidecar["options"]["max_side"], "200");  // the sidecar holds the flags as given

  const loc::FeatureFile db_file(db), q_file(q);
  EXPECT_EQ(db_file.ImageNames(),
            (std::vector<std::string>{"db/p0_0.png", "db/p0_1.png", "db/p1_0.png", "db/p1_1.png"}));
  const loc::ImageFeatures f = db_file.Read("db/p0_0.png");
  EXPECT_GT(f.NumKeypoints(), 50u);
  EXPECT_LE(f.NumKeypoints(), 500u);
  EXPECT_EQ(f.image_width, 320);  // the original size, not the detection size
  for (const auto& k : f.keypoints) {
    EXPECT_TRUE(k.x() >= 0 && k.x() <= 320 && k.y() >= 0 && k.y() <= 240) << k.transpose();
  }

  const std::string pairs = d.dir.File("pairs/top2.txt");
  std::filesystem::create_directories(d.dir.File("pairs"));
  r = RunCommand(Tool("ml-retrieve",
                      "--db_features " + Q(db) + " --query_features " + Q(q) + " --num 2 --clusters 8 --output " +
                          Q(pairs) + " --vocabulary " + Q(d.dir.File("vocabulary.bin")) + " --recall_against " +
                          Q(d.gt_pairs)));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // Each query's two best are its own place's views, view 1 (the nearer in
  // rotation and shift) before view 0, the ground truth's: recall@1 = 0%,
  // recall@2 = 100%.
  EXPECT_THAT(r.output, HasSubstr("queries\trecall@1\trecall@2\n2\t0.0%\t100.0%\n"));
  const std::vector<mesh::ImagePair> retrieved = mesh::ReadPairs(pairs);
  ASSERT_EQ(retrieved.size(), 4u);
  EXPECT_EQ(retrieved[0], mesh::ImagePair("query/p0.png", "db/p0_1.png"));
  for (const auto& [query, image] : retrieved)
    EXPECT_EQ(query.substr(6, 2), image.substr(3, 2)) << query << " " << image;
  EXPECT_TRUE(std::filesystem::exists(d.dir.File("vocabulary.bin")));
  EXPECT_TRUE(std::filesystem::exists(pairs + ".options.json"));

  const std::string matches = d.dir.File("matches.h5");
  r = RunCommand(Tool("ml-match",
                      "--pairs " + Q(pairs) + " --features0 " + Q(q) + " --features1 " + Q(db) + " --output " +
                          Q(matches) + " --threads 2"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const loc::MatchFile match_file(matches);
  for (const auto& [query, image] : retrieved) {
    const loc::PairMatches m = match_file.Read(query, image, q_file.NumKeypoints(query), db_file.NumKeypoints(image));
    // Views of one texture a few pixels and degrees apart: many matches.
    EXPECT_GT(m.NumMatches(), 20u) << query << " " << image;
  }
  EXPECT_EQ(ReadJsonFile(matches + ".options.json")["options"]["ratio"], "0.8");
}

TEST(MlFeatures, ImageSuffixReadsRenderingsKeyedByImageName) {
  // ml-render writes <name>.<style>.png; their features are keyed by <name>.
  Dataset d;
  std::filesystem::copy_file(d.images + "/db/p0_0.png", d.images + "/db/p0_0.png.tricolor.png");
  testing::WriteTextFile(d.db_list, "db/p0_0.png\n");
  const std::string out = d.dir.File("render.h5");
  auto r = RunCommand(
      Tool("ml-features",
           "--images " + Q(d.images) + " --image_suffix .tricolor.png --list " + Q(d.db_list) + " --output " + Q(out)));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const loc::FeatureFile file(out);
  EXPECT_EQ(file.ImageNames(), (std::vector<std::string>{"db/p0_0.png"}));
  EXPECT_GT(file.NumKeypoints("db/p0_0.png"), 50u);
  // The rendering, not the photo, is what is read: without it the entry is missing.
  std::filesystem::remove(d.images + "/db/p0_0.png.tricolor.png");
  r = RunCommand(Tool("ml-features",
                      "--images " + Q(d.images) + " --image_suffix .tricolor.png --list " + Q(d.db_list) +
                          " --output " + Q(d.dir.File("render2.h5"))));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("p0_0.png.tricolor.png"));
}

TEST(MlFeatures, MissingImageNamesListAndEntryAndWritesNothing) {
  Dataset d;
  testing::WriteTextFile(d.db_list, "db/p0_0.png\ndb/nope.png\n");
  const std::string out = d.dir.File("out.h5");
  const auto r =
      RunCommand(Tool("ml-features", "--images " + Q(d.images) + " --list " + Q(d.db_list) + " --output " + Q(out)));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("ml-features: error: " + d.db_list + ": entry 2 ('db/nope.png'): no such image"));
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(out + ".options.json"));
}

TEST(MlFeatures, NeedsOneImageSource) {
  Dataset d;
  const auto r = RunCommand(Tool("ml-features", "--images " + Q(d.images) + " --output " + Q(d.dir.File("o.h5"))));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("one of --list, --queries or --model is required"));
}

TEST(MlMatch, PairWithoutFeaturesNamesPairsFileAndWritesNothing) {
  Dataset d;
  const std::string db = d.dir.File("db.h5");
  ASSERT_EQ(
      RunCommand(Tool("ml-features", "--images " + Q(d.images) + " --list " + Q(d.db_list) + " --output " + Q(db)))
          .exit_code,
      0);
  const std::string pairs = d.dir.File("pairs.txt");
  testing::WriteTextFile(pairs, "db/p0_0.png db/p0_1.png\ndb/p0_0.png db/missing.png\n");
  const std::string out = d.dir.File("m.h5");
  const auto r = RunCommand(Tool("ml-match", "--pairs " + Q(pairs) + " --features0 " + Q(db) + " --output " + Q(out)));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output,
              HasSubstr(pairs + ": pair 2 ('db/p0_0.png', 'db/missing.png'): no features for 'db/missing.png'"));
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(out + ".options.json"));
}

TEST(MlRetrieve, NotHdf5FeaturesIsAnError) {
  ScratchDir dir;
  const std::string bogus = dir.File("db.h5");
  testing::WriteTextFile(bogus, "plain text");
  const auto r = RunCommand(
      Tool("ml-retrieve",
           "--db_features " + Q(bogus) + " --query_features " + Q(bogus) + " --output " + Q(dir.File("pairs.txt"))));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr(bogus + ": not an HDF5 file"));
  EXPECT_FALSE(std::filesystem::exists(dir.File("pairs.txt")));
}

}  // namespace
}  // namespace meshloc
