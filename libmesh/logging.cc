#include "libmesh/logging.h"

#include "libmesh/error.h"

namespace meshloc {

void SetLogLevel(const std::string& level) {
  const auto parsed = spdlog::level::from_str(level);
  // from_str maps unknown names to "off"; only accept "off" when asked for.
  if (parsed == spdlog::level::off && level != "off") {
    throw Error({"", -1, "--log_level"}, "unknown level '" + level + "' (trace, debug, info, warn, error, off)");
  }
  spdlog::set_level(parsed);
}

}  // namespace meshloc
