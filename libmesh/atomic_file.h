// Atomic output: write to a temporary file in the destination's folder, fsync
// it, then rename it over the destination. An interrupted or failed stage
// therefore never leaves a file that make or the render cache takes as done.
#pragma once

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

namespace meshloc {

// Usage:
//   AtomicOutputFile out("mesh.ply");
//   WriteSomething(out.temp_path());   // or out.stream() << ...
//   out.Commit();                      // fsync + rename; before this, nothing
//                                      // exists under "mesh.ply"
// If Commit() is never reached (exception, early return) the destructor
// removes the temporary file. The temporary name keeps the destination's
// extension (".<stem>.tmp-<pid>-<n>.<ext>") so libraries that choose a format
// by extension (OpenImageIO) write the right one, and it is a hidden file so
// no make pattern matches it.
class AtomicOutputFile {
 public:
  explicit AtomicOutputFile(std::filesystem::path destination);
  ~AtomicOutputFile();
  AtomicOutputFile(const AtomicOutputFile&) = delete;
  AtomicOutputFile& operator=(const AtomicOutputFile&) = delete;

  const std::filesystem::path& destination() const { return destination_; }
  const std::filesystem::path& temp_path() const { return temp_path_; }

  // A binary stream on the temporary file, opened on first use.
  std::ofstream& stream();

  // Flushes and closes the stream (if used), fsyncs the temporary file and its
  // folder, and renames it to the destination. Throws meshloc::Error naming
  // the destination on any failure (and removes the temporary file).
  void Commit();

 private:
  std::filesystem::path destination_;
  std::filesystem::path temp_path_;
  std::ofstream stream_;
  bool committed_ = false;
};

// Writes `contents` to `path` atomically.
void WriteFileAtomic(const std::filesystem::path& path, const std::string& contents);

// Runs `writer(temp_path)` and commits the result to `path` atomically; for
// libraries that write a file by name (OpenEXR, OpenImageIO, Draco helpers).
void WriteFileAtomicWith(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path& temp_path)>& writer);

}  // namespace meshloc
