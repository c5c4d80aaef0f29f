// The command-line front of every tool: CLI11 with the flags all tools share
// (--help, --version, --quiet, --log_level), options bound straight to the
// fields of a library Options struct, the effective options as JSON for the
// sidecar next to an output, and one error line + non-zero exit on failure.
//
//   int main(int argc, char** argv) {
//     meshloc::ToolCli cli("ml-foo", "Does foo.");
//     FooOptions options;
//     cli.app().add_option("--depth", options.depth, "octree depth")->check(CLI::Range(1, 16));
//     if (auto exit_code = cli.Parse(argc, argv)) return *exit_code;
//     return meshloc::RunTool(cli, [&] { RunFoo(options); });
//   }
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <initializer_list>
#include <optional>
#include <string>
#include <vector>

#include "libmesh/json_io.h"

namespace meshloc {

// The suite's version, e.g. "0.1.0".
std::string MeshlocVersion();

class ToolCli {
 public:
  ToolCli(std::string name, std::string description);

  CLI::App& app() { return app_; }
  const std::string& name() const { return name_; }
  bool quiet() const { return quiet_; }

  // Parses argv. Returns an exit code when the tool should stop now (after
  // --help or --version: 0; on a usage error: 2, with CLI11's message), and
  // nullopt when it should run. Applies --quiet / --log_level.
  std::optional<int> Parse(int argc, const char* const* argv);

  // Names the options (long names without dashes, e.g. "mesh") whose values
  // are input paths, so that the sidecar records what the output was made
  // from: a file by its content hash (XXH3-128), a folder by the hash of its
  // sorted listing (relative path and size of every file below it: reading
  // 6,697 photos on every run would cost more than most stages).
  void MarkInputs(std::initializer_list<std::string> option_names);

  // {"tool": name, "version": ..., "options": {flag: value, ...},
  //  "inputs": {flag: {"path", "hash" | "listing_hash"}}} with the value of
  // every option (defaults included) as parsed, and the hashes of the marked
  // input options that were given (a path that does not exist is recorded
  // with "missing": true).
  Json EffectiveOptions() const;

 private:
  std::string name_;
  CLI::App app_;
  bool quiet_ = false;
  std::string log_level_ = "info";
  std::vector<std::string> input_options_;
};

// Writes cli.EffectiveOptions() as `<output_path>.options.json` (atomically):
// the sidecar that lets a result be traced to the options that made it.
void WriteOptionsSidecar(const ToolCli& cli, const std::string& output_path);

// Runs `body`; meshloc::Error and other exceptions become one line
// "<tool>: error: <what>" on stderr and exit code 1.
int RunTool(const ToolCli& cli, const std::function<void()>& body);

}  // namespace meshloc
