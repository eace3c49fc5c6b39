#include "app/parse_error.hpp"

#include <algorithm>
#include <sstream>
#include <vector>

namespace app {

std::string parse_error_message(const CLI::ParseError& e, const std::string& command) {
  const std::string what = e.what();
  if (dynamic_cast<const CLI::ExtrasError*>(&e) == nullptr) return what;
  const std::size_t colon = what.find(": ");
  if (colon == std::string::npos) return what;
  std::istringstream words(what.substr(colon + 2));
  std::vector<std::string> extras;
  for (std::string w; words >> w;) extras.push_back(w);
  std::reverse(extras.begin(), extras.end());
  std::string given;
  for (const std::string& w : extras) given += (given.empty() ? "" : " ") + w;
  return "'" + command + "' does not take " + (extras.size() > 1 ? "these arguments: " : "this argument: ") + given;
}

}  // namespace app
