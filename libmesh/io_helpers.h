// Internal helpers shared by meshloc's file readers and writers (COLMAP
// models, hloc lists): buffered reading, line walking and field splitting
// with typed, located parsing (std::from_chars), a bounds-checked
// little-endian byte reader, and chunked atomic output. Not public API.
//
// Files are read front to back through a buffer of about 1 MiB and parsed in
// place with pointer arithmetic: several times faster than stream extraction
// on Aachen-sized inputs (millions of numbers), and memory stays that of the
// result however large the file. Error messages are built only on failure,
// since the element being read changes with every one of millions of
// records.
#pragma once

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"

namespace meshloc::mesh::internal {

// A file read front to back through a buffer that grows only when one
// request needs more than it holds. Throws meshloc::Error naming the path
// when the file is missing, a folder, or unreadable.
class FileReadBuffer {
 public:
  static constexpr size_t kChunkBytes = size_t{1} << 20;

  explicit FileReadBuffer(std::string path) : path_(std::move(path)), buffer_(kChunkBytes) {
    std::error_code ec;
    if (!std::filesystem::exists(path_, ec)) throw Error({path_}, "file does not exist");
    if (std::filesystem::is_directory(path_, ec)) throw Error({path_}, "is a folder, not a file");
    file_.reset(std::fopen(path_.c_str(), "rb"));
    if (!file_) throw Error({path_}, "cannot open: " + std::generic_category().message(errno));
    size_ = std::filesystem::file_size(path_, ec);
    if (ec) throw Error({path_}, "cannot get the file size: " + ec.message());
  }

  const std::string& path() const { return path_; }
  // The buffered bytes not consumed yet; valid until the next Ensure.
  const char* data() const { return buffer_.data() + begin_; }
  size_t available() const { return end_ - begin_; }
  // Bytes consumed so far, and those left by the size the file had when it
  // was opened.
  uint64_t offset() const { return offset_; }
  uint64_t remaining() const { return offset_ < size_ ? size_ - offset_ : 0; }

  void Consume(size_t n) {
    begin_ += n;
    offset_ += n;
  }

  // Buffers at least `n` bytes unless the file ends first; returns
  // available().
  size_t Ensure(size_t n) {
    if (available() >= n || at_end_) return available();
    std::memmove(buffer_.data(), data(), available());
    end_ = available();
    begin_ = 0;
    if (buffer_.size() < n) buffer_.resize(std::max(n, 2 * buffer_.size()));
    while (end_ < n && !at_end_) {
      const size_t got = std::fread(buffer_.data() + end_, 1, buffer_.size() - end_, file_.get());
      if (got == 0) {
        if (std::ferror(file_.get())) throw Error({path_}, "read failed: " + std::generic_category().message(errno));
        at_end_ = true;
      }
      end_ += got;
    }
    return available();
  }

 private:
  struct Closer {
    void operator()(std::FILE* file) const { std::fclose(file); }
  };
  std::string path_;
  std::unique_ptr<std::FILE, Closer> file_;
  std::vector<char> buffer_;
  size_t begin_ = 0;
  size_t end_ = 0;
  uint64_t offset_ = 0;
  uint64_t size_ = 0;
  bool at_end_ = false;
};

// What a reader is looking at, for error messages: "image 12" once the id is
// known, "image record 3" (0-based position in the file) before it is, or a
// bare word such as "header".
struct ElementName {
  const char* kind = "";
  uint64_t number = 0;
  bool numbered = false;
  bool is_record = false;

  static ElementName Id(const char* kind, uint64_t id) { return {kind, id, true, false}; }
  static ElementName Record(const char* kind, uint64_t index) { return {kind, index, true, true}; }

  std::string ToString() const {
    if (!numbered) return kind;
    return std::string(kind) + (is_record ? " record " : " ") + std::to_string(number);
  }
};

// ------------------------------------------------------------------- text

inline bool IsSpace(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

inline std::string_view Trim(std::string_view s) {
  while (!s.empty() && IsSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsSpace(s.back())) s.remove_suffix(1);
  return s;
}

// Splits at runs of whitespace; `fields` is reused so that a reader does not
// allocate per line.
inline void Split(std::string_view line, std::vector<std::string_view>* fields) {
  fields->clear();
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    const size_t begin = i;
    while (i < line.size() && !IsSpace(line[i])) ++i;
    if (i > begin) fields->push_back(line.substr(begin, i - begin));
  }
}

// The whole field as a T, or false (empty, trailing characters, out of
// range, a sign on an unsigned type). No locale, no allocation.
template <typename T>
bool ParseNumber(std::string_view field, T* value) {
  const char* end = field.data() + field.size();
  const auto [ptr, ec] = std::from_chars(field.data(), end, *value);
  return ec == std::errc() && ptr == end && !field.empty();
}

// The lines of a file with 1-based line numbers.
class TextLineReader {
 public:
  explicit TextLineReader(std::string path) : in_(std::move(path)) {}

  // The next line without surrounding whitespace (so "\r\n" line ends work);
  // false at the end of the file. The view is valid until the next call.
  bool NextLine(std::string_view* line) {
    size_t scanned = 0;  // buffered bytes known to hold no newline
    const char* newline = nullptr;
    for (;;) {
      newline = static_cast<const char*>(std::memchr(in_.data() + scanned, '\n', in_.available() - scanned));
      if (newline != nullptr) break;
      scanned = in_.available();
      if (in_.Ensure(scanned + 1) == scanned) break;  // the file ends without a final newline
    }
    if (newline == nullptr && in_.available() == 0) return false;
    const size_t length = newline != nullptr ? size_t(newline - in_.data()) : in_.available();
    *line = Trim(std::string_view(in_.data(), length));
    in_.Consume(newline != nullptr ? length + 1 : length);
    ++line_number_;
    return true;
  }

  // The next line that is neither blank nor a '#' comment.
  bool NextDataLine(std::string_view* line) {
    while (NextLine(line)) {
      if (!line->empty() && line->front() != '#') return true;
    }
    return false;
  }

  const std::string& path() const { return in_.path(); }
  int64_t line_number() const { return line_number_; }

 private:
  FileReadBuffer in_;
  int64_t line_number_ = 0;
};

// The fields of one line and typed access to them; errors name the file,
// the line and the element. Valid while the reader lives.
class LineFields {
 public:
  // Splits `line`, the reader's current line; `element` may carry over the
  // element being read from a previous line.
  void Reset(const TextLineReader& in, std::string_view line, ElementName element = {}) {
    path_ = &in.path();
    line_number_ = in.line_number();
    element_ = element;
    Split(line, &fields_);
  }
  void set_element(ElementName element) { element_ = element; }
  const ElementName& element() const { return element_; }
  size_t size() const { return fields_.size(); }
  std::string_view operator[](size_t i) const { return fields_[i]; }

  [[noreturn]] void Fail(const std::string& message) const {
    throw Error({*path_, line_number_, element_.ToString()}, message);
  }

  template <typename T>
  T Integer(size_t i, const char* what) const {
    T value{};
    if (!ParseNumber(fields_[i], &value)) {
      Fail(std::string(what) + " '" + std::string(fields_[i]) + "' is not an integer in [" +
           std::to_string(std::numeric_limits<T>::min()) + ", " + std::to_string(std::numeric_limits<T>::max()) + "]");
    }
    return value;
  }

  // Any double, including inf and nan.
  double Double(size_t i, const char* what) const {
    double value = 0.0;
    if (!ParseNumber(fields_[i], &value))
      Fail(std::string(what) + " '" + std::string(fields_[i]) + "' is not a number");
    return value;
  }

  double FiniteDouble(size_t i, const char* what) const {
    const double value = Double(i, what);
    if (!std::isfinite(value)) Fail(std::string(what) + " '" + std::string(fields_[i]) + "' is not finite");
    return value;
  }

 private:
  const std::string* path_ = nullptr;
  int64_t line_number_ = -1;
  ElementName element_;
  std::vector<std::string_view> fields_;
};

// ----------------------------------------------------------------- binary

static_assert(std::endian::native == std::endian::little,
              "the binary formats read here are little-endian and copied as they are");

// A little-endian file read front to back. Every read is bounds-checked;
// errors name the file, the element and the byte offset.
class BinaryReader {
 public:
  // Longest NUL-terminated string accepted; longer means a corrupt file.
  static constexpr size_t kMaxCStringBytes = size_t{1} << 16;

  explicit BinaryReader(std::string path) : in_(std::move(path)) {}

  void set_element(ElementName element) { element_ = element; }
  uint64_t remaining() const { return in_.remaining(); }

  [[noreturn]] void Fail(const std::string& message) const {
    throw Error({in_.path(), -1, element_.ToString()},
                message + " (at byte offset " + std::to_string(in_.offset()) + ")");
  }

  template <typename T>
  T Read(const char* what) {
    if (in_.available() < sizeof(T) && in_.Ensure(sizeof(T)) < sizeof(T)) {
      Fail("truncated file: " + std::string(what) + " needs " + std::to_string(sizeof(T)) + " bytes, only " +
           std::to_string(in_.available()) + " left");
    }
    T value;
    std::memcpy(&value, in_.data(), sizeof(T));
    in_.Consume(sizeof(T));
    return value;
  }

  // Characters up to a NUL, which is consumed.
  std::string ReadCString(const char* what) {
    size_t scanned = 0;
    for (;;) {
      const size_t end = std::min(in_.available(), kMaxCStringBytes);
      const auto* nul = static_cast<const char*>(std::memchr(in_.data() + scanned, '\0', end - scanned));
      if (nul != nullptr) {
        std::string text(in_.data(), nul);
        in_.Consume(text.size() + 1);
        return text;
      }
      scanned = end;
      if (scanned == kMaxCStringBytes) Fail(std::string(what) + " is longer than 64 KiB (corrupt file?)");
      if (in_.Ensure(scanned + 1) == scanned) Fail("truncated file: " + std::string(what) + " has no NUL terminator");
    }
  }

  // Rejects `count` records of at least `min_bytes_each` that cannot fit in
  // the rest of the file, so that a corrupt count never causes a huge
  // allocation.
  void CheckCount(uint64_t count, uint64_t min_bytes_each, const char* what) const {
    if (count > remaining() / min_bytes_each) {
      Fail("truncated or corrupt file: " + std::to_string(count) + " " + what + " need at least " +
           std::to_string(min_bytes_each) + " bytes each, only " + std::to_string(remaining()) + " bytes left");
    }
  }

  void ExpectEnd() {
    element_ = ElementName{};
    if (in_.Ensure(1) != 0) {
      Fail(std::to_string(std::max<uint64_t>(remaining(), in_.available())) +
           " unexpected bytes after the last record");
    }
  }

 private:
  FileReadBuffer in_;
  ElementName element_;
};

// ----------------------------------------------------------------- output

// Output built in memory in chunks of about 1 MiB and handed to an atomic
// file's stream, so memory stays small however large the file. Nothing
// appears under `path` before file().Commit().
class ChunkedOutput {
 public:
  static constexpr size_t kChunkBytes = size_t{1} << 20;

  explicit ChunkedOutput(const std::string& path) : file_(path) { buffer_.reserve(kChunkBytes + 4096); }

  std::string& buffer() { return buffer_; }
  AtomicOutputFile& file() { return file_; }

  void MaybeFlush() {
    if (buffer_.size() >= kChunkBytes) Flush();
  }
  void Flush() {
    file_.stream().write(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
    buffer_.clear();
  }

 private:
  AtomicOutputFile file_;
  std::string buffer_;
};

template <typename T>
void PutBinary(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

template <typename T>
void PutInteger(std::string& out, T value) {
  char text[24];
  const auto result = std::to_chars(text, text + sizeof(text), value);
  out.append(text, result.ptr);
}

}  // namespace meshloc::mesh::internal
