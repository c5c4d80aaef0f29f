// Shared helpers for meshloc's tests: scratch folders, test-data paths, and
// running a tool binary.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "libmesh/error.h"

namespace meshloc::testing {

// A fresh, empty folder under the build tree for one test, removed on
// destruction unless MESHLOC_KEEP_TEST_OUTPUT is set.
class ScratchDir {
 public:
  ScratchDir();
  ~ScratchDir();
  const std::filesystem::path& path() const { return path_; }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// Folder of data fetched by scripts/fetch_test_data.sh (CGAL's example data,
// the Stanford dragon, ...). Tests that need it fail (not skip) when it is
// missing: `make test` fetches it first.
std::filesystem::path TestDataDir();
// Path to a file from test data; fails the test (ADD_FAILURE) if absent.
std::string TestDataFile(const std::string& relative);

// Path to a built tool, e.g. ToolPath("ml-convert").
std::string ToolPath(const std::string& tool);

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};
// Runs a shell command line, capturing its output.
CommandResult RunCommand(const std::string& command_line);

// The message of the meshloc::Error that `f` throws; fails the test (and
// returns "") when it throws none.
template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no meshloc::Error thrown";
  return {};
}

// Writes `contents` to `path` verbatim (for crafting malformed inputs).
void WriteTextFile(const std::string& path, const std::string& contents);
std::string ReadTextFile(const std::string& path);

}  // namespace meshloc::testing
