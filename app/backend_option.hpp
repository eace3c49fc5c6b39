#pragma once
// --backend cpu|cuda|auto, shared by every verb. auto = CUDA where this build has it and a
// device is present, else CPU.
#include <CLI/CLI.hpp>
#include <string>

#include "engine/simulation.hpp"

namespace app {

void add_backend_option(CLI::App& cmd, std::string& value);
void add_threads_option(CLI::App& cmd, int& value);
engine::Backend resolve_backend(const std::string& value);
void apply_threads(int threads);  // 0 = OpenMP's default

}  // namespace app
