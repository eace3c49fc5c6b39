#include "study/interrupt.hpp"

#include <atomic>
#include <csignal>

#include <signal.h>

namespace study {

namespace {

std::atomic<int> g_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the handler may only touch a lock-free atomic");

extern "C" void on_signal(int sig) { g_signal.store(sig, std::memory_order_relaxed); }

}  // namespace

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  // No SA_RESETHAND: the same signal often arrives twice (GNU timeout signals the child and
  // then its process group, a scheduler or mpirun may forward it besides), and a second
  // delivery must not kill the process while it writes its checkpoints. SIGKILL still ends it.
  sa.sa_flags = SA_RESTART;  // blocking calls in other threads resume instead of failing with EINTR
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
}

int interrupt_signal() { return g_signal.load(std::memory_order_relaxed); }

std::string signal_name(int signal) {
  if (signal == SIGTERM) return "SIGTERM";
  if (signal == SIGINT) return "SIGINT";
  return "signal " + std::to_string(signal);
}

}  // namespace study
