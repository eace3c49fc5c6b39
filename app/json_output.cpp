#include "app/json_output.hpp"

#include <filesystem>

#include "study/atomic_text_file.hpp"

namespace app {

std::string write_json_output(const std::string& dir, const std::string& name, const nlohmann::json& j) {
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = std::filesystem::path(dir) / name;
  study::write_text_atomically(path, j.dump(2) + "\n");
  return path.string();
}

}  // namespace app
