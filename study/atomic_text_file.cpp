#include "study/atomic_text_file.hpp"

#include "study/hdf5_file.hpp"

namespace study {

// A unique temporary (two reporters of one study never share it), fsynced before the
// rename and removed if anything fails: the cache's commit (write_file_atomically).
void write_text_atomically(const std::filesystem::path& path, const std::string& text) {
  write_file_atomically(path.string(), text.data(), text.size());
}

}  // namespace study
