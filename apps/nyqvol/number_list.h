// Numbers in option values ("1,2,3", "64x64"): one reading and one message for every command.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace nyqvol::app {

/// `item` of the value `text` of `option` as a number.
/// @throw std::invalid_argument "OPTION 'TEXT': 'ITEM' is not a number"
inline double numberItem(const std::string& option, const std::string& text, const std::string& item) {
  try {
    std::size_t used = 0;
    const double v = std::stod(item, &used);
    if (used == item.size()) return v;
  } catch (const std::exception&) {
  }
  throw std::invalid_argument(option + " '" + text + "': '" + item + "' is not a number");
}

/// The items of `text` between `sep`s, each a number (numberItem()).
inline std::vector<double> splitNumbers(const std::string& option, const std::string& text, char sep) {
  std::vector<double> values;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, sep)) values.push_back(numberItem(option, text, item));
  return values;
}

/// The items joined by commas, as they were given ("4,2,1").
inline std::string joinItems(const std::vector<std::string>& items) {
  std::string text;
  for (std::size_t i = 0; i < items.size(); ++i) text += (i ? "," : "") + items[i];
  return text;
}

/// CLI11's already split items (->delimiter(',')), each a number; "none" alone, or nothing, is none.
inline std::vector<double> numberItems(const std::string& option, const std::vector<std::string>& items) {
  std::vector<double> values;
  if (items.empty() || (items.size() == 1 && (items[0].empty() || items[0] == "none"))) return values;
  const std::string text = joinItems(items);
  for (const std::string& item : items) values.push_back(numberItem(option, text, item));
  return values;
}

}  // namespace nyqvol::app
