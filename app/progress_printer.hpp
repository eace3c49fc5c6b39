#pragma once
// Progress of a run on stderr: one line rewritten in place on a terminal, plain lines
// (at most one every few seconds) when stderr is a file or a pipe.
#include <chrono>

#include "study/scene_run.hpp"

namespace app {

class ProgressPrinter {
 public:
  explicit ProgressPrinter(bool quiet);
  void operator()(const study::RunProgress& p);
  void finish();

 private:
  bool quiet_;
  bool tty_;
  bool open_line_ = false;
  std::chrono::steady_clock::time_point last_;
};

}  // namespace app
