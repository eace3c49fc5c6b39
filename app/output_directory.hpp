#pragma once
// Output directories named on the command line or in a study file (--out, --cache,
// cache_dir) are checked before anything runs or is written: a path that is a file, or
// lies under one, or under a directory this process cannot write, is bad input (exit 2)
// naming the option, instead of a filesystem error from deep inside a run (or after a
// study's every point). The check leaves nothing behind: it makes one directory in the
// nearest existing ancestor and removes it at once (access() alone says yes to root, and
// to a read-only or virtual file system), so a command that then fails for another
// reason leaves no empty directory.
#include <string>

namespace app {

// Throws engine::InputError(source, field, ...) unless `dir` is a writable directory or
// a path whose nearest existing ancestor is a writable directory.
void check_output_directory(const std::string& dir, const std::string& source,
                            const std::string& field);

}  // namespace app
