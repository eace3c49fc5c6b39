#include "app/backend_option.hpp"

#include <cmath>

#include <omp.h>

#include <stdexcept>

#include "engine/backends.hpp"
#include "engine/errors.hpp"

namespace app {

void add_backend_option(CLI::App& cmd, std::string& value) {
  cmd.add_option("--backend", value, "cpu, cuda, or auto (CUDA where a device is present)")
      ->check(CLI::IsMember({"cpu", "cuda", "auto"}))
      ->capture_default_str();
}

namespace {

CLI::Validator finite_number(bool zero_allowed) {
  const std::string want = zero_allowed ? "a finite number >= 0" : "a finite number > 0";
  return CLI::Validator(
      [zero_allowed, want](std::string& text) -> std::string {
        double v = 0.0;
        if (!CLI::detail::lexical_cast(text, v) || !std::isfinite(v) || v < 0.0 || (v == 0.0 && !zero_allowed))
          return "expected " + want + ", found " + text;
        return {};
      },
      zero_allowed ? "NUMBER >= 0" : "NUMBER > 0");
}

}  // namespace

CLI::Validator finite_non_negative() { return finite_number(true); }
CLI::Validator finite_positive() { return finite_number(false); }

CLI::Validator whole_number(long long lo, long long hi) {
  const std::string want = "a whole number from " + std::to_string(lo) + " to " + std::to_string(hi);
  return CLI::Validator(
      [lo, hi, want](std::string& text) -> std::string {
        double v = 0.0;
        if (!CLI::detail::lexical_cast(text, v) || !std::isfinite(v) || v != std::floor(v) ||
            v < static_cast<double>(lo) || v > static_cast<double>(hi)) {
          return "expected " + want + ", found " + text;
        }
        // The integer CLI11 converts to next: "1e6" is no integer literal.
        text = std::to_string(static_cast<long long>(v));
        return {};
      },
      "INTEGER in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

CLI::Validator non_empty_path() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        return text.empty() ? "expected a path, found an empty value (leave the option out for its default)" : "";
      },
      "PATH");
}

void add_threads_option(CLI::App& cmd, int& value) {
  cmd.add_option("--threads", value, "OpenMP threads for the CPU backend (0 = all cores)")
      ->transform(whole_number(0, 4096));
}

engine::Backend resolve_backend(const std::string& value, const std::string& source, const std::string& field) {
  if (value == "cuda") {
    std::string why;
    if (!engine::cuda_backend_available(&why)) {
      throw engine::InputError(source, field,
                               "expected a backend this machine can run, found \"cuda\": " + why +
                                   " (use \"cpu\", or \"auto\": CUDA where a device is present)");
    }
  }
  return engine::backend_from_name(value);
}

void apply_threads(int threads) {
  if (threads > 0) omp_set_num_threads(threads);
}

void check_cuda_options(const engine::CudaExecution& e) {
  try {
    engine::check_cuda_execution(e);
  } catch (const std::invalid_argument& bad) {
    const std::string what = bad.what();
    const std::size_t colon = what.find(": ");
    throw engine::InputError("command line", what.substr(0, colon), what.substr(colon + 2));
  }
}

void add_pooling_options(CLI::App& cmd, engine::Pooling& value) {
  CLI::Option* on = cmd.add_flag_callback(
      "--pooled", [&value] { value = engine::Pooling::On; },
      "CUDA: evaluate the contacts of a warp's particles 32 at a time, whoever owns them (1 or 4 "
      "lanes, graph or plain path, default budget); default: pooled where measured faster (one "
      "lane with more than 7e4 particles on the card, engine/cuda_execution.hpp pools_by_default)");
  CLI::Option* off = cmd.add_flag_callback(
      "--no-pooled", [&value] { value = engine::Pooling::Off; },
      "CUDA: evaluate each particle's contacts by its own threads (the per-particle evaluation)");
  on->excludes(off);
}

}  // namespace app
