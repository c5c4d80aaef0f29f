#include "libmesh/subprocess.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <vector>

#include "libmesh/error.h"

extern char** environ;

namespace meshloc {
namespace {

// Keeps the tail of a stream: appends, then trims from the front.
void AppendTail(const char* data, size_t n, size_t max_bytes, std::string* out) {
  out->append(data, n);
  if (out->size() > 2 * max_bytes) out->erase(0, out->size() - max_bytes);
}

}  // namespace

std::string CommandLine(const std::vector<std::string>& argv) {
  std::string line;
  for (const std::string& arg : argv) {
    if (!line.empty()) line += ' ';
    const bool plain = !arg.empty() && arg.find_first_of(" \t\n'\"\\$`*?;&|<>()") == std::string::npos;
    if (plain) {
      line += arg;
    } else {
      line += '\'';
      for (const char c : arg) line += c == '\'' ? std::string("'\\''") : std::string(1, c);
      line += '\'';
    }
  }
  return line;
}

ProcessResult RunProcess(const std::vector<std::string>& argv, size_t max_output_bytes) {
  if (argv.empty() || argv[0].empty()) throw Error(ErrorLocation{}, "RunProcess: no program given");
  const auto start = std::chrono::steady_clock::now();
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) {
    throw Error(ErrorLocation{"", -1, argv[0]}, "cannot create a pipe: " + ErrnoMessage(errno));
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDERR_FILENO);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  std::vector<char*> args;
  args.reserve(argv.size() + 1);
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int spawn_error = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close(fds[1]);
  if (spawn_error != 0) {
    close(fds[0]);
    throw Error(ErrorLocation{"", -1, argv[0]}, "cannot run '" + argv[0] + "': " + ErrnoMessage(spawn_error));
  }
  ProcessResult result;
  char buffer[8192];
  while (true) {
    const ssize_t n = read(fds[0], buffer, sizeof(buffer));
    if (n > 0) {
      AppendTail(buffer, static_cast<size_t>(n), max_output_bytes, &result.output);
    } else if (n == 0 || errno != EINTR) {
      break;
    }
  }
  close(fds[0]);
  if (result.output.size() > max_output_bytes) result.output.erase(0, result.output.size() - max_output_bytes);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

void ThrowProcessFailure(const std::vector<std::string>& argv, const ProcessResult& result, const std::string& what) {
  // The last few lines say why; the whole log would drown the message.
  // Stack traces (glog's "    @ 0x..." frames, as COLMAP prints on a failed
  // CHECK) say nothing to a user and would push the reason out.
  std::vector<std::string> lines;
  size_t begin = 0;
  while (begin < result.output.size()) {
    size_t end = result.output.find('\n', begin);
    if (end == std::string::npos) end = result.output.size();
    std::string line = result.output.substr(begin, end - begin);
    begin = end + 1;
    if (line.empty() || line.rfind("    @ ", 0) == 0 || line.rfind("*** ", 0) == 0) continue;
    lines.push_back(std::move(line));
  }
  std::string tail;
  for (size_t i = lines.size() > 8 ? lines.size() - 8 : 0; i < lines.size(); ++i) tail += "\n" + lines[i];
  throw Error(
      ErrorLocation{"", -1, what},
      argv[0] + " exited with status " + std::to_string(result.exit_code) + " (" + CommandLine(argv) + "):" + tail);
}

ProcessResult RunProcessOrThrow(const std::vector<std::string>& argv, const std::string& what) {
  ProcessResult result = RunProcess(argv);
  if (result.exit_code != 0) ThrowProcessFailure(argv, result, what);
  return result;
}

}  // namespace meshloc
