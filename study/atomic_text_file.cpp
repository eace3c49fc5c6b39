#include "study/atomic_text_file.hpp"

#include <fstream>
#include <stdexcept>
#include <system_error>

#include "study/hdf5_file.hpp"

namespace study {

// A unique temporary (two reporters of one study never share it), fsynced before the
// rename and removed if anything fails, as write_result does for the cache's files.
void write_text_atomically(const std::filesystem::path& path, const std::string& text) {
  const std::string tmp = temp_sibling_path(path.string());
  try {
    {
      std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
      f << text;
      f.flush();
      if (!f) throw std::runtime_error("cannot write " + tmp);
    }
    fsync_file(tmp);
    rename_file(tmp, path.string());
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

}  // namespace study
