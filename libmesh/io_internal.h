// Building blocks shared by every libmesh file reader and writer (PLY, OBJ,
// OFF, XYZ, Draco, COLMAP models, hloc lists): whitespace and token
// handling, whole-token number parsing, byte-order aware loads and stores,
// one bounded-buffer file reader with the line and record readers built on
// it, and one chunked writer for atomic output files. Internal to libmesh;
// not part of the public API.
//
// Why by hand: meshes and models of millions of records are parsed in place
// with std::from_chars and written with std::to_chars, which costs several
// times less per number than iostream extraction and formatting and does not
// depend on the locale. Files are read front to back through one bounded
// buffer, so memory stays that of the result however large the file, and
// error messages are built only on failure, since the element being read
// changes with each of millions of records.
#pragma once

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <ostream>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <vector>

#include "libmesh/error.h"

namespace meshloc::mesh::io {

// ------------------------------------------------------------------- text

// The C locale's whitespace: ' ' and '\t' '\n' '\v' '\f' '\r', which are
// consecutive (two comparisons per character in the tokenizers' hot loops).
inline bool IsSpace(char c) {
  return c == ' ' || static_cast<unsigned char>(c - '\t') <= '\r' - '\t';
}

inline std::string_view TrimLeft(std::string_view s) {
  while (!s.empty() && IsSpace(s.front())) s.remove_prefix(1);
  return s;
}

inline std::string_view TrimRight(std::string_view s) {
  while (!s.empty() && IsSpace(s.back())) s.remove_suffix(1);
  return s;
}

inline std::string_view Trim(std::string_view s) {
  return TrimLeft(TrimRight(s));
}

inline bool IsBlank(std::string_view s) {
  return TrimLeft(s).empty();
}

// Removes everything from the first '#' on.
inline std::string_view StripComment(std::string_view s) {
  const size_t hash = s.find('#');
  return hash == std::string_view::npos ? s : s.substr(0, hash);
}

// The whitespace-separated tokens of a line, front to back. Copyable, so a
// reader can look ahead on a copy and keep it only if the tokens fit.
class Tokenizer {
 public:
  Tokenizer() = default;
  explicit Tokenizer(std::string_view line) : p_(line.data()), end_(line.data() + line.size()) {}

  bool Next(std::string_view* token) {
    while (p_ != end_ && IsSpace(*p_)) ++p_;
    if (p_ == end_) return false;
    const char* start = p_;
    while (p_ != end_ && !IsSpace(*p_)) ++p_;
    *token = std::string_view(start, static_cast<size_t>(p_ - start));
    return true;
  }
  // What is left of the line after the tokens taken so far, trimmed.
  std::string_view Rest() const { return Trim(std::string_view(p_, static_cast<size_t>(end_ - p_))); }
  // Upper bound on the tokens left (each takes a character and a separator).
  size_t MaxTokensLeft() const { return static_cast<size_t>(end_ - p_ + 1) / 2; }

 private:
  const char* p_ = nullptr;
  const char* end_ = nullptr;
};

// Splits at runs of whitespace; `fields` is reused so that a reader does not
// allocate per line.
inline void Split(std::string_view line, std::vector<std::string_view>* fields) {
  fields->clear();
  Tokenizer tokens(line);
  for (std::string_view field; tokens.Next(&field);) fields->push_back(field);
}

// The lines of an in-memory text ('\n' or "\r\n" terminated, the last one
// possibly unterminated), without their terminators; line numbers are
// 1-based.
class LineScanner {
 public:
  explicit LineScanner(std::string_view text) : text_(text) {}

  bool Next(std::string_view* line) {
    if (pos_ >= text_.size()) return false;
    const size_t end = text_.find('\n', pos_);
    const size_t stop = end == std::string_view::npos ? text_.size() : end;
    *line = text_.substr(pos_, stop - pos_);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos_ = stop + 1;
    ++line_number_;
    return true;
  }
  int64_t line_number() const { return line_number_; }

 private:
  std::string_view text_;
  size_t pos_ = 0;
  int64_t line_number_ = 0;
};

// "'token'" for error messages, cut to a readable length.
inline std::string Quote(std::string_view token) {
  constexpr size_t kMax = 40;
  std::string out = "'";
  out += token.substr(0, kMax);
  if (token.size() > kMax) out += "...";
  out += "'";
  return out;
}

// The extension of `path` in lower case, with its dot (".ply").
inline std::string LowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// ---------------------------------------------------------------- numbers

// The whole token as a T (no locale, no allocation), or false: empty,
// trailing characters, a sign on an unsigned type, or out of range. Beyond
// std::from_chars:
// - one leading '+' is accepted (some writers emit it), though not "+-1";
// - a float outside float's range is rounded as a cast from double would
//   (overflow gives +-inf, underflow +-0 or a denormal), also when it is
//   outside double's range, so that callers report every overflow as "not
//   finite" naming the element. Out-of-range doubles and integers are false.
// "nan" and "inf" parse; callers that need finite values check.
template <typename T>
bool ParseNumber(std::string_view token, T* value) {
  const char* begin = token.data();
  const char* const end = begin + token.size();
  if (end - begin >= 2 && *begin == '+' && begin[1] != '-') ++begin;
  const auto [ptr, ec] = std::from_chars(begin, end, *value);
  if (ec == std::errc()) return ptr == end;
  if constexpr (std::is_same_v<T, float>) {
    // Out of float range: the token is well formed (from_chars consumed it);
    // decide the value through double, or through the exponent's sign when
    // the token is out of double's range too.
    if (ec != std::errc::result_out_of_range || ptr != end) return false;
    const std::string_view number(begin, static_cast<size_t>(end - begin));
    double wide = 0.0;
    const auto [wide_ptr, wide_ec] = std::from_chars(begin, end, wide);
    if (wide_ec == std::errc::result_out_of_range) {
      const size_t e = number.find_first_of("eE");
      const bool tiny = e != std::string_view::npos && e + 1 < number.size() && number[e + 1] == '-';
      const bool negative = number.front() == '-';
      wide = tiny ? (negative ? -0.0 : 0.0) : (negative ? -HUGE_VAL : HUGE_VAL);
    } else if (wide_ec != std::errc() || wide_ptr != end) {
      return false;
    }
    *value = static_cast<float>(wide);
    return true;
  }
  return false;
}

// Room that ToChars needs for any integer, float or double.
inline constexpr size_t kMaxNumberChars = 32;

// Writes `value` at p, which has room for kMaxNumberChars, and returns the
// end: integers in decimal, floats and doubles in the shortest form that
// reads back to the same value, so text round trips are exact.
template <typename T>
char* ToChars(char* p, T value) {
  return std::to_chars(p, p + kMaxNumberChars, value).ptr;
}

// The same with printf's "%.<precision>g" (std::to_chars with the general
// format is specified to give the same characters).
inline char* ToChars(char* p, double value, int precision) {
  return std::to_chars(p, p + kMaxNumberChars, value, std::chars_format::general, precision).ptr;
}

template <typename T>
void AppendNumber(std::string* out, T value) {
  char text[kMaxNumberChars];
  out->append(text, ToChars(text, value));
}

// ------------------------------------------------------------- byte order

template <size_t kBytes>
using UintOfSize =
    std::conditional_t<kBytes == 1,
                       uint8_t,
                       std::conditional_t<kBytes == 2, uint16_t, std::conditional_t<kBytes == 4, uint32_t, uint64_t>>>;

template <typename U>
U ByteSwap(U v) {
  if constexpr (sizeof(U) == 1) {
    return v;
  } else if constexpr (sizeof(U) == 2) {
    return __builtin_bswap16(v);
  } else if constexpr (sizeof(U) == 4) {
    return __builtin_bswap32(v);
  } else {
    return __builtin_bswap64(v);
  }
}

// Whether data in `order` must be byte-swapped on this host.
constexpr bool NeedsSwap(std::endian order) {
  return order != std::endian::native;
}

// Reads a T stored at p (any alignment), swapping bytes when the file's byte
// order differs from the host's.
template <typename T, bool kSwap>
T Load(const char* p) {
  using U = UintOfSize<sizeof(T)>;
  U u;
  std::memcpy(&u, p, sizeof(T));
  if constexpr (kSwap) u = ByteSwap(u);
  return std::bit_cast<T>(u);
}

template <typename T>
void Store(T value, bool swap, char* p) {
  using U = UintOfSize<sizeof(T)>;
  U u = std::bit_cast<U>(value);
  if (swap) u = ByteSwap(u);
  std::memcpy(p, &u, sizeof(T));
}

// ------------------------------------------------------------ error names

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

// ---------------------------------------------------------------- reading

// Throws meshloc::Error naming `path` when it does not exist or is a folder,
// with those words; the COLMAP and hloc readers (and their callers' tests)
// word these two cases so.
inline const std::string& ExistingFile(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw Error({path}, "file does not exist");
  if (std::filesystem::is_directory(path, ec)) throw Error({path}, "is a folder, not a file");
  return path;
}

// An open file descriptor, closed on destruction.
class FileDescriptor {
 public:
  // Opens `path` for reading; throws meshloc::Error naming it when it cannot
  // be opened or is not a regular file.
  explicit FileDescriptor(const std::string& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw Error({path}, std::string("cannot open file: ") + ErrnoMessage(errno));
    struct stat info;
    if (::fstat(fd_, &info) != 0 || !S_ISREG(info.st_mode)) {
      ::close(fd_);
      throw Error({path}, "not a regular file");
    }
    size_ = static_cast<uint64_t>(info.st_size);
  }
  ~FileDescriptor() { ::close(fd_); }
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;

  const std::string& path() const { return path_; }
  // The size when the file was opened.
  uint64_t size() const { return size_; }

  // Reads up to n bytes; returns the count, 0 at the end of the file.
  size_t Read(char* out, size_t n) const {
    for (;;) {
      const ssize_t got = ::read(fd_, out, n);
      if (got >= 0) return static_cast<size_t>(got);
      if (errno != EINTR) throw Error({path_}, std::string("read failed: ") + ErrnoMessage(errno));
    }
  }

 private:
  std::string path_;
  int fd_ = -1;
  uint64_t size_ = 0;
};

// The bytes of `path`, for formats parsed from one in-memory buffer.
inline std::string ReadWholeFile(const std::string& path) {
  const FileDescriptor file(path);
  std::string data(static_cast<size_t>(file.size()), '\0');
  size_t done = 0;
  while (done < data.size()) {
    const size_t got = file.Read(data.data() + done, data.size() - done);
    if (got == 0) break;  // the file shrank while being read
    done += got;
  }
  data.resize(done);
  return data;
}

// Sequential reader over a file with one bounded buffer (grown only when a
// single request is larger), so reading a multi-GB mesh costs a few MB beyond
// the arrays it fills. Requests beyond the end of the file fail without
// allocating, which keeps absurd counts from exhausting memory.
class FileReader {
 public:
  static constexpr size_t kChunkBytes = size_t{8} << 20;

  explicit FileReader(const std::string& path) : file_(path) {
    // Small files get a small buffer: tools read many tiny files too.
    buffer_.resize(static_cast<size_t>(std::clamp<uint64_t>(file_.size(), 1, kChunkBytes)));
  }

  const std::string& path() const { return file_.path(); }
  uint64_t file_size() const { return file_.size(); }
  // File offset of data().
  uint64_t offset() const { return buffer_offset_ + pos_; }
  uint64_t remaining() const { return file_.size() - offset(); }
  // The buffered bytes not consumed yet; valid until the next Ensure.
  const char* data() const { return buffer_.data() + pos_; }
  size_t available() const { return end_ - pos_; }
  void Advance(size_t n) { pos_ += n; }

  // Makes at least n bytes available at data(); false if the file has fewer.
  bool Ensure(size_t n) { return end_ - pos_ >= n || Fill(n); }

  // Skips n bytes; false if the file has fewer.
  bool Skip(uint64_t n) {
    if (n > remaining()) return false;
    while (n > 0) {
      if (!Ensure(1)) return false;
      const size_t step = static_cast<size_t>(std::min<uint64_t>(n, available()));
      Advance(step);
      n -= step;
    }
    return true;
  }

  // Next line without its "\n" or "\r\n"; false at the end of the file. A
  // line longer than max_bytes throws (naming `line_number`), so a binary
  // file read as text fails fast instead of being buffered whole.
  bool ReadLine(std::string_view* line, size_t max_bytes, int64_t line_number) {
    size_t searched = 0;
    while (true) {
      const char* start = data();
      const void* nl = std::memchr(start + searched, '\n', available() - searched);
      if (nl != nullptr) {
        size_t len = static_cast<size_t>(static_cast<const char*>(nl) - start);
        Advance(len + 1);
        if (len > 0 && start[len - 1] == '\r') --len;
        *line = std::string_view(start, len);
        return true;
      }
      searched = available();
      if (searched > max_bytes) {
        throw Error({path(), line_number}, "line longer than " + std::to_string(max_bytes) + " bytes");
      }
      if (!Fill(searched + 1)) {
        if (available() == 0) return false;
        const size_t len = available();
        Advance(len);
        *line = std::string_view(buffer_.data() + pos_ - len, len);
        if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
        return true;
      }
    }
  }

 private:
  bool Fill(size_t n) {
    if (n > end_ - pos_ + (file_.size() - file_read_)) return false;
    std::memmove(buffer_.data(), buffer_.data() + pos_, end_ - pos_);
    buffer_offset_ += pos_;
    end_ -= pos_;
    pos_ = 0;
    if (buffer_.size() < n) buffer_.resize(std::max(n, 2 * buffer_.size()));
    while (end_ < n) {
      const size_t got = file_.Read(buffer_.data() + end_, buffer_.size() - end_);
      if (got == 0) return false;  // the file shrank while being read
      end_ += got;
      file_read_ += got;
    }
    return true;
  }

  FileDescriptor file_;
  uint64_t file_read_ = 0;      // bytes read from the file so far
  uint64_t buffer_offset_ = 0;  // file offset of buffer_[0]
  std::vector<char> buffer_;
  size_t pos_ = 0;
  size_t end_ = 0;
};

// The lines of a text file with 1-based line numbers.
class TextLineReader {
 public:
  explicit TextLineReader(const std::string& path) : in_(ExistingFile(path)) {}

  // The next line without surrounding whitespace (so "\r\n" line ends work);
  // false at the end of the file. The view is valid until the next call.
  bool NextLine(std::string_view* line) {
    // No length limit: a COLMAP POINTS2D line of a large image is many MB.
    if (!in_.ReadLine(line, std::numeric_limits<size_t>::max(), line_number_ + 1)) return false;
    *line = Trim(*line);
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
  FileReader in_;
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

// A little-endian binary file read front to back. Every read is
// bounds-checked; errors name the file, the element and the byte offset.
class BinaryReader {
 public:
  // Longest NUL-terminated string accepted; longer means a corrupt file.
  static constexpr size_t kMaxCStringBytes = size_t{1} << 16;

  explicit BinaryReader(const std::string& path) : in_(ExistingFile(path)) {}

  void set_element(ElementName element) { element_ = element; }
  uint64_t remaining() const { return in_.remaining(); }

  [[noreturn]] void Fail(const std::string& message) const {
    throw Error({in_.path(), -1, element_.ToString()},
                message + " (at byte offset " + std::to_string(in_.offset()) + ")");
  }

  template <typename T>
  T Read(const char* what) {
    if (!in_.Ensure(sizeof(T))) {
      Fail("truncated file: " + std::string(what) + " needs " + std::to_string(sizeof(T)) + " bytes, only " +
           std::to_string(remaining()) + " left");
    }
    const T value = Load<T, NeedsSwap(std::endian::little)>(in_.data());
    in_.Advance(sizeof(T));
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
        in_.Advance(text.size() + 1);
        return text;
      }
      scanned = end;
      if (scanned == kMaxCStringBytes) Fail(std::string(what) + " is longer than 64 KiB (corrupt file?)");
      if (!in_.Ensure(scanned + 1)) Fail("truncated file: " + std::string(what) + " has no NUL terminator");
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
    if (in_.Ensure(1)) Fail(std::to_string(remaining()) + " unexpected bytes after the last record");
  }

 private:
  FileReader in_;
  ElementName element_;
};

// ---------------------------------------------------------------- writing

// Output built in one buffer that grows to kFlushBytes (small files never
// allocate that much) and is then handed to `stream` whenever it is full, in
// multi-MB writes. Call Flush() before committing the file; the destructor
// does not flush, so an exception mid-write leaves nothing more on the
// (discarded) stream.
class ChunkedWriter {
 public:
  static constexpr size_t kFlushBytes = size_t{8} << 20;

  explicit ChunkedWriter(std::ostream& stream) : stream_(stream), buffer_(size_t{64} << 10) {}
  ChunkedWriter(const ChunkedWriter&) = delete;
  ChunkedWriter& operator=(const ChunkedWriter&) = delete;

  // Room for n bytes at the returned pointer; Commit(end) keeps those up to
  // `end`. For hot loops that format a whole record in place.
  char* Reserve(size_t n) {
    if (used_ + n > buffer_.size()) {
      if (buffer_.size() < kFlushBytes) {
        buffer_.resize(std::min(kFlushBytes, 2 * buffer_.size()));
      } else {
        Flush();
      }
      if (used_ + n > buffer_.size()) buffer_.resize(used_ + n);
    }
    return buffer_.data() + used_;
  }
  void Commit(const char* end) { used_ = static_cast<size_t>(end - buffer_.data()); }

  ChunkedWriter& Put(std::string_view s) {
    char* p = Reserve(s.size());
    std::memcpy(p, s.data(), s.size());
    Commit(p + s.size());
    return *this;
  }
  ChunkedWriter& Put(char c) {
    char* p = Reserve(1);
    *p = c;
    Commit(p + 1);
    return *this;
  }
  // Shortest round-trip form.
  ChunkedWriter& Put(float value) { return PutNumber(value); }
  ChunkedWriter& Put(double value) { return PutNumber(value); }
  // printf's "%.<precision>g".
  ChunkedWriter& Put(double value, int precision) {
    Commit(ToChars(Reserve(kMaxNumberChars), value, precision));
    return *this;
  }
  template <typename Int>
  ChunkedWriter& PutInt(Int value) {
    static_assert(std::is_integral_v<Int>);
    return PutNumber(value);
  }
  // The value's bytes in little-endian order.
  template <typename T>
  ChunkedWriter& PutBinary(T value) {
    char* p = Reserve(sizeof(T));
    Store(value, NeedsSwap(std::endian::little), p);
    Commit(p + sizeof(T));
    return *this;
  }
  ChunkedWriter& EndLine() { return Put('\n'); }

  void Flush() {
    stream_.write(buffer_.data(), static_cast<std::streamsize>(used_));
    used_ = 0;
  }

 private:
  template <typename T>
  ChunkedWriter& PutNumber(T value) {
    Commit(ToChars(Reserve(kMaxNumberChars), value));
    return *this;
  }

  std::ostream& stream_;
  std::vector<char> buffer_;
  size_t used_ = 0;
};

}  // namespace meshloc::mesh::io
