// ml-localize: the MeshLoc localization stage (libloc/localizer.h). Reads the
// query list, retrieval pairs, hloc features / matches and the database model,
// lifts the matched database keypoints (depth maps, ray casts or SfM points),
// builds 2D-3D correspondences (I / M / T), estimates poses (LO-RANSAC,
// optionally per covisibility component and with position averaging), and
// writes the poses (visuallocalization.net format), a JSON log beside them
// (results/x.txt -> results/x.log.json) and the options sidecar.
#include <memory>
#include <string>

#include "libloc/localizer.h"
#include "libmesh/cli.h"
#include "libmesh/logging.h"
#include "libmesh/progress.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-localize",
                       "Localizes queries against database images with known poses: 2D-2D matches of the top-k "
                       "retrieved images lifted to 3D (depth maps, ray casts or SfM points), strategies I / M / T, "
                       "LO-RANSAC (optionally per covisibility component) and position averaging. Writes poses "
                       "(name qw qx qy qz tx ty tz, cam_from_world) and <output without .txt>.log.json.");
  namespace loc = meshloc::loc;
  loc::LocalizeJobOptions options;
  loc::LocalizerOptions& lo = options.localizer;
  std::string lifting = "depth", strategy = "I", loss = "cauchy";
  auto& app = cli.app();
  app.add_option("--queries", options.queries_path, "query list: name MODEL W H params...")->required();
  app.add_option("--pairs", options.pairs_path, "retrieval pairs 'query db', best first")->required();
  app.add_option("--query_features", options.query_features_path, "hloc features.h5 of the queries")->required();
  app.add_option("--db_features", options.db_features_path, "hloc features.h5 of the database images or renderings")
      ->required();
  app.add_option("--matches", options.matches_path, "hloc matches.h5 of the query-database pairs")->required();
  app.add_option("--model", options.model_path, "COLMAP model of the database images (poses; SfM points for sfm)")
      ->required();
  app.add_option("--lifting", lifting, "where db keypoints get 3D points: depth, raycast or sfm (unused by T)")
      ->capture_default_str();
  app.add_option("--depth_dir", options.depth_dir, "render cache folder with <db name>.depth.exr (lifting depth)");
  app.add_option("--mesh", options.mesh_path, "mesh to ray cast into (lifting raycast)");
  app.add_option("--strategy", strategy, "I (individual), M (merged) or T (triangulated)")->capture_default_str();
  app.add_flag("--covisibility", lo.covisibility, "RANSAC per covisibility component, most inliers wins");
  app.add_flag("--position_averaging", lo.position_averaging, "position averaging after RANSAC");
  app.add_option("--pa_half_extent", lo.averaging.half_extent, "position averaging d_vol, world units")
      ->capture_default_str();
  app.add_option("--pa_step", lo.averaging.step, "position averaging d_step, world units")->capture_default_str();
  app.add_option("--top_k", lo.top_k, "database images per query")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--max_error_px", lo.pose.max_error_px, "RANSAC inlier threshold, pixels")->capture_default_str();
  app.add_option("--min_iterations", lo.pose.min_iterations, "RANSAC minimum iterations")->capture_default_str();
  app.add_option("--max_iterations", lo.pose.max_iterations, "RANSAC maximum iterations")->capture_default_str();
  app.add_option("--min_inliers", lo.pose.min_num_inliers, "fewer inliers is a failure")->capture_default_str();
  app.add_option("--refinement_loss", loss, "final refinement loss: trivial, huber, cauchy, truncated")
      ->capture_default_str();
  app.add_option("--refinement_loss_scale_px", lo.pose.refinement.loss_scale_px, "refinement loss scale, pixels")
      ->capture_default_str();
  app.add_option("--merge_max_error_px", lo.matching.merge_max_error_px, "M: consensus threshold, db pixels")
      ->capture_default_str();
  app.add_option("--merge_min_inliers", lo.matching.merge_min_inliers, "M: inliers a merged point needs")
      ->capture_default_str();
  app.add_option(
         "--triangulation_max_error_px", lo.matching.triangulation_max_error_px, "T: reprojection gate, db pixels")
      ->capture_default_str();
  app.add_option("--triangulation_min_angle_deg",
                 lo.matching.triangulation_min_angle_deg,
                 "T: minimum triangulation angle, degrees")
      ->capture_default_str();
  app.add_option("--cluster_keypoints_px", lo.cluster_keypoints_px, "merge query keypoints within r px (0 = off)")
      ->capture_default_str();
  app.add_option("--sfm_max_keypoint_offset_px",
                 lo.sfm_max_keypoint_offset_px,
                 "sfm: largest keypoint-to-points2D distance, pixels")
      ->capture_default_str();
  app.add_option("--threads", lo.num_threads, "threads over queries (results do not depend on it)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--seed", lo.random_seed, "random seed")->capture_default_str();
  app.add_flag("--fail_on_input_error", lo.fail_on_input_error, "stop at the first query with bad input");
  app.add_option("--output", options.output_path, "results file (visuallocalization.net format)")->required();
  cli.MarkInputs({"queries", "pairs", "query_features", "db_features", "matches", "model", "depth_dir", "mesh"});
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  return meshloc::RunTool(cli, [&] {
    lo.lifting = loc::LiftingSourceFromString(lifting);
    lo.matching.strategy = loc::MatchStrategyFromString(strategy);
    lo.pose.refinement.loss = loc::RobustLossFromString(loss);
    std::unique_ptr<meshloc::ProgressReporter> bar;
    const loc::LocalizationRun run = loc::RunLocalizeJob(options, [&](uint64_t done, uint64_t total) {
      if (!bar) bar = std::make_unique<meshloc::ProgressReporter>(total, "ml-localize queries", cli.quiet());
      bar->Set(done);
    });
    bar.reset();
    meshloc::WriteOptionsSidecar(cli, options.output_path);
    loc::WriteLocalizationRun(run, lo, options.output_path);
    for (const loc::QueryLog& q : run.queries) {
      if (q.input_error) spdlog::warn("query '{}': {}", q.name, q.failure_reason);
    }
    spdlog::info("{}", run.summary.ToString());
  });
}
