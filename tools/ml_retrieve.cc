// ml-retrieve: VLAD retrieval over the local descriptors of feature files
// (libloc/retrieval.h): the top --num database images per query as an hloc
// pairs file, the options sidecar, and with --recall_against the recall@k
// table against ground-truth pairs on stdout.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "libloc/feature_io.h"
#include "libloc/retrieval.h"
#include "libmesh/cli.h"
#include "libmesh/hloc_lists.h"
#include "libmesh/logging.h"
#include "libmesh/progress.h"

int main(int argc, char** argv) {
  meshloc::ToolCli cli("ml-retrieve",
                       "Retrieves the --num most similar database images of every query with VLAD (k-means "
                       "vocabulary trained on the database descriptors, intra-normalization, signed square root, "
                       "L2) over the descriptors of hloc feature files (RootSIFT recommended), and writes the pairs "
                       "'query db', best first.");
  namespace loc = meshloc::loc;
  loc::RetrievalOptions options;
  std::string db_path, query_path, output_path, vocabulary_path, recall_path;
  auto& app = cli.app();
  app.add_option("--db_features", db_path, "features.h5 of the database images")->required();
  app.add_option("--query_features", query_path, "features.h5 of the queries")->required();
  app.add_option("--num", options.num_retrieved, "database images per query")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--output", output_path, "pairs file to write, e.g. pairs/top20.txt")->required();
  app.add_option("--vocabulary",
                 vocabulary_path,
                 "vocabulary file: read when it exists, else trained and written there (none: trained, not kept)");
  app.add_option("--clusters", options.vocabulary.num_clusters, "k-means clusters")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max_training_descriptors",
                 options.vocabulary.max_training_descriptors,
                 "descriptors sampled from the database for k-means")
      ->capture_default_str();
  app.add_option("--kmeans_iterations", options.vocabulary.max_iterations, "Lloyd iterations at most")
      ->capture_default_str();
  app.add_option("--seed", options.vocabulary.random_seed, "k-means++ seed")->capture_default_str();
  app.add_option("--recall_against", recall_path, "ground-truth pairs: print recall@k of the retrieval");
  app.add_option("--threads", options.vocabulary.num_threads, "threads")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
  cli.MarkInputs({"db_features", "query_features", "recall_against"});
  return meshloc::RunTool(cli, [&] {
    options.Check();
    const loc::FeatureFile database(db_path);
    const loc::FeatureFile queries(query_path);
    std::vector<meshloc::mesh::ImagePair> ground_truth;
    if (!recall_path.empty()) ground_truth = meshloc::mesh::ReadPairs(recall_path);
    meshloc::ProgressReporter progress(3, "retrieve", cli.quiet());
    loc::RetrievalReport report;
    const std::vector<meshloc::mesh::ImagePair> pairs =
        loc::RetrieveFromFeatureFiles(queries, database, options, vocabulary_path, &report, progress.Callback());
    progress.Done();
    meshloc::WriteOptionsSidecar(cli, output_path);
    meshloc::mesh::WritePairs(pairs, output_path);
    spdlog::info("ml-retrieve: {} queries x {} database images, vocabulary {} in {:.2f} s, VLAD {:.2f} s -> {}",
                 report.num_queries,
                 report.num_database,
                 report.vocabulary_trained ? "trained" : "read",
                 report.seconds_vocabulary,
                 report.seconds_vlad,
                 output_path);
    if (!ground_truth.empty()) {
      std::vector<int> ks;
      for (const int k : {1, 5, 10, 20, 50}) {
        if (k < options.num_retrieved) ks.push_back(k);
      }
      ks.push_back(options.num_retrieved);
      const loc::RetrievalRecall recall = loc::EvaluateRetrieval(pairs, ground_truth, ks);
      std::fputs(recall.ToTable().c_str(), stdout);
    }
  });
}
