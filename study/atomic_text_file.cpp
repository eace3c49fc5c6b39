#include "study/atomic_text_file.hpp"

#include <stdexcept>
#include <system_error>

#include "study/hdf5_file.hpp"

namespace study {

// A unique temporary (two reporters of one study never share it), fsynced before the
// rename and removed if anything fails, as write_result does for the cache's files.
void write_text_atomically(const std::filesystem::path& path, const std::string& text) {
  const std::string tmp = write_temporary(path.string(), text.data(), text.size());
  try {
    rename_file(tmp, path.string());
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
  fsync_parent_dir(path.string());  // the rename survives a power cut too
}

}  // namespace study
