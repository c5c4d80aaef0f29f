#include "libmesh/error.h"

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

Error::Error(ErrorLocation where, const std::string& message)
    : std::runtime_error(FormatError(where, message)), where_(std::move(where)), message_(message) {}

}  // namespace meshloc
