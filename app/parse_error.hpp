#pragma once
// The message of a command line CLI11 refused, for "tumbler: error: command line: ...".
#include <CLI/CLI.hpp>
#include <string>

namespace app {

// CLI11's own text, except where it misleads: the arguments a command does not take are
// listed in the order they were given (CLI11 2.1 lists them backwards: "cpu --backend"),
// and named with the command that does not take them.
std::string parse_error_message(const CLI::ParseError& e, const std::string& command);

}  // namespace app
