#include "app/json_output.hpp"

#include <cstdio>
#include <filesystem>

#include "study/atomic_text_file.hpp"

namespace app {

void write_json_output(const std::string& dir, const std::string& name, const nlohmann::json& j) {
  std::fflush(stdout);
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = std::filesystem::path(dir) / name;
  study::write_text_atomically(path, j.dump(2) + "\n");
  std::fprintf(stderr, "wrote %s\n", path.string().c_str());
}

}  // namespace app
