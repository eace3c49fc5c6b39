#include "app/parse_error.hpp"

namespace app {

std::string parse_error_message(const CLI::ParseError& e, const std::string& command,
                                const std::vector<std::string>& extras) {
  if (dynamic_cast<const CLI::ExtrasError*>(&e) == nullptr || extras.empty()) return e.what();
  std::string given;
  for (const std::string& w : extras) {
    const bool quote = w.empty() || w.find_first_of(" \t") != std::string::npos;
    given += (given.empty() ? "" : " ") + (quote ? "'" + w + "'" : w);
  }
  return "'" + command + "' does not take " + (extras.size() > 1 ? "these arguments: " : "this argument: ") + given;
}

}  // namespace app
