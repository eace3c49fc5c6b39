#include "app/output_directory.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "engine/errors.hpp"

namespace app {

void check_output_directory(const std::string& dir, const std::string& source,
                            const std::string& field) {
  namespace fs = std::filesystem;
  auto fail = [&](const std::string& why) {
    throw engine::InputError(source, field, "expected an output directory (existing or to be made), " + why);
  };
  if (dir.empty()) fail("found an empty path");
  std::error_code ec;
  fs::path p = fs::absolute(fs::path(dir), ec);
  if (ec) fail("cannot resolve '" + dir + "': " + ec.message());
  // Every name on the path fits a directory entry (NAME_MAX, 255 bytes on Linux): the
  // study layer makes the directories only after its points have run.
  for (const fs::path& part : p) {
    if (part.native().size() > 255)
      fail("but the name '" + part.native().substr(0, 40) + "...' on its path is " +
           std::to_string(part.native().size()) + " bytes, more than a directory entry holds (255)");
  }
  // The path itself, or its nearest existing ancestor, decides.
  for (fs::path at = p;; at = at.parent_path()) {
    const fs::file_status st = fs::status(at, ec);
    // A link to nothing is not a missing directory: making one there fails ("File exists").
    if (!fs::exists(st) && fs::is_symlink(fs::symlink_status(at, ec)))
      fail("but '" + at.string() + "' is a symbolic link to nothing");
    if (fs::exists(st)) {
      if (!fs::is_directory(st))
        fail(at == p ? "found a file: '" + dir + "'"
                     : "but '" + at.string() + "' on its path is a file");
      if (::access(at.c_str(), W_OK | X_OK) != 0)
        fail("but '" + at.string() + "' is not writable by this user");
      // access() says yes to root everywhere, and nothing of a read-only or virtual file
      // system (/proc): a directory made and removed at once says what the run would meet.
      std::string probe = (at / ".tumbler-probe-XXXXXX").string();
      if (::mkdtemp(probe.data()) == nullptr)
        fail("but '" + at.string() + "' does not take new directories (" + std::strerror(errno) + ")");
      ::rmdir(probe.c_str());
      return;
    }
    if (at == at.parent_path()) fail("found no existing directory on the path '" + dir + "'");
  }
}

}  // namespace app
