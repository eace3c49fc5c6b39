#include "engine/json_file.hpp"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <vector>

#include "engine/errors.hpp"

namespace engine {

namespace {

using json = nlohmann::json;

constexpr std::size_t kMaxJsonDepth = 64;

// RFC 6901: "~" -> "~0", "/" -> "~1".
std::string pointer_token(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~') out += "~0";
    else if (c == '/') out += "~1";
    else out += c;
  }
  return out;
}

// Tracks the JSON pointer while nlohmann parses, because a parsed object has already
// lost its duplicate keys (the last one silently wins).
class DuplicateKeyCheck {
 public:
  explicit DuplicateKeyCheck(const std::string& file) : file_(file) {}
  bool operator()(int, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        // Scene and study files nest a few levels; a file nested 100,000 deep crashed the
        // reader (a review, session 34): refused at the first level past the bound.
        if (frames_.size() >= kMaxJsonDepth)
          throw InputError(file_, pointer(),
                           "nested deeper than " + std::to_string(kMaxJsonDepth) +
                               " levels: expected a scene or study file (they nest a few levels)");
        frames_.push_back({event == json::parse_event_t::array_start, {}, 0, {}});
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        frames_.pop_back();
        next_element();
        break;
      case json::parse_event_t::key: {
        Frame& f = frames_.back();
        f.key = parsed.get<std::string>();
        if (!f.keys.insert(f.key).second)
          throw InputError(file_, pointer(), "duplicate key \"" + f.key + "\"");
        break;
      }
      case json::parse_event_t::value:
        next_element();
        break;
    }
    return true;
  }

 private:
  struct Frame {
    bool array;
    std::string key;
    std::size_t index;
    std::set<std::string> keys;
  };
  void next_element() {
    if (!frames_.empty() && frames_.back().array) ++frames_.back().index;
  }
  std::string pointer() const {
    std::string p;
    for (const Frame& f : frames_)
      p += "/" + (f.array ? std::to_string(f.index) : pointer_token(f.key));
    return p;
  }
  std::string file_;
  std::vector<Frame> frames_;
};

}  // namespace

json read_json_file(const std::string& path, const std::string& what) {
  // A directory opens as a stream on Linux and fails only at the first read, with the
  // standard library's message; say what was expected instead.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(path, "", "expected the " + what + " (a JSON file), found a directory");
  // Pipes are read like files, so that `tumbler run <(jq ... scene.json)` works; a named
  // pipe without a writer therefore waits for one, as cat does (left so on purpose).
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot open the " + what + ": " + std::strerror(errno));
  try {
    return json::parse(in, DuplicateKeyCheck(path));
  } catch (const json::exception& e) {
    // e.what() reads "[json.exception.parse_error.101] parse error at line L, column C: ..."
    const std::string w = e.what();
    const auto close = w.find("] ");
    throw InputError(path, "",
                     "invalid JSON: " + (close == std::string::npos ? w : w.substr(close + 2)));
  }
}

}  // namespace engine
