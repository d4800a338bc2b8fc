/// @file json_fields.h
/// (internal) The JSON readers of the library (transfer functions, cameras) share these: one way
/// to parse and report malformed text, one way to read required numbers and arrays of numbers,
/// and one rule for keys they do not know: those are refused, naming the key and the allowed ones,
/// so that a typo ("fov" for "fov_y_deg", "opacity" for "extinction") is an error rather than a
/// silently different picture.
///
/// Every reader takes a `prefix`, the start of its messages, which names the text and the place
/// in it ("transfer function 'bone.json': point 3: "); every failure throws InputError.
#pragma once

#include <nyqvol/core/fwd.h>

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <initializer_list>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace nyqvol::detail {

/// Parses JSON text. A key given twice in one object is refused (the parser would keep the last
/// one silently: two "extinction" values, two "points" lists).
/// @throw InputError "<prefix>malformed JSON: <parser's message>" or
///        "<prefix>key 'KEY' appears twice in one object".
inline nlohmann::json parseJson(std::string_view text, const std::string& prefix) {
  std::vector<std::set<std::string>> objects;  // the keys of each object being parsed, innermost last
  std::string duplicate;
  const nlohmann::json::parser_callback_t noteKeys = [&](int, nlohmann::json::parse_event_t event,
                                                         nlohmann::json& parsed) {
    using Event = nlohmann::json::parse_event_t;
    if (event == Event::object_start)
      objects.emplace_back();
    else if (event == Event::object_end && !objects.empty())
      objects.pop_back();
    else if (event == Event::key && !objects.empty() && duplicate.empty() &&
             !objects.back().insert(parsed.get<std::string>()).second)
      duplicate = parsed.get<std::string>();
    return true;
  };
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end(), noteKeys);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(prefix + "malformed JSON: " + e.what());
  }
  if (!duplicate.empty()) throw InputError(prefix + "key '" + duplicate + "' appears twice in one object");
  return j;
}

/// The field `key` of `object`. @throw InputError "<prefix>missing field 'KEY'".
inline const nlohmann::json& requireField(const nlohmann::json& object, const char* key, const std::string& prefix) {
  const auto it = object.find(key);
  if (it == object.end()) throw InputError(prefix + "missing field '" + key + "'");
  return *it;
}

/// The number in field `key`. @throw InputError when missing, or "<prefix>'KEY' must be a number".
inline double requireNumber(const nlohmann::json& object, const char* key, const std::string& prefix) {
  const nlohmann::json& value = requireField(object, key, prefix);
  if (!value.is_number()) throw InputError(prefix + "'" + key + "' must be a number");
  return value.get<double>();
}

/// The N numbers of an array value.
/// @param what names the value in the message ("'color'", "color 3").
/// @param shape optional, appended to the message to show the meaning ("[r,g,b]").
/// @throw InputError "<prefix><what> must be an array of N numbers[ <shape>]".
template <std::size_t N>
std::array<double, N> numbersOf(const nlohmann::json& value, const std::string& what, const std::string& prefix,
                                const char* shape = nullptr) {
  bool ok = value.is_array() && value.size() == N;
  for (std::size_t i = 0; ok && i < N; ++i) ok = value[i].is_number();
  if (!ok)
    throw InputError(prefix + what + " must be an array of " + std::to_string(N) + " numbers" +
                     (shape ? std::string(" ") + shape : std::string()));
  std::array<double, N> numbers{};
  for (std::size_t i = 0; i < N; ++i) numbers[i] = value[i].get<double>();
  return numbers;
}

/// The N numbers in field `key`: requireField, then numbersOf with what = "'KEY'".
template <std::size_t N>
std::array<double, N> requireNumbers(const nlohmann::json& object, const char* key, const std::string& prefix,
                                     const char* shape = nullptr) {
  return numbersOf<N>(requireField(object, key, prefix), std::string("'") + key + "'", prefix, shape);
}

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

/// @throw InputError "<prefix>unknown field 'KEY' (allowed: ...)" for a key not in `allowed`.
inline void refuseUnknownFields(const nlohmann::json& object, std::initializer_list<const char*> allowed,
                                const std::string& prefix) {
  if (const std::string problem = unknownField(object, allowed); !problem.empty()) throw InputError(prefix + problem);
}

}  // namespace nyqvol::detail
