/// @file json_fields.h
/// (internal) The one rule every JSON reader of the library follows for keys it does not know: they
/// are refused, naming the key and the allowed ones, so that a typo ("fov" for "fov_y_deg",
/// "opacity" for "extinction") is an error rather than a silently different picture.
#pragma once

#include <nlohmann/json.hpp>

#include <initializer_list>
#include <string>

namespace nyqvol::detail {

/// "unknown field 'KEY' (allowed: a, b, c)" for the first key of `object` not in `allowed`, or "".
inline std::string unknownField(const nlohmann::json& object, std::initializer_list<const char*> allowed) {
  for (auto it = object.begin(); it != object.end(); ++it) {
    bool known = false;
    for (const char* k : allowed) known = known || it.key() == k;
    if (known) continue;
    std::string list;
    for (const char* k : allowed) list += std::string(list.empty() ? "" : ", ") + k;
    return "unknown field '" + it.key() + "' (allowed: " + list + ")";
  }
  return {};
}

}  // namespace nyqvol::detail
