#pragma once
// SIGTERM and SIGINT during a study command. SIGTERM is what a batch scheduler, `timeout`
// or a leased machine sends before SIGKILL, and SIGINT is Ctrl-C. The command does not die
// with its points in flight. Each running point writes its checkpoint at its next sample
// (if checkpoints are on) and stops; no new point starts; the command exits 4 like
// --stop-after. Running the same command again continues every point from where it was.
// Further signals change nothing (the same one often arrives twice: from `timeout` and to
// the process group); SIGKILL still ends the process at once.
#include <string>

#include "study/stop_time.hpp"

namespace study {

// A point or a command stopped by one of those signals: a StopTimeReached, so every path
// that ends a study cleanly on its stop time (drivers, the MPI farm, exit 4) ends it on a
// signal too.
class Interrupted : public StopTimeReached {
 public:
  using StopTimeReached::StopTimeReached;
};

// Installs the handler for SIGTERM and SIGINT (the study commands call it).
void install_interrupt_handlers();

// The signal received since the handlers were installed, 0 if none. Lock-free, so it may
// be read from any thread at any time.
int interrupt_signal();
inline bool interrupt_requested() { return interrupt_signal() != 0; }

// "SIGTERM", "SIGINT" or "signal N".
std::string signal_name(int signal);

}  // namespace study
