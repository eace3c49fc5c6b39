#pragma once
// The verbs of the `tumbler` executable. Each registers its options on a CLI11 subcommand
// and returns the process exit code: 0 success, 2 bad input, 3 instability.
#include <CLI/CLI.hpp>
#include <functional>

namespace app {

using Command = std::function<int()>;

Command add_run_command(CLI::App& root);
Command add_validate_command(CLI::App& root);
Command add_bench_command(CLI::App& root);
Command add_optimise_command(CLI::App& root);
Command add_sweep_command(CLI::App& root);
Command add_sample_command(CLI::App& root);
Command add_report_command(CLI::App& root);

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitUnstable = 3;

}  // namespace app
