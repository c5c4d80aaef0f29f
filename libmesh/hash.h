// Content hashing for caches and provenance: XXH3-128 (xxHash), written as
// 32 lowercase hex digits. Not cryptographic; it identifies content.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace meshloc {

std::string HashBytes(std::string_view bytes);
// Streams the file in 1 MiB blocks; throws meshloc::Error if unreadable.
std::string HashFile(const std::string& path);
// Hash of the canonical (sorted-key, compact) dump, so equal option sets hash
// equally whatever order they were built in.
std::string HashJson(const nlohmann::json& value);

// Incremental hashing of several parts (e.g. a mesh's arrays).
class Hasher {
 public:
  Hasher();
  ~Hasher();
  Hasher(const Hasher&) = delete;
  Hasher& operator=(const Hasher&) = delete;
  void Update(const void* data, size_t size);
  void Update(std::string_view bytes) { Update(bytes.data(), bytes.size()); }
  std::string HexDigest() const;

 private:
  void* state_;  // XXH3_state_t*, opaque here to keep xxhash.h out of headers
};

}  // namespace meshloc
