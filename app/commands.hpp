#pragma once
// The verbs of the `tumbler` executable. Each registers its options on a CLI11 subcommand
// and returns the process exit code: 0 success, 2 bad input, 3 instability.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace app {

using Command = std::function<int()>;

Command add_run_command(CLI::App& root);
Command add_validate_command(CLI::App& root);
Command add_bench_command(CLI::App& root);
Command add_optimise_command(CLI::App& root);
Command add_sweep_command(CLI::App& root);
Command add_sample_command(CLI::App& root);
Command add_report_command(CLI::App& root);
Command add_confirm_command(CLI::App& root);

// kExitOk when `verb` may run as started; kExitBadInput (after saying why, on rank 0) when
// an MPI launcher started several ranks of a verb or build that cannot share the work.
int refuse_mpi_launch(const std::string& verb);

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitUnstable = 3;
// A study command stopped by --stop-after before every point was evaluated: the finished
// points are cached, no table was written, the same command again continues.
inline constexpr int kExitStopped = 4;

}  // namespace app
