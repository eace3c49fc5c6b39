#pragma once
// The message of a command line CLI11 refused, for "tumbler: error: command line: ...".
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace app {

// CLI11's own text, except for arguments a command does not take (CLI::ExtrasError):
// those are named with the command and listed in the order given, each quoted where it
// is empty or holds a space (CLI11 2.1's own message lists them backwards, "cpu
// --backend"). `extras`: the refusing command's remaining() arguments, in order.
std::string parse_error_message(const CLI::ParseError& e, const std::string& command,
                                const std::vector<std::string>& extras);

}  // namespace app
