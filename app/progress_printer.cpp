#include "app/progress_printer.hpp"

#include <unistd.h>

#include <cstdio>

namespace app {

ProgressPrinter::ProgressPrinter(bool quiet)
    : quiet_(quiet), tty_(isatty(STDERR_FILENO) != 0), last_(std::chrono::steady_clock::now()) {}

void ProgressPrinter::operator()(const study::RunProgress& p) {
  if (quiet_) return;
  const auto now = std::chrono::steady_clock::now();
  const bool milestone = p.phase == "settled";
  if (!tty_ && !milestone && now - last_ < std::chrono::seconds(5)) return;
  last_ = now;
  char line[256];
  if (p.phase == "mixing") {
    std::snprintf(line, sizeof line,
                  "mixing  t = %7.3f / %.3g s   M = %6.3f   %9.0f steps/s   ETA <= %6.0f s",
                  p.simulated_time, p.phase_end, p.lacey, p.steps_per_second, p.eta_seconds);
  } else if (p.phase == "settling") {
    std::snprintf(line, sizeof line,
                  "settling t = %7.3f / %.3g s            %9.0f steps/s   ETA <= %6.0f s",
                  p.simulated_time, p.phase_end, p.steps_per_second, p.eta_seconds);
  } else {
    std::snprintf(line, sizeof line, "settled in %.3f s simulated (%lld steps, %.0f steps/s)%s",
                  p.simulated_time, p.steps, p.steps_per_second,
                  p.reached_rest ? ", at rest" : ", stopped at settling.max_time before the bed was at rest");
  }
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s", line);
    open_line_ = true;
    if (milestone) {
      std::fprintf(stderr, "\n");
      open_line_ = false;
    }
  } else {
    std::fprintf(stderr, "%s\n", line);
  }
  std::fflush(stderr);
}

void ProgressPrinter::finish() {
  if (open_line_) std::fprintf(stderr, "\n");
  open_line_ = false;
}

}  // namespace app
