#pragma once
// Writes a text file through a temporary name and a rename, so a reader (or a crash)
// never sees half a file.
#include <filesystem>
#include <string>

namespace study {

void write_text_atomically(const std::filesystem::path& path, const std::string& text);

}  // namespace study
