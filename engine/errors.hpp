#pragma once
// The two failures a user must be told about precisely (DESIGN "CLI"): bad input (exit 2)
// and a run that became unstable (exit 3). Everything else is a bug.
#include <cstdio>
#include <stdexcept>
#include <string>

namespace engine {

// A malformed or inconsistent input. what() reads "FILE: PATH: MESSAGE", where PATH is
// the JSON pointer of the offending field and MESSAGE says what was expected.
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string json_path, std::string message)
      : std::runtime_error(file + ": " + (json_path.empty() ? "/" : json_path) + ": " + message),
        file_(std::move(file)),
        path_(std::move(json_path)),
        message_(std::move(message)) {}
  const std::string& file() const { return file_; }
  const std::string& json_path() const { return path_; }
  const std::string& message() const { return message_; }

 private:
  std::string file_, path_, message_;
};

// The integration blew up or drifted: NaN, overlap above the limit, energy growth, or a
// particle outside the drum. what() names the cause, the step and a time step to try. The
// step counts from the start of the run (settling included); the time is the scene's
// clock (Simulation::time), which restarts at 0 when the mixing starts, so the message
// says so rather than let the two look like one clock.
class InstabilityError : public std::runtime_error {
 public:
  InstabilityError(std::string cause, long long step, double time, double suggested_dt,
                   const std::string& detail)
      : std::runtime_error("unstable: " + cause + " at step " + std::to_string(step) +
                           " of the run (t = " + std::to_string(time) +
                           " s on the scene's clock, which starts again at 0 when the drum starts "
                           "turning): " + detail +
                           "; try dt <= " + format_dt(suggested_dt) + " s"),
        cause_(std::move(cause)),
        step_(step),
        suggested_dt_(suggested_dt) {}
  const std::string& cause() const { return cause_; }
  long long step() const { return step_; }
  double suggested_dt() const { return suggested_dt_; }

 private:
  static std::string format_dt(double dt) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", dt);
    return buf;
  }
  std::string cause_;
  long long step_;
  double suggested_dt_;
};

}  // namespace engine
