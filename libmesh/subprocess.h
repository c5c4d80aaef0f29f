// Running another program (COLMAP's CLI for the anchor engines and the SfM
// baseline): argv as given, no shell, so paths with spaces or quotes need no
// escaping; the child's stdout and stderr are captured together.
#pragma once

#include <string>
#include <vector>

namespace meshloc {

struct ProcessResult {
  int exit_code = -1;  // the child's exit status; 128 + signal when it was killed
  std::string output;  // stdout and stderr interleaved, at most the last `max_output_bytes`
  double seconds = 0;  // wall time
};

// Runs argv[0] (searched in PATH when it has no '/') with argv[1...] and
// waits for it. Throws meshloc::Error naming the program when it cannot be
// started (not found, not executable).
ProcessResult RunProcess(const std::vector<std::string>& argv, size_t max_output_bytes = 64 * 1024);

// RunProcess, and a non-zero exit is an Error naming `what`, the command
// line and the last lines of the child's output.
ProcessResult RunProcessOrThrow(const std::vector<std::string>& argv, const std::string& what);

// Throws the Error RunProcessOrThrow throws for a failed `result` of `argv`.
[[noreturn]] void ThrowProcessFailure(const std::vector<std::string>& argv,
                                      const ProcessResult& result,
                                      const std::string& what);

// The command line for messages and logs, each argument quoted when needed.
std::string CommandLine(const std::vector<std::string>& argv);

}  // namespace meshloc
