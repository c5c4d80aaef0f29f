#include "libmesh/cli.h"

#include <cstdio>
#include <exception>

#include "libmesh/error.h"
#include "libmesh/logging.h"
#include "libmesh/version.h"

namespace meshloc {

std::string MeshlocVersion() {
  return kMeshlocVersion;
}

ToolCli::ToolCli(std::string name, std::string description)
    : name_(std::move(name)), app_(std::move(description), name_) {
  app_.set_version_flag("--version", name_ + " (meshloc) " + MeshlocVersion());
  app_.add_flag("--quiet,-q", quiet_, "no progress bars, warnings and errors only");
  app_.add_option("--log_level", log_level_, "trace, debug, info, warn, error or off")->capture_default_str();
  app_.option_defaults()->always_capture_default();
}

std::optional<int> ToolCli::Parse(int argc, const char* const* argv) {
  try {
    app_.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version arrive here as "errors" with exit code 0.
    return app_.exit(e);
  }
  try {
    SetLogLevel(quiet_ && log_level_ == "info" ? "warn" : log_level_);
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", name_.c_str(), e.what());
    return 2;
  }
  return std::nullopt;
}

Json ToolCli::EffectiveOptions() const {
  Json options = Json::object();
  for (const CLI::Option* opt : app_.get_options()) {
    const std::string key = opt->get_single_name();
    if (key == "help" || key == "version") continue;
    if (opt->get_expected_max() == 0) {  // a flag
      options[key] = opt->count() > 0;
      continue;
    }
    std::vector<std::string> values = opt->results();
    if (values.empty() && !opt->get_default_str().empty()) values.push_back(opt->get_default_str());
    if (values.size() == 1) {
      options[key] = values.front();
    } else {
      options[key] = values;
    }
  }
  return Json{{"tool", name_}, {"version", MeshlocVersion()}, {"options", options}};
}

void WriteOptionsSidecar(const ToolCli& cli, const std::string& output_path) {
  WriteJsonFile(cli.EffectiveOptions(), output_path + ".options.json");
}

int RunTool(const ToolCli& cli, const std::function<void()>& body) {
  try {
    body();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", cli.name().c_str(), e.what());
  } catch (...) {
    std::fprintf(stderr, "%s: error: unknown exception\n", cli.name().c_str());
  }
  return 1;
}

}  // namespace meshloc
