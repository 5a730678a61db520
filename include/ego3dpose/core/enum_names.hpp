#pragma once
// Config names of enum values: one table per enum, looked up both ways, with an error that
// lists the valid names (model variants, PE map representations).
//
// Thread contract: stateless functions over constant tables; safe from any thread.

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

namespace ego3dpose {

template <typename Enum>
struct EnumName {
  Enum value;
  const char* name;
};

// The value's name, or "unknown" for a value the table lacks.
template <typename Enum, size_t N>
std::string enum_to_name(const EnumName<Enum> (&table)[N], Enum value) {
  for (const auto& entry : table) {
    if (entry.value == value) return entry.name;
  }
  return "unknown";
}

// Throws std::invalid_argument: "unknown <what> '<name>' (valid: a, b, c)".
template <typename Enum, size_t N>
Enum enum_from_name(const EnumName<Enum> (&table)[N], std::string_view name,
                    std::string_view what) {
  std::string valid;
  for (const auto& entry : table) {
    if (name == entry.name) return entry.value;
    valid += valid.empty() ? "" : ", ";
    valid += entry.name;
  }
  throw std::invalid_argument("unknown " + std::string(what) + " '" + std::string(name) +
                              "' (valid: " + valid + ")");
}

}  // namespace ego3dpose
