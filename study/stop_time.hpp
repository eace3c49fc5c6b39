#pragma once
// study::StopTimeReached: a study command was told when to stop starting points
// (`--stop-after SECONDS`, Evaluator::set_stop_time) and a point that would have had to be
// simulated came after that time. The command then starts nothing more; points already
// running finish and are cached, so running the same command again continues where this
// one stopped (exit code 4, app/commands.hpp). For batch jobs and leased machines with a
// time limit: the job ends by itself, before the limit, instead of being killed with
// points in flight whose work would be lost.
#include <stdexcept>
#include <string>

namespace study {

class StopTimeReached : public std::runtime_error {
 public:
  explicit StopTimeReached(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace study
