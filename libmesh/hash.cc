#include "libmesh/hash.h"

#include <xxhash.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <vector>

#include "libmesh/error.h"

namespace meshloc {
namespace {

std::string ToHex(const XXH128_hash_t& h) {
  XXH128_canonical_t canonical;
  XXH128_canonicalFromHash(&canonical, h);
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out(32, '0');
  for (size_t i = 0; i < 16; ++i) {
    out[2 * i] = kDigits[canonical.digest[i] >> 4];
    out[2 * i + 1] = kDigits[canonical.digest[i] & 15];
  }
  return out;
}

}  // namespace

std::string HashBytes(std::string_view bytes) {
  return ToHex(XXH3_128bits(bytes.data(), bytes.size()));
}

std::string HashFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error({path}, std::string("cannot open for hashing: ") + ErrnoMessage(errno));
  Hasher hasher;
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const std::streamsize got = in.gcount();
    if (got > 0) hasher.Update(buffer.data(), static_cast<size_t>(got));
  }
  if (in.bad()) throw Error({path}, "read error while hashing");
  return hasher.HexDigest();
}

std::string HashJson(const nlohmann::json& value) {
  // nlohmann::json objects are std::map-backed: dump() is already key-sorted.
  return HashBytes(value.dump());
}

Hasher::Hasher() : state_(XXH3_createState()) {
  if (state_ == nullptr) throw std::bad_alloc();
  XXH3_128bits_reset(static_cast<XXH3_state_t*>(state_));
}

Hasher::~Hasher() {
  XXH3_freeState(static_cast<XXH3_state_t*>(state_));
}

void Hasher::Update(const void* data, size_t size) {
  XXH3_128bits_update(static_cast<XXH3_state_t*>(state_), data, size);
}

std::string Hasher::HexDigest() const {
  return ToHex(XXH3_128bits_digest(static_cast<XXH3_state_t*>(state_)));
}

}  // namespace meshloc
