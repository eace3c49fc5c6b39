// tumbler validate: the physics validation cases as a table (or JSON); exit 0 iff all pass.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
#include "app/json_output.hpp"
#include "app/output_directory.hpp"
#include "engine/scene_file.hpp"
#include "engine/validation/validation_cases.hpp"
#include "study/fidelity_levels.hpp"

namespace app {

namespace {

struct ValidateArgs {
  std::string backend = "cpu";
  std::string base_case = std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json";
  bool json = false;
  int threads = 0;
  std::string repose_scene;  // set: measure the dynamic angle of repose of this scene instead
  std::string out;  // --out: also DIR/validation.json (DIR/repose.json with --repose)
};

// The dynamic angle of repose of one revolution (engine::validation's protocol): a
// measurement for comparing backends on scenes too large for a test, not a pass/fail case.
int repose(const ValidateArgs& a) {
  const engine::Scene s = study::read_labelled_scene_file(a.repose_scene);
  const auto m = engine::validation::revolution_angle_of_repose(s, resolve_backend(a.backend));
  const bool measured = std::isfinite(m.angle_degrees);
  const auto revolutions = [](std::size_t k) { return 0.6 + 0.1 * static_cast<double>(k); };  // of sample k
  nlohmann::json j = {{"scene", s.name}, {"device", m.device}, {"particles", s.particles.count},
                      {"min_columns", m.min_columns}};
  // A sample without a fitted surface is null (JSON has no NaN), and so is the mean then.
  j["angle_degrees"] = measured ? nlohmann::json(m.angle_degrees) : nlohmann::json(nullptr);
  for (std::size_t k = 0; k < m.samples.size(); ++k) {
    j["samples"].push_back({{"revolutions", revolutions(k)},
                            {"angle_degrees", std::isfinite(m.samples[k]) ? nlohmann::json(m.samples[k])
                                                                           : nlohmann::json(nullptr)}});
  }
  if (a.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    for (std::size_t k = 0; k < m.samples.size(); ++k) {
      if (std::isfinite(m.samples[k])) {
        std::printf("after %.2f revolutions: %.3f deg\n", revolutions(k), m.samples[k]);
      } else {
        std::printf("after %.2f revolutions: no bed surface to fit\n", revolutions(k));
      }
    }
    if (measured) {
      std::printf("%s, %s, %lld particles: dynamic angle of repose %.3f deg\n", s.name.c_str(),
                  m.device.c_str(), static_cast<long long>(s.particles.count), m.angle_degrees);
    }
  }
  // A failed measurement is written too (angle_degrees null), so no earlier run's file is
  // left looking like this one's.
  if (!a.out.empty()) write_json_output(a.out, "repose.json", j);
  if (!measured) {
    // Not a number to compare backends with: the measurement failed on this scene.
    std::fprintf(stderr,
                 "tumbler: error: %s: no dynamic angle of repose: the bed surface could not be fitted "
                 "in every sample (fewest surface columns %d); the protocol needs a bed wide and deep "
                 "enough to have a straight surface (e.g. the base case)\n",
                 a.repose_scene.c_str(), m.min_columns);
    return kExitFailed;
  }
  return kExitOk;
}

int validate(const ValidateArgs& a) {
  if (!a.out.empty()) check_output_directory(a.out, "command line", "--out");  // before anything runs
  apply_threads(a.threads);
  if (!a.repose_scene.empty()) return repose(a);
  // The base case's errors are its file's, before any case runs.
  study::read_labelled_scene_file(a.base_case);
  const auto cases = engine::validation::run_all(resolve_backend(a.backend), a.base_case);
  bool all = true;
  for (const auto& c : cases) all = all && c.pass;
  nlohmann::json j = nlohmann::json::array();
  for (const auto& c : cases) {
    j.push_back({{"name", c.name},
                 {"quantity", c.quantity},
                 {"expected", c.expected},
                 {"measured", c.measured},
                 {"tolerance", c.tolerance},
                 {"tolerance_is_relative", c.relative},
                 {"reference", c.reference},
                 {"pass", c.pass}});
  }
  if (a.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    // The text columns as wide as their longest entry, so every row lines up.
    int name_w = 4, quantity_w = 8;
    for (const auto& c : cases) {
      name_w = std::max(name_w, static_cast<int>(c.name.size()));
      quantity_w = std::max(quantity_w, static_cast<int>(c.quantity.size()));
    }
    std::printf("%-*s %-*s %13s %13s %10s  %s\n", name_w, "case", quantity_w, "quantity", "expected",
                "measured", "tolerance", "pass");
    for (const auto& c : cases) {
      char tol[32];
      std::snprintf(tol, sizeof tol, c.relative ? "%.2g%%" : "%.2g", c.relative ? 100 * c.tolerance : c.tolerance);
      std::printf("%-*s %-*s %13.6g %13.6g %10s  %s\n", name_w, c.name.c_str(), quantity_w, c.quantity.c_str(),
                  c.expected, c.measured, tol, c.pass ? "yes" : "NO");
    }
    std::printf("%s\n", all ? "all cases pass" : "SOME CASES FAIL");
  }
  if (!a.out.empty()) write_json_output(a.out, "validation.json", j);
  return all ? kExitOk : kExitFailed;
}

}  // namespace

Command add_validate_command(CLI::App& root) {
  auto args = std::make_shared<ValidateArgs>();
  CLI::App* cmd = root.add_subcommand("validate", "Run the physics validation cases");
  cmd->add_flag("--json", args->json, "print the table as JSON");
  cmd->add_option("--out", args->out,
                  "also write the table as JSON to DIR/validation.json (DIR/repose.json with --repose)")
      ->transform(non_empty_path());
  cmd->add_option("--base-case", args->base_case,
                  "the base case's scene file (default studies/base_case.json); its particle count and "
                  "time-step criteria are checked against SPEC §5's numbers, so any other scene fails those cases")->check(CLI::ExistingFile);
  cmd->add_option("--repose", args->repose_scene,
                  "measure the dynamic angle of repose of one revolution of this scene")
      ->check(CLI::ExistingFile);
  add_backend_option(*cmd, args->backend);
  add_threads_option(*cmd, args->threads);
  return [args] { return validate(*args); };
}

}  // namespace app
