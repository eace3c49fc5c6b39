// tumbler validate: the physics validation cases as a table (or JSON); exit 0 iff all pass.
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
#include "engine/validation/validation_cases.hpp"

namespace app {

namespace {

struct ValidateArgs {
  std::string backend = "cpu";
  std::string base_case = std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json";
  bool json = false;
  int threads = 0;
};

int validate(const ValidateArgs& a) {
  apply_threads(a.threads);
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
  add_backend_option(*cmd, args->backend);
  add_threads_option(*cmd, args->threads);
  return [args] { return validate(*args); };
}

}  // namespace app
