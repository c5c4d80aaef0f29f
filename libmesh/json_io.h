// JSON reports and sidecars through nlohmann::json.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace meshloc {

using Json = nlohmann::json;

// Pretty-printed (2 spaces) with a trailing newline, written atomically.
void WriteJsonFile(const Json& value, const std::string& path);
// Throws meshloc::Error with file and the parser's byte offset on bad JSON.
Json ReadJsonFile(const std::string& path);

}  // namespace meshloc
