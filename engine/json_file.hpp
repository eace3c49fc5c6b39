#pragma once
// Reading a JSON input file (scene or study) strictly: an unreadable file, a syntax error
// (with its line and column) or a duplicate key (which nlohmann would silently resolve to
// the last one) is an InputError naming the file and, for duplicates, the JSON pointer.
#include <nlohmann/json.hpp>
#include <string>

namespace engine {

// what: "scene file", "study file", ... for the message.
nlohmann::json read_json_file(const std::string& path, const std::string& what);

}  // namespace engine
