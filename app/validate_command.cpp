// tumbler validate: the physics validation cases as a table (or JSON); exit 0 iff all pass.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
#include "engine/backends.hpp"
#include "engine/scene_file.hpp"
#include "engine/validation/validation_cases.hpp"
#include "objectives/angle_of_repose.hpp"

namespace app {

namespace {

struct ValidateArgs {
  std::string backend = "cpu";
  std::string base_case = std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json";
  bool json = false;
  int threads = 0;
  std::string repose_scene;  // set: measure the dynamic angle of repose of this scene instead
};

// The dynamic angle of repose of one revolution (the protocol of tests/test_cuda_backend.cpp
// and test_drum_repose.cpp): settle, turn half a revolution into the steady rolling
// regime, then average the angle over five snapshots a tenth of a revolution apart. A
// measurement for comparing backends on scenes too large for a test, not a pass/fail case.
int repose(const ValidateArgs& a) {
  const engine::Scene s = engine::read_scene_file(a.repose_scene);
  auto sim = engine::make_simulation(s, resolve_backend(a.backend));
  sim->settle();
  sim->start_mixing();
  const long long steps = std::llround(2.0 * 3.141592653589793 / s.drum.omega / s.time.dt);
  sim->advance(steps / 2);
  double angle = 0.0;
  for (int k = 0; k < 5; ++k) {
    sim->advance(steps / 10);
    const engine::Snapshot snap = sim->snapshot(false);
    const double a_k =
        objectives::dynamic_angle_of_repose(snap.position, snap.radius, s.drum.radius).angle_degrees;
    std::printf("after %.2f revolutions: %.3f deg\n", 0.5 + 0.1 * (k + 1), a_k);
    angle += a_k / 5.0;
  }
  std::printf("%s, %s backend (%s), %lld particles: dynamic angle of repose %.3f deg\n",
              s.name.c_str(), sim->backend_name().c_str(), sim->device_name().c_str(),
              static_cast<long long>(sim->particle_count()), angle);
  return kExitOk;
}

int validate(const ValidateArgs& a) {
  apply_threads(a.threads);
  if (!a.repose_scene.empty()) return repose(a);
  const auto cases = engine::validation::run_all(resolve_backend(a.backend), a.base_case);
  bool all = true;
  for (const auto& c : cases) all = all && c.pass;
  if (a.json) {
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
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("%-44s %-26s %13s %13s %10s  %s\n", "case", "quantity", "expected", "measured",
                "tolerance", "pass");
    for (const auto& c : cases) {
      char tol[32];
      std::snprintf(tol, sizeof tol, c.relative ? "%.2g%%" : "%.2g", c.relative ? 100 * c.tolerance : c.tolerance);
      std::printf("%-44s %-26s %13.6g %13.6g %10s  %s\n", c.name.c_str(), c.quantity.c_str(),
                  c.expected, c.measured, tol, c.pass ? "yes" : "NO");
    }
    std::printf("%s\n", all ? "all cases pass" : "SOME CASES FAIL");
  }
  return all ? kExitOk : kExitFailed;
}

}  // namespace

Command add_validate_command(CLI::App& root) {
  auto args = std::make_shared<ValidateArgs>();
  CLI::App* cmd = root.add_subcommand("validate", "Run the physics validation cases");
  cmd->add_flag("--json", args->json, "print the table as JSON");
  cmd->add_option("--base-case", args->base_case, "base case scene file")->check(CLI::ExistingFile);
  cmd->add_option("--repose", args->repose_scene,
                  "measure the dynamic angle of repose of one revolution of this scene")
      ->check(CLI::ExistingFile);
  add_backend_option(*cmd, args->backend);
  add_threads_option(*cmd, args->threads);
  return [args] { return validate(*args); };
}

}  // namespace app
