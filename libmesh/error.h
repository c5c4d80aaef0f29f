// The error type every meshloc library throws for bad input.
//
// Libraries never abort or exit on bad input: they throw meshloc::Error,
// which names the file, the line (or record) and the element that caused the
// problem, so a tool main can print one clear line and return non-zero.
// Invariants inside hot loops use assert instead.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace meshloc {

// Where a problem was found. Every field is optional; `line` is a 1-based
// text line or a 0-based record index (`element` says which, e.g. "face 17").
struct ErrorLocation {
  std::string file;     // path of the file being read or written
  int64_t line = -1;    // 1-based text line, -1 if unknown / not a text file
  std::string element;  // e.g. "vertex 12", "property 'red'", "camera 3"
};

class Error : public std::runtime_error {
 public:
  Error(ErrorLocation where, const std::string& message);

  const ErrorLocation& where() const { return where_; }
  // The message without the location prefix.
  const std::string& message() const { return message_; }

 private:
  ErrorLocation where_;
  std::string message_;
};

// Formats "file:line: element: message", leaving out the empty parts.
std::string FormatError(const ErrorLocation& where, const std::string& message);

// The text of an errno value, thread-safe (std::strerror is not: readers and
// writers run on TBB worker threads).
std::string ErrnoMessage(int errnum);

// Throws Error{where, message} when `condition` is false.
inline void ThrowUnless(bool condition, const ErrorLocation& where, const std::string& message) {
  if (!condition) throw Error(where, message);
}

}  // namespace meshloc
