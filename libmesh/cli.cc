#include "libmesh/cli.h"

#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <vector>

#include "libmesh/error.h"
#include "libmesh/hash.h"
#include "libmesh/logging.h"
#include "libmesh/version.h"

namespace meshloc {
namespace {

// Hash of "relative/path\tsize\n" for every regular file below `dir`, sorted.
std::string HashDirectoryListing(const std::string& dir) {
  std::vector<std::string> lines;
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator(dir, ec);
       !ec && it != std::filesystem::recursive_directory_iterator();
       it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    lines.push_back(std::filesystem::relative(it->path(), dir).generic_string() + "\t" +
                    std::to_string(it->file_size(ec)) + "\n");
  }
  std::sort(lines.begin(), lines.end());
  std::string all;
  for (const std::string& line : lines) all += line;
  return HashBytes(all);
}

}  // namespace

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
    // --help and --version arrive here as "errors" with exit code 0; every
    // usage error exits 2 (CLI11's own codes, 105-ish, mean nothing to a shell).
    return app_.exit(e) == 0 ? 0 : 2;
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
  Json inputs = Json::object();
  for (const std::string& key : input_options_) {
    const CLI::Option* opt = app_.get_option_no_throw("--" + key);
    if (opt == nullptr || opt->count() == 0) continue;
    for (const std::string& path : opt->results()) {
      Json entry{{"path", path}};
      std::error_code ec;
      if (std::filesystem::is_regular_file(path, ec)) {
        entry["hash"] = HashFile(path);
      } else if (std::filesystem::is_directory(path, ec)) {
        entry["listing_hash"] = HashDirectoryListing(path);
      } else {
        entry["missing"] = true;
      }
      if (opt->get_expected_max() > 1) {
        inputs[key].push_back(entry);
      } else {
        inputs[key] = entry;
      }
    }
  }
  return Json{{"tool", name_}, {"version", MeshlocVersion()}, {"options", options}, {"inputs", inputs}};
}

void ToolCli::MarkInputs(std::initializer_list<std::string> option_names) {
  for (const std::string& name : option_names) {
    if (app_.get_option_no_throw("--" + name) == nullptr) {
      throw Error(ErrorLocation{name_, -1, "--" + name}, "MarkInputs: the tool has no option --" + name);
    }
    input_options_.push_back(name);
  }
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
