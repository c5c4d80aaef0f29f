#include "libmesh/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>

#include "libmesh/error.h"

namespace meshloc {
namespace {

std::filesystem::path MakeTempPath(const std::filesystem::path& destination) {
  static std::atomic<uint64_t> counter{0};
  const std::filesystem::path folder = destination.parent_path();
  const std::string name = "." + destination.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                           std::to_string(counter.fetch_add(1)) + destination.extension().string();
  return folder / name;
}

void FsyncPath(const std::filesystem::path& path, bool directory, const std::filesystem::path& report_as) {
  const int fd = ::open(path.empty() ? "." : path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) {
    throw Error({report_as.string()}, std::string("cannot open for fsync: ") + ErrnoMessage(errno));
  }
  const int rc = ::fsync(fd);
  const int saved_errno = errno;
  ::close(fd);
  // Some file systems do not support fsync on folders (EINVAL); the rename is
  // still atomic there, so only a failure on the file itself is an error.
  if (rc != 0 && !(directory && saved_errno == EINVAL)) {
    throw Error({report_as.string()}, std::string("fsync failed: ") + ErrnoMessage(saved_errno));
  }
}

}  // namespace

AtomicOutputFile::AtomicOutputFile(std::filesystem::path destination)
    : destination_(std::move(destination)), temp_path_(MakeTempPath(destination_)) {
  if (destination_.filename().empty()) {
    throw Error({destination_.string()}, "output path names a folder, not a file");
  }
  const auto folder = destination_.parent_path();
  if (!folder.empty() && !std::filesystem::is_directory(folder)) {
    throw Error({destination_.string()}, "output folder does not exist: " + folder.string());
  }
}

AtomicOutputFile::~AtomicOutputFile() {
  if (!committed_) {
    if (stream_.is_open()) stream_.close();
    std::error_code ignored;
    std::filesystem::remove(temp_path_, ignored);
  }
}

std::ofstream& AtomicOutputFile::stream() {
  if (!stream_.is_open()) {
    stream_.open(temp_path_, std::ios::binary | std::ios::trunc);
    if (!stream_) {
      throw Error({destination_.string()},
                  "cannot create temporary file " + temp_path_.string() + ": " + ErrnoMessage(errno));
    }
  }
  return stream_;
}

void AtomicOutputFile::Commit() {
  if (committed_) throw Error({destination_.string()}, "output committed twice");
  if (stream_.is_open()) {
    stream_.flush();
    const bool ok = static_cast<bool>(stream_);
    stream_.close();
    if (!ok || stream_.fail()) {
      throw Error({destination_.string()}, "write failed (disk full?)");
    }
  }
  if (!std::filesystem::exists(temp_path_)) {
    throw Error({destination_.string()}, "nothing was written to the temporary file " + temp_path_.string());
  }
  FsyncPath(temp_path_, /*directory=*/false, destination_);
  std::error_code ec;
  std::filesystem::rename(temp_path_, destination_, ec);
  if (ec) throw Error({destination_.string()}, "cannot rename temporary file into place: " + ec.message());
  committed_ = true;
  FsyncPath(destination_.parent_path(), /*directory=*/true, destination_);
}

void WriteFileAtomic(const std::filesystem::path& path, const std::string& contents) {
  AtomicOutputFile out(path);
  out.stream().write(contents.data(), static_cast<std::streamsize>(contents.size()));
  out.Commit();
}

void WriteFileAtomicWith(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path& temp_path)>& writer) {
  AtomicOutputFile out(path);
  writer(out.temp_path());
  out.Commit();
}

}  // namespace meshloc
