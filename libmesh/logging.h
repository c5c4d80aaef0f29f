// Logging through spdlog, to stderr. Libraries log through these helpers (or
// spdlog directly); tools choose the level from --quiet / --log_level.
#pragma once

#include <spdlog/spdlog.h>

#include <string>

namespace meshloc {

// "trace", "debug", "info", "warn", "error", "off"; throws meshloc::Error for
// anything else.
void SetLogLevel(const std::string& level);

}  // namespace meshloc
