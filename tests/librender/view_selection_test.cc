#include "librender/view_selection.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <iostream>
#include <map>
#include <set>

#include "librender/texture_atlas.h"
#include "tests/librender/texture_scenes.h"
#include "tests/support/test_support.h"

namespace meshloc::render {
namespace {

using ::testing::HasSubstr;
using texture_scenes::LookAt;

// Floor [-2, 2]^2 (16 x 16 quads) and, above its centre, a plate
// [-0.5, 0.5]^2 at z = 1 facing up. Camera A looks straight down from
// z = 3: the plate hides the floor square [-0.75, 0.75]^2 (the plate
// scaled by 3 / (3 - 1)), whose grid lines fall exactly on the shadow's
// border. Camera B looks in obliquely from x = 4 at z = 1.5: its rays to
// that square pass beside the plate, but it sees the floor smaller than A,
// so without the visibility test A would be the better view there.
struct OccluderScene {
  mesh::Mesh mesh;
  uint32_t num_floor_faces = 0;
  std::vector<TextureView> views;
  testing::ScratchDir dir;

  OccluderScene() {
    mesh = test_scenes::MakeGrid(-2, 2, -2, 2, 0.0f, 16);
    num_floor_faces = static_cast<uint32_t>(mesh.NumFaces());
    test_scenes::Append(test_scenes::MakeGrid(-0.5f, 0.5f, -0.5f, 0.5f, 1.0f, 2), &mesh);
    mesh.colors.clear();
    for (const auto& p : mesh.positions) mesh.colors.push_back(texture_scenes::PatternColor(p));
    const Camera camera = test_scenes::MakePinhole(200, 200, 100.0);
    const std::vector<Rigid3> poses = {LookAt({0, 0, 3}, {0, 0, 0}, {0, 1, 0}),
                                       LookAt({4, 0, 1.5}, {0, 0, 0}, {0, 0, 1})};
    const mesh::ColmapModel model = texture_scenes::WriteDataset(mesh, camera, poses, {}, dir.path());
    for (const auto& [id, image] : model.images) {
      views.push_back({image.name, (dir.path() / "images" / image.name).string(), camera, image.cam_from_world});
    }
  }
};

// True when every point of a dense set inside face f (barycentrics >= 0.05)
// is unoccluded from the view's camera centre.
bool FullyVisible(const Scene& scene, const TextureView& view, uint32_t f, bool* any_visible) {
  const mesh::Mesh& m = scene.mesh();
  const mesh::Vec3f c = CameraCenter(view.cam_from_world).cast<float>();
  bool all = true;
  *any_visible = false;
  for (int i = 0; i <= 6; ++i) {
    for (int j = 0; i + j <= 6; ++j) {
      const float b1 = 0.05f + 0.85f * i / 6.0f;
      const float b2 = 0.05f + 0.85f * j / 6.0f;
      if (b1 + b2 > 0.95f) continue;
      const mesh::Vec3f p = (1 - b1 - b2) * m.positions[m.faces[f][0]] + b1 * m.positions[m.faces[f][1]] +
                            b2 * m.positions[m.faces[f][2]];
      float t = 0, u = 0, v = 0;
      const uint32_t hit = IntersectRay(scene, c, p - c, 0.0f, 1.0f - 1e-4f, &t, &u, &v);
      if (hit == kNoHit) {
        *any_visible = true;
      } else {
        all = false;
      }
    }
  }
  return all;
}

TEST(ViewSelection, OccludedFacesAreNeverTexturedFromTheOccludingView) {
  OccluderScene s;
  Scene scene(s.mesh);
  ViewSelectionOptions options;
  ViewSelectionReport report;
  auto candidates = ComputeViewCandidates(scene, s.views, options, &report);
  EXPECT_GT(report.occluded_candidates, 0u);
  const std::vector<FaceEdge> edges = InteriorEdges(s.mesh);
  const std::vector<int32_t> labels = SelectViews(s.mesh, edges, candidates, options, &report);
  ASSERT_EQ(labels.size(), s.mesh.NumFaces());
  int hidden_from_a = 0;
  for (uint32_t f = 0; f < s.mesh.NumFaces(); ++f) {
    bool any_a = false, any_b = false;
    const bool all_a = FullyVisible(scene, s.views[0], f, &any_a);
    FullyVisible(scene, s.views[1], f, &any_b);
    if (!any_a && f < s.num_floor_faces) {
      ++hidden_from_a;
      // Seen by B, which is then the only view it may get.
      EXPECT_EQ(labels[f], 1) << "face " << f;
    }
    // Whatever the label, the dense check agrees that the view sees it.
    if (labels[f] == 0) {
      EXPECT_TRUE(all_a) << "face " << f;
    }
    if (labels[f] == 1) {
      bool unused = false;
      EXPECT_TRUE(FullyVisible(scene, s.views[1], f, &unused)) << "face " << f;
    }
  }
  // The shadow square [-0.75, 0.75]^2 is 6 x 6 quads.
  EXPECT_EQ(hidden_from_a, 72);
  // A, the closer and head-on view, textures the floor it sees.
  EXPECT_EQ(labels[0], 0);
}

TEST(ViewSelection, SmoothnessMergesChartsAndLowersTheEnergy) {
  OccluderScene s;
  Scene scene(s.mesh);
  ViewSelectionOptions options;
  const auto candidates = ComputeViewCandidates(scene, s.views, options);
  const std::vector<FaceEdge> edges = InteriorEdges(s.mesh);
  auto count_charts = [&](double smoothness, ViewSelectionReport* report) {
    ViewSelectionOptions o = options;
    o.smoothness_weight = smoothness;
    const std::vector<int32_t> labels = SelectViews(s.mesh, edges, candidates, o, report);
    AtlasOptions atlas;
    return BuildAtlasLayout(s.mesh, edges, labels, s.views, atlas).charts.size();
  };
  ViewSelectionReport none, strong;
  const size_t charts_none = count_charts(0.0, &none);
  const size_t charts_strong = count_charts(2.0, &strong);
  EXPECT_LT(charts_strong, charts_none);
  EXPECT_LE(strong.final_energy, strong.initial_energy);
  EXPECT_LT(strong.final_energy, strong.initial_energy);  // the best-view start has seams to remove
  EXPECT_EQ(none.final_energy, none.initial_energy);      // without smoothness the start is optimal
}

TEST(ViewSelection, PhotoInconsistentViewIsRejected) {
  // Five views agree on a face's color, a sixth (a passing car) does not.
  std::vector<std::vector<ViewCandidate>> candidates(6);
  for (int v = 0; v < 6; ++v) {
    ViewCandidate c;
    c.face = 0;
    c.quality = 1.0f + v;
    c.mean_color = v == 5 ? Eigen::Vector3f(250, 20, 20) : Eigen::Vector3f(100 + v, 120 - v, 90 + 2 * v);
    candidates[v].push_back(c);
  }
  ViewSelectionOptions options;
  ViewSelectionReport report;
  RejectOutlierViews(1, options, &candidates, &report);
  EXPECT_EQ(report.outliers_rejected, 1u);
  EXPECT_TRUE(candidates[5].empty());
  for (int v = 0; v < 5; ++v) EXPECT_EQ(candidates[v].size(), 1u);
}

TEST(ViewSelection, ImageOfTheWrongSizeNamesTheImage) {
  OccluderScene s;
  Scene scene(s.mesh);
  std::vector<TextureView> views = s.views;
  views[1].camera = test_scenes::MakePinhole(100, 100, 50.0);
  const std::string error = testing::ErrorOf([&] { ComputeViewCandidates(scene, views, {}); });
  EXPECT_THAT(error, HasSubstr("1.png"));
  EXPECT_THAT(error, HasSubstr("200x200 but its camera is 100x100"));
}

// A 4 x 4 m floor (8 faces) facing -z, and a camera 3 m above it that
// sees only the middle 3 x 3 m.
mesh::Mesh MakeFloor() {
  mesh::Mesh floor = test_scenes::MakeGrid(-2, 2, -2, 2, 0.0f, 2);
  for (mesh::Face& f : floor.faces) std::swap(f[1], f[2]);  // facing -z, the camera
  return floor;
}
TextureView FloorView() {
  TextureView view;
  view.name = "v";
  view.camera = test_scenes::MakePinhole(100, 100, 100.0);  // +-1.5 m at 3 m
  view.cam_from_world = test_scenes::LookingDownZ({0, 0, -3});
  return view;
}

// The 4 x 4 m floor (facing -z) after refinement: no face flipped, the area
// kept, and conforming: an edge used by one face lies on the floor's border
// (a T-junction would leave single-use edges inside).
void ExpectConformingFloor(const mesh::Mesh& m) {
  double area = 0.0;
  std::map<std::pair<uint32_t, uint32_t>, int> edge_uses;
  for (uint32_t f = 0; f < m.NumFaces(); ++f) {
    const auto& face = m.faces[f];
    const mesh::Vec3f n =
        (m.positions[face[1]] - m.positions[face[0]]).cross(m.positions[face[2]] - m.positions[face[0]]);
    EXPECT_LT(n.z(), 0.0f) << "face " << f << " flipped";
    area += 0.5 * n.norm();
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = face[k], b = face[(k + 1) % 3];
      ++edge_uses[{std::min(a, b), std::max(a, b)}];
    }
  }
  EXPECT_NEAR(area, 16.0, 1e-4);
  for (const auto& [edge, uses] : edge_uses) {
    EXPECT_LE(uses, 2);
    if (uses == 1) {
      const mesh::Vec3f mid = 0.5f * (m.positions[edge.first] + m.positions[edge.second]);
      EXPECT_NEAR(std::max(std::abs(mid.x()), std::abs(mid.y())), 2.0f, 1e-5f) << "inner edge used once";
    }
  }
}

// A 4 x 4 m floor (8 faces) of which the camera sees only the middle
// 3 x 3 m: no face is seen whole before splitting.
TEST(RefineForViews, SplitsFacesAcrossThePhotoBorderConformingly) {
  mesh::Mesh floor = MakeFloor();
  const TextureView view = FloorView();
  ViewSelectionOptions options;
  options.num_threads = 1;
  options.max_split_levels = 5;
  ViewSelectionReport report;
  const RefinedMesh r = RefineForViews(floor, {view}, options, &report);
  const mesh::Mesh& m = r.mesh;
  ASSERT_EQ(r.source_face.size(), m.NumFaces());
  EXPECT_GT(m.NumFaces(), floor.NumFaces());
  EXPECT_EQ(report.split_levels, 5u);
  for (uint32_t f = 0; f < m.NumFaces(); ++f) EXPECT_LT(r.source_face[f], floor.NumFaces());
  ExpectConformingFloor(m);
  // Before: nothing seen whole; after: pieces cover most of the 9 m^2 seen
  // (the rest are pieces along the border: legs of 2 m / 2^5 = 6 cm, 2 px).
  EXPECT_GT(report.seen_whole_area, 0.9 * 9.0);
  EXPECT_LE(report.seen_whole_area, 9.0 + 1e-3);
}

// The same floor cut along the photo's border: one cut per face crossing
// it leaves (up to the cut points kept 5 % from the corners) no strip along
// the border, with far fewer faces than five rounds of midpoint splits.
TEST(RefineForViews, ClipsFacesAlongThePhotoBorder) {
  mesh::Mesh floor = MakeFloor();
  floor.colors.assign(floor.positions.size(), mesh::Rgb8{100, 150, 200});
  const TextureView view = FloorView();
  ViewSelectionOptions options;
  options.num_threads = 1;
  options.max_split_levels = 5;
  ViewSelectionReport midpoint_report;
  const RefinedMesh midpoints = RefineForViews(floor, {view}, options, &midpoint_report);
  options.clip_at_photo_borders = true;
  ViewSelectionReport report;
  const RefinedMesh r = RefineForViews(floor, {view}, options, &report);
  const mesh::Mesh& m = r.mesh;
  ASSERT_EQ(r.source_face.size(), m.NumFaces());
  ASSERT_EQ(m.colors.size(), m.positions.size());
  EXPECT_GT(report.clipped_faces, 0u);
  EXPECT_LT(m.NumFaces(), midpoints.mesh.NumFaces() / 2);
  ExpectConformingFloor(m);
  // New vertices interpolate the (constant) vertex colors exactly.
  for (const mesh::Rgb8& c : m.colors) EXPECT_EQ(c, (mesh::Rgb8{100, 150, 200}));
  // The cut lies 1.5 px (1.5 * 3 cm) inside the image border at |x|, |y| =
  // 1.5 m, so the pieces seen whole cover the 9 m^2 but for a strip of
  // 4.5 cm along its 12 m perimeter (0.54 m^2), and more of it than the
  // midpoint splits' pieces do.
  EXPECT_GT(report.seen_whole_area, 9.0 - 0.6);
  EXPECT_GT(report.seen_whole_area, midpoint_report.seen_whole_area);
  EXPECT_LE(report.seen_whole_area, 9.0 + 1e-3);
  // Every new vertex lies on the cut lines, but where a face's edge passes
  // through the image's corner region with both ends outside (the
  // diagonals of two quads): those faces are split at midpoints.
  for (size_t v = floor.positions.size(); v < m.positions.size(); ++v) {
    const mesh::Vec3f& p = m.positions[v];
    const float d = std::max(std::abs(p.x()), std::abs(p.y()));
    const bool on_cut = std::abs(d - 1.455f) < 2e-3f;
    const bool near_image_corner = std::abs(p.x()) >= 1.0f && std::abs(p.y()) >= 1.0f;
    EXPECT_TRUE(on_cut || near_image_corner) << "vertex " << v << " at " << p.transpose();
  }
  std::cout << "faces: midpoints " << midpoints.mesh.NumFaces() << ", cuts " << m.NumFaces() << "; seen whole "
            << midpoint_report.seen_whole_area << " vs " << report.seen_whole_area << " m^2\n";
}

TEST(ViewSelectionOptions, CheckNamesTheField) {
  ViewSelectionOptions options;
  options.max_view_angle_deg = 95;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), HasSubstr("max_view_angle_deg"));
}

TEST(InteriorEdges, SharedEdgesOfAGrid) {
  const mesh::Mesh grid = test_scenes::MakeGrid(0, 1, 0, 1, 0.0f, 2);
  // 2 x 2 quads: 4 diagonals + 4 inner grid edges.
  EXPECT_EQ(InteriorEdges(grid).size(), 8u);
}

}  // namespace
}  // namespace meshloc::render
