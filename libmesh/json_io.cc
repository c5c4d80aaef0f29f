#include "libmesh/json_io.h"

#include <fstream>
#include <sstream>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"

namespace meshloc {

void WriteJsonFile(const Json& value, const std::string& path) {
  WriteFileAtomic(path, value.dump(2) + "\n");
}

Json ReadJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error({path}, "cannot open JSON file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  try {
    return Json::parse(buffer.str());
  } catch (const Json::parse_error& e) {
    throw Error({path, -1, "byte " + std::to_string(e.byte)}, "invalid JSON");
  }
}

}  // namespace meshloc
