// Low-level pieces of the PLY reader and writer (libmesh/ply_io.cc): the
// scalar types, byte-order aware loads, a bounded-buffer file reader and the
// ASCII number parsing. Internal to libmesh; not part of the public API.
#pragma once

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <vector>

#include "libmesh/error.h"

namespace meshloc::mesh::ply_internal {

enum class PlyType : uint8_t { kChar, kUchar, kShort, kUshort, kInt, kUint, kFloat, kDouble };

struct PlyTypeInfo {
  const char* name;        // the PLY 1.0 name, used when writing and in PlyHeader
  const char* sized_name;  // the equivalent "int8"-style name
  size_t size;             // bytes in binary encodings
  bool is_integer;
  int64_t min;  // range of an integer type (unused for float types)
  int64_t max;
};

inline constexpr PlyTypeInfo kPlyTypes[] = {
    {"char", "int8", 1, true, INT8_MIN, INT8_MAX},
    {"uchar", "uint8", 1, true, 0, UINT8_MAX},
    {"short", "int16", 2, true, INT16_MIN, INT16_MAX},
    {"ushort", "uint16", 2, true, 0, UINT16_MAX},
    {"int", "int32", 4, true, INT32_MIN, INT32_MAX},
    {"uint", "uint32", 4, true, 0, UINT32_MAX},
    {"float", "float32", 4, false, 0, 0},
    {"double", "float64", 8, false, 0, 0},
};

inline const PlyTypeInfo& Info(PlyType type) {
  return kPlyTypes[static_cast<int>(type)];
}

// Accepts both spellings ("uchar" and "uint8"); false for anything else.
inline bool ParsePlyType(std::string_view name, PlyType* type) {
  for (int i = 0; i < 8; ++i) {
    if (name == kPlyTypes[i].name || name == kPlyTypes[i].sized_name) {
      *type = static_cast<PlyType>(i);
      return true;
    }
  }
  return false;
}

// Calls f.template operator()<T>() with the C++ type of a PLY type.
template <typename F>
decltype(auto) VisitPlyType(PlyType type, F&& f) {
  switch (type) {
    case PlyType::kChar:
      return f.template operator()<int8_t>();
    case PlyType::kUchar:
      return f.template operator()<uint8_t>();
    case PlyType::kShort:
      return f.template operator()<int16_t>();
    case PlyType::kUshort:
      return f.template operator()<uint16_t>();
    case PlyType::kInt:
      return f.template operator()<int32_t>();
    case PlyType::kUint:
      return f.template operator()<uint32_t>();
    case PlyType::kFloat:
      return f.template operator()<float>();
    case PlyType::kDouble:
      break;
  }
  return f.template operator()<double>();
}

template <size_t kSize>
struct UintOfSize;
template <>
struct UintOfSize<1> {
  using type = uint8_t;
};
template <>
struct UintOfSize<2> {
  using type = uint16_t;
};
template <>
struct UintOfSize<4> {
  using type = uint32_t;
};
template <>
struct UintOfSize<8> {
  using type = uint64_t;
};

template <typename U>
inline U ByteSwap(U v) {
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

// Reads a T stored at p (any alignment), swapping bytes when the file's byte
// order differs from the host's.
template <typename T, bool kSwap>
inline T Load(const char* p) {
  using U = typename UintOfSize<sizeof(T)>::type;
  U u;
  std::memcpy(&u, p, sizeof(T));
  if constexpr (kSwap) u = ByteSwap(u);
  return std::bit_cast<T>(u);
}

template <typename T>
inline void Store(T value, bool swap, char* p) {
  using U = typename UintOfSize<sizeof(T)>::type;
  U u = std::bit_cast<U>(value);
  if (swap) u = ByteSwap(u);
  std::memcpy(p, &u, sizeof(T));
}

// Sequential reader over a file with one bounded buffer (grown only when a
// single request is larger), so reading a multi-GB mesh costs a few MB beyond
// the arrays it fills. Requests beyond the end of the file fail without
// allocating, which keeps absurd list counts from exhausting memory.
class PlyFileReader {
 public:
  static constexpr size_t kChunkBytes = size_t{8} << 20;

  explicit PlyFileReader(const std::string& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw Error({path}, std::string("cannot open file: ") + std::strerror(errno));
    struct stat info;
    if (::fstat(fd_, &info) != 0 || !S_ISREG(info.st_mode)) {
      ::close(fd_);
      throw Error({path}, "not a regular file");
    }
    file_size_ = static_cast<uint64_t>(info.st_size);
    // Small files get a small buffer: tools read many tiny PLYs too.
    buffer_.resize(static_cast<size_t>(std::clamp<uint64_t>(file_size_, 1, kChunkBytes)));
  }
  ~PlyFileReader() { ::close(fd_); }
  PlyFileReader(const PlyFileReader&) = delete;
  PlyFileReader& operator=(const PlyFileReader&) = delete;

  uint64_t file_size() const { return file_size_; }
  // File offset of data().
  uint64_t offset() const { return buffer_offset_ + pos_; }
  uint64_t remaining() const { return file_size_ - offset(); }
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
  // file that lacks end_header fails fast instead of being buffered whole.
  bool ReadLine(std::string_view* line, size_t max_bytes, int64_t line_number) {
    size_t searched = 0;
    while (true) {
      const char* start = data();
      const void* nl = std::memchr(start + searched, '\n', available() - searched);
      if (nl != nullptr) {
        size_t len = static_cast<const char*>(nl) - start;
        Advance(len + 1);
        if (len > 0 && start[len - 1] == '\r') --len;
        *line = std::string_view(start, len);
        return true;
      }
      searched = available();
      if (searched > max_bytes) {
        throw Error({path_, line_number}, "line longer than " + std::to_string(max_bytes) + " bytes");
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
    if (n > end_ - pos_ + (file_size_ - file_read_)) return false;
    std::memmove(buffer_.data(), buffer_.data() + pos_, end_ - pos_);
    buffer_offset_ += pos_;
    end_ -= pos_;
    pos_ = 0;
    if (buffer_.size() < n) buffer_.resize(std::max(n, 2 * buffer_.size()));
    while (end_ < n) {
      const ssize_t got = ::read(fd_, buffer_.data() + end_, buffer_.size() - end_);
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) throw Error({path_}, std::string("read failed: ") + std::strerror(errno));
      if (got == 0) return false;  // the file shrank while being read
      end_ += static_cast<size_t>(got);
      file_read_ += static_cast<uint64_t>(got);
    }
    return true;
  }

  std::string path_;
  int fd_ = -1;
  uint64_t file_size_ = 0;
  uint64_t file_read_ = 0;      // bytes read from the file so far
  uint64_t buffer_offset_ = 0;  // file offset of buffer_[0]
  std::vector<char> buffer_;
  size_t pos_ = 0;
  size_t end_ = 0;
};

// Whitespace-separated tokens of one ASCII line.
class Tokenizer {
 public:
  explicit Tokenizer(std::string_view line) : p_(line.data()), end_(line.data() + line.size()) {}
  bool Next(std::string_view* token) {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\r')) ++p_;
    if (p_ == end_) return false;
    const char* start = p_;
    while (p_ < end_ && *p_ != ' ' && *p_ != '\t' && *p_ != '\r') ++p_;
    *token = std::string_view(start, p_ - start);
    return true;
  }
  // Upper bound on the tokens left (each takes a character and a separator).
  size_t MaxTokensLeft() const { return static_cast<size_t>(end_ - p_ + 1) / 2; }

 private:
  const char* p_;
  const char* end_;
};

// std::from_chars with an optional leading '+', which from_chars rejects but
// some writers emit; the whole token must be consumed.
template <typename T>
inline bool ParseNumber(std::string_view token, T* value) {
  const char* begin = token.data();
  const char* end = begin + token.size();
  if (end - begin >= 2 && *begin == '+' && begin[1] != '-') ++begin;
  const auto [ptr, ec] = std::from_chars(begin, end, *value);
  return ec == std::errc() && ptr == end;
}

}  // namespace meshloc::mesh::ply_internal
