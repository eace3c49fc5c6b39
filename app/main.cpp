// tumbler: design studies of granular mixers (DEM drums with baffles).
#include <CLI/CLI.hpp>
#include <iostream>
#include <string>
#include <vector>

#include "app/commands.hpp"
#include "app/parse_error.hpp"
#include "engine/errors.hpp"
#include "engine/git_commit.hpp"
#include "engine/version.hpp"

int main(int argc, char** argv) {
  CLI::App root{"tumbler: DEM design studies of baffled rotating drums"};
  root.set_version_flag("--version", std::string(engine::kVersion) + " (" + engine::kGitCommit + ")");
  root.require_subcommand(1);
  const app::Command run = app::add_run_command(root);
  const app::Command validate = app::add_validate_command(root);
  const app::Command bench = app::add_bench_command(root);
  const app::Command optimise = app::add_optimise_command(root);
  const app::Command sweep = app::add_sweep_command(root);
  const app::Command sample = app::add_sample_command(root);
  const app::Command report = app::add_report_command(root);
  const app::Command confirm = app::add_confirm_command(root);
  // CLI11 answers no command, or an unknown first word or root option, with "A subcommand
  // is required"; name the word and the commands instead (exit 2, bad input).
  {
    const std::string first = argc > 1 ? argv[1] : "";
    std::string names;
    bool known = first == "-h" || first == "--help" || first == "--version";
    for (const CLI::App* sub : root.get_subcommands([](CLI::App*) { return true; })) {
      known = known || sub->get_name() == first;
      names += (names.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      std::cerr << "tumbler: error: command line: "
                << (first.empty() ? std::string("no command")
                                  : std::string("unknown ") + (first[0] == '-' ? "option" : "command") + " '" + first + "'")
                << ": expected one of " << names << ", or --help or --version\n";
      return app::kExitBadInput;
    }
  }
  try {
    root.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return root.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return root.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return root.exit(e);
  } catch (const CLI::ParseError& e) {
    // In the form of every other bad input ("tumbler: error: command line: ..."), exit 2.
    std::string command = "tumbler";
    std::vector<std::string> extras = root.remaining(false);
    for (const CLI::App* sub : root.get_subcommands()) {
      command += " " + sub->get_name();
      extras = sub->remaining(false);
    }
    std::cerr << "tumbler: error: command line: " << app::parse_error_message(e, command, extras) << "\n"
              << "run '" << command << " --help' for its options\n";
    return app::kExitBadInput;  // a bad command line is bad input too
  }
  try {
    for (const CLI::App* sub : root.get_subcommands()) {
      if (const int refused = app::refuse_mpi_launch(sub->get_name())) return refused;
      if (sub->get_name() == "run") return run();
      if (sub->get_name() == "validate") return validate();
      if (sub->get_name() == "bench") return bench();
      if (sub->get_name() == "optimise") return optimise();
      if (sub->get_name() == "sweep") return sweep();
      if (sub->get_name() == "sample") return sample();
      if (sub->get_name() == "report") return report();
      if (sub->get_name() == "confirm") return confirm();
    }
  } catch (const engine::InputError& e) {
    std::cerr << "tumbler: error: " << e.what() << "\n";
    return app::kExitBadInput;
  } catch (const engine::InstabilityError& e) {
    std::cerr << "tumbler: " << e.what() << "\n";
    return app::kExitUnstable;
  } catch (const std::exception& e) {
    std::cerr << "tumbler: error: " << e.what() << "\n";
    return app::kExitFailed;
  }
  return app::kExitFailed;
}
