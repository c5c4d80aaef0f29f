// The PLY scalar types shared by the PLY reader (libmesh/ply_io.cc) and
// writer (libmesh/ply_write.cc): their names, sizes and ranges, and the
// dispatch from a PlyType to its C++ type. The generic pieces both build on
// (file reading, tokens, numbers, byte order, output) are in
// libmesh/io_internal.h. Internal to libmesh; not part of the public API.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace meshloc::mesh::ply_internal {

enum class PlyType : uint8_t { kChar, kUchar, kShort, kUshort, kInt, kUint, kFloat, kDouble };

struct PlyTypeInfo {
  const char* name;        // the PLY 1.0 name, used when writing and in PlyHeader
  const char* sized_name;  // the equivalent "int8"-style name
  size_t size;             // bytes in binary encodings
  bool is_integer;
  int64_t min;  // range of an integer type (unused for float types)
  int64_t max;
};

inline constexpr PlyTypeInfo kPlyTypes[] = {
    {"char", "int8", 1, true, INT8_MIN, INT8_MAX},
    {"uchar", "uint8", 1, true, 0, UINT8_MAX},
    {"short", "int16", 2, true, INT16_MIN, INT16_MAX},
    {"ushort", "uint16", 2, true, 0, UINT16_MAX},
    {"int", "int32", 4, true, INT32_MIN, INT32_MAX},
    {"uint", "uint32", 4, true, 0, UINT32_MAX},
    {"float", "float32", 4, false, 0, 0},
    {"double", "float64", 8, false, 0, 0},
};

inline const PlyTypeInfo& Info(PlyType type) {
  return kPlyTypes[static_cast<int>(type)];
}

// Accepts both spellings ("uchar" and "uint8"); false for anything else.
inline bool ParsePlyType(std::string_view name, PlyType* type) {
  for (int i = 0; i < 8; ++i) {
    if (name == kPlyTypes[i].name || name == kPlyTypes[i].sized_name) {
      *type = static_cast<PlyType>(i);
      return true;
    }
  }
  return false;
}

// Calls f.template operator()<T>() with the C++ type of a PLY type.
template <typename F>
decltype(auto) VisitPlyType(PlyType type, F&& f) {
  switch (type) {
    case PlyType::kChar:
      return f.template operator()<int8_t>();
    case PlyType::kUchar:
      return f.template operator()<uint8_t>();
    case PlyType::kShort:
      return f.template operator()<int16_t>();
    case PlyType::kUshort:
      return f.template operator()<uint16_t>();
    case PlyType::kInt:
      return f.template operator()<int32_t>();
    case PlyType::kUint:
      return f.template operator()<uint32_t>();
    case PlyType::kFloat:
      return f.template operator()<float>();
    case PlyType::kDouble:
      break;
  }
  return f.template operator()<double>();
}

}  // namespace meshloc::mesh::ply_internal
