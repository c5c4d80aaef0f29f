#include "libmesh/error.h"

#include <cstring>

namespace meshloc {

std::string FormatError(const ErrorLocation& where, const std::string& message) {
  std::string out;
  if (!where.file.empty()) {
    out += where.file;
    if (where.line >= 0) out += ":" + std::to_string(where.line);
    out += ": ";
  }
  if (!where.element.empty()) out += where.element + ": ";
  out += message;
  return out;
}

std::string ErrnoMessage(int errnum) {
  char buffer[256];
  // glibc's GNU strerror_r returns the message, which may or may not live in
  // `buffer`.
  return ::strerror_r(errnum, buffer, sizeof(buffer));
}

Error::Error(ErrorLocation where, const std::string& message)
    : std::runtime_error(FormatError(where, message)), where_(std::move(where)), message_(message) {}

}  // namespace meshloc
