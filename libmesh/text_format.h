// Whole-file text scanning and fast number formatting shared by the OBJ, OFF
// and XYZ readers and writers (internal to libmesh).
//
// Text meshes of millions of faces are parsed from one in-memory buffer with
// std::from_chars and written with std::to_chars into a large string that is
// flushed in blocks: iostream extraction and formatting cost several times
// more per number and are locale-dependent.
#pragma once

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <string_view>
#include <system_error>

#include "libmesh/error.h"

namespace meshloc::mesh::text {

// The bytes of `path`; throws meshloc::Error naming the file when it cannot
// be opened or read.
inline std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error({path}, std::string("cannot open file: ") + std::strerror(errno));
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) throw Error({path}, "cannot determine the file size");
  in.seekg(0);
  std::string data(static_cast<size_t>(size), '\0');
  if (size > 0 && !in.read(data.data(), size)) throw Error({path}, "read failed");
  return data;
}

inline bool IsSpace(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

inline std::string_view Trim(std::string_view s) {
  while (!s.empty() && IsSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsSpace(s.back())) s.remove_suffix(1);
  return s;
}

// Removes everything from the first '#' on.
inline std::string_view StripComment(std::string_view s) {
  const size_t hash = s.find('#');
  return hash == std::string_view::npos ? s : s.substr(0, hash);
}

// Iterates the lines of a buffer ('\n' or "\r\n" terminated, the last one
// possibly unterminated); line numbers are 1-based.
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

// Splits a line into whitespace-separated tokens.
class Tokenizer {
 public:
  explicit Tokenizer(std::string_view line) : rest_(line) {}

  bool Next(std::string_view* token) {
    size_t i = 0;
    while (i < rest_.size() && IsSpace(rest_[i])) ++i;
    if (i == rest_.size()) {
      rest_ = {};
      return false;
    }
    size_t j = i;
    while (j < rest_.size() && !IsSpace(rest_[j])) ++j;
    *token = rest_.substr(i, j - i);
    rest_.remove_prefix(j);
    return true;
  }
  // What is left of the line after the tokens taken so far, trimmed.
  std::string_view Rest() const { return Trim(rest_); }
  bool AtEnd() const { return Rest().empty(); }

 private:
  std::string_view rest_;
};

// Parses the whole token as a number. Accepts a leading '+' (from_chars does
// not), "nan" and "inf" (callers check finiteness so they can name the line),
// and values that underflow float (parsed through double, giving 0 or a
// denormal) or overflow it (giving +-inf).
inline bool ParseFloat(std::string_view token, float* value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, *value);
  if (ec != std::errc::result_out_of_range) return ec == std::errc() && ptr == end;
  // Out of float range: the token is well formed (from_chars consumed it);
  // decide the value through double, or through the exponent's sign when the
  // token is out of double's range too.
  if (ptr != end) return false;
  double wide = 0.0;
  auto [wide_ptr, wide_ec] = std::from_chars(token.data(), end, wide);
  if (wide_ec == std::errc::result_out_of_range) {
    const size_t e = token.find_first_of("eE");
    const bool tiny = e != std::string_view::npos && e + 1 < token.size() && token[e + 1] == '-';
    const bool negative = token.front() == '-';
    wide = tiny ? (negative ? -0.0 : 0.0) : (negative ? -HUGE_VAL : HUGE_VAL);
  } else if (wide_ec != std::errc() || wide_ptr != end) {
    return false;
  }
  *value = static_cast<float>(wide);
  return true;
}

inline bool ParseDouble(std::string_view token, double* value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

template <typename Int>
bool ParseInt(std::string_view token, Int* value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

// "'tok'" for error messages, cut to a readable length.
inline std::string Quote(std::string_view token) {
  constexpr size_t kMax = 40;
  std::string out = "'";
  out += token.substr(0, kMax);
  if (token.size() > kMax) out += "...";
  out += "'";
  return out;
}

// Appends formatted numbers to a buffer that is flushed to `stream` in blocks
// of about 1 MiB. Floats are written in the shortest form that reads back to
// the same float (std::to_chars), so text round trips are exact. Call
// Flush() before committing the file; the destructor does not flush, so an
// exception mid-write leaves nothing more on the (discarded) stream.
class TextWriter {
 public:
  explicit TextWriter(std::ostream& stream) : stream_(stream) { buffer_.reserve(kBlock + 256); }
  ~TextWriter() = default;
  TextWriter(const TextWriter&) = delete;
  TextWriter& operator=(const TextWriter&) = delete;

  TextWriter& Put(std::string_view s) {
    buffer_.append(s);
    MaybeFlush();
    return *this;
  }
  TextWriter& Put(char c) {
    buffer_.push_back(c);
    return *this;
  }
  TextWriter& Put(float value) {
    char tmp[32];
    auto [ptr, ec] = std::to_chars(tmp, tmp + sizeof(tmp), value);
    (void)ec;  // 32 characters always suffice for a float
    buffer_.append(tmp, ptr);
    return *this;
  }
  template <typename Int>
  TextWriter& PutInt(Int value) {
    char tmp[24];
    auto [ptr, ec] = std::to_chars(tmp, tmp + sizeof(tmp), value);
    (void)ec;  // 24 characters always suffice for a 64-bit integer
    buffer_.append(tmp, ptr);
    return *this;
  }
  // Ends a line and flushes a full block.
  TextWriter& EndLine() {
    buffer_.push_back('\n');
    MaybeFlush();
    return *this;
  }
  void Flush() {
    stream_.write(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
    buffer_.clear();
  }

 private:
  static constexpr size_t kBlock = size_t{1} << 20;
  void MaybeFlush() {
    if (buffer_.size() >= kBlock) Flush();
  }
  std::ostream& stream_;
  std::string buffer_;
};

}  // namespace meshloc::mesh::text
