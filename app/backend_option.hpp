#pragma once
// --backend cpu|cuda|auto, shared by every verb. auto = CUDA where this build has it and a
// device is present, else CPU.
#include <CLI/CLI.hpp>
#include <string>

#include "engine/cuda_execution.hpp"
#include "engine/simulation.hpp"

namespace app {

void add_backend_option(CLI::App& cmd, std::string& value);
void add_threads_option(CLI::App& cmd, int& value);
// A number of seconds or a count >= 0 (> 0). In place of CLI::NonNegativeNumber and
// CLI::PositiveNumber: those let "nan" through (NaN < 0 is false), and a NaN time would
// silently mean "never" (--stop-after, --checkpoint-every); and their message prints the
// range's upper end, the largest double, in 309 digits.
CLI::Validator finite_non_negative();
CLI::Validator finite_positive();
// A count: a whole number from lo to hi ("expected a whole number from 1 to 1024, found
// 1.5"), checked on the text before CLI11 converts it, whose own message for "1.5" names
// no expectation ("Could not convert"). Written as a number ("1e6" is a million).
CLI::Validator whole_number(long long lo, long long hi);
// A path option's value must not be empty: "" was read as "not given" (--out "" wrote to
// the default directory, over an earlier run there).
CLI::Validator non_empty_path();
// The most points or scenes one process runs at once (--concurrent): each is a thread
// (and on the CUDA backend a stream), and far more threads than that only fail to start.
inline constexpr long long kMaxConcurrent = 1024;
// The backend named by `value` (cpu, cuda, auto). One this machine cannot run (cuda without
// a device, or in a build without the CUDA backend) is bad input (engine::InputError,
// exit 2) naming where the choice came from: `source` and `field` (the command line's
// --backend by default, a study file's /backend).
engine::Backend resolve_backend(const std::string& value, const std::string& source = "command line",
                                const std::string& field = "--backend");
void apply_threads(int threads);  // 0 = OpenMP's default
// --lanes, --blocks-per-sm, --pooled together (engine::check_cuda_execution): a
// combination the step kernels are not compiled for is bad input (exit 2) before anything
// runs, whichever backend the command ends up on, rather than a failure of every point.
void check_cuda_options(const engine::CudaExecution& e);
// --pooled / --no-pooled (one of them at most): engine::Pooling On / Off; neither leaves
// Auto (engine::resolved_pooled: pooled where it was measured faster).
void add_pooling_options(CLI::App& cmd, engine::Pooling& value);

}  // namespace app
