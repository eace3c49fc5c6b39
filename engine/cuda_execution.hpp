#pragma once
// How the CUDA backend executes its steps. Every choice gives bit-for-bit the same
// results (tests/test_cuda_backend.cpp); they differ only in speed (bench/RESULTS.md).
#include <stdexcept>
#include <string>

namespace engine {

enum class StepPath {
  Auto,        // persistent or graph by the scene and the card's load (resolved_step_path)
  Graph,       // 100 steps per CUDA graph, the rebuild of each step a conditional node
  Plain,       // every kernel launched every step (the rebuild kernels return unless due)
  Persistent,  // one cooperative kernel per 100 steps, grid-wide barriers between phases
};

enum class Pooling {
  Auto,  // pooled where measured faster: one thread per particle above 7e4 particles on the card (pools_by_default)
  On,
  Off,
};

// How the device numbers its cells, which sets the particles' order after a sort by cell
// (engine/cuda/cell_grid.hpp): x fastest (the default), or along the drum's axis first
// (bench --cell-order axial; measured mixed on an H100 in session 29, bench/RESULTS.md:
// 3-4 % faster on shuffled base-case beds, 1-4 % slower on flowing ones and at 1e6
// particles, so not the default). The same results either way.
enum class CellOrder {
  Xyz,
  Axial,  // z fastest, then x, then y: the initial lattice's order
};

struct CudaExecution {
  // Threads that share one particle's contacts: 1, 2, 4 or 8; 0 = chosen from the
  // particle count (several for small, latency-bound scenes, one for large ones).
  int threads_per_particle = 0;
  StepPath path = StepPath::Auto;
  // Resident blocks per SM the step kernel's registers are budgeted for: 4 (0 = default,
  // no spills), or 6 / 8 (graph and plain paths, 1 or 4 threads per particle): more warps
  // to hide memory latency, some registers spilled. Measured in bench/RESULTS.md.
  int blocks_per_sm = 0;
  // Pooled contact evaluation: the touching contacts of a warp's particles are evaluated
  // 32 at a time whichever particle owns them, instead of L at a time per particle (graph
  // and plain paths, 1 or 4 threads per particle, the default budget, double forces).
  // Fewer rounds of the contact law where a warp's particles have uneven contact counts;
  // measured against the per-particle evaluation in bench/RESULTS.md. Auto: where it was
  // measured faster (resolved_pooled); On (--pooled), Off (--no-pooled).
  Pooling pooling = Pooling::Auto;
  // Scenes that share the device at once (a study's --concurrent, bench --concurrent): the
  // default threads per particle is chosen from the particles of all of them together,
  // the card's load, not from one scene's (threads_per_particle below).
  int concurrent_scenes = 1;
  CellOrder cell_order = CellOrder::Xyz;
};

// The combinations the CUDA step kernels are compiled for (step_function in
// engine/cuda/cuda_simulation.cu); throws std::invalid_argument otherwise, its message
// starting with the command-line option at fault ("--pooled: ..."). It needs neither a
// device nor a scene, so a command checks its options before anything runs (the
// scene-dependent case, float forces, is checked where the simulation is made).
inline void check_cuda_execution(const CudaExecution& e) {
  const int l = e.threads_per_particle, b = e.blocks_per_sm;
  auto refuse = [](const char* what) { throw std::invalid_argument(what); };
  if (l != 0 && l != 1 && l != 2 && l != 4 && l != 8) refuse("--lanes: threads per particle must be 1, 2, 4 or 8");
  if (b != 0 && b != 4 && b != 6 && b != 8) refuse("--blocks-per-sm: the register budgets are 4, 6 or 8 blocks per SM");
  const bool budget = b == 6 || b == 8;
  if (budget && (l == 2 || l == 8)) {
    refuse("--blocks-per-sm: 6 and 8 blocks per SM are compiled for 1 or 4 threads per particle (--lanes)");
  }
  if (budget && e.path == StepPath::Persistent) {
    refuse("--blocks-per-sm: the persistent path has one register budget (4 blocks per SM)");
  }
  const bool pooled = e.pooling == Pooling::On;  // Auto pools only where a kernel exists
  if (pooled && (l == 2 || l == 8)) refuse("--pooled: compiled for 1 or 4 threads per particle (--lanes)");
  if (pooled && budget) refuse("--pooled: compiled for the default register budget (4 blocks per SM)");
  if (pooled && e.path == StepPath::Persistent) refuse("--pooled: runs on the graph and plain paths");
}

// Whether a step kernel with 2 threads per particle exists for e's other choices: the
// pooled kernel and the 6 and 8 blocks/SM budgets are compiled for 1 and 4 lanes only.
// (Pooling::Auto pools only where one lane is chosen, so it needs no 2-lane kernel.)
inline bool two_lanes_compiled(const CudaExecution& e) {
  return e.pooling != Pooling::On && e.blocks_per_sm != 6 && e.blocks_per_sm != 8;
}

// Above this many particles on the card (a scene's times concurrent_scenes) the default
// evaluation is pooled at one thread per particle, on the graph path (pools_by_default).
// Measured on an H100 on 2026-12-17 (session 29, bench/RESULTS.md; concurrent base cases
// after 0.5 s of flow, µs per step of all, pooled at 1 lane against the per-particle
// default of 2 lanes, two runs each): 4 scenes (56,120 particles) 36.5 against 32.2
// (pooled 13 % slower; settled 34.3 against 30.5), 6 (84,180) 49.8 and 48.8 against 49.8
// and 49.7 (equal), 8 (112,240) 58.8 and 59.7 against 66.1 and 66.2 (1.11x), 12 to 24
// within 5 % either way, 28 215 against 230 and 32 244 against 264 (1.08x); one
// 98,210-particle drum 58.0 against 63.7 µs on the persistent path it took before
// (1.10x); 996,130 particles 384 against 408 µs settled and 394 against 433 flowing (H200,
// session 28). The boundary lies between the 4 and the 6 scenes; nothing measured closer.
inline constexpr double kPooledAbove = 7e4;

// The particles on the card: a scene's times the scenes sharing it.
inline double particles_on_card(const CudaExecution& e, long long particles) {
  return static_cast<double>(particles) * (e.concurrent_scenes > 1 ? e.concurrent_scenes : 1);
}

// Whether the defaults choose the pooled evaluation at one lane on the graph path: pooling,
// lanes and path left to the defaults (or chosen as one lane, a path other than the
// persistent one), double forces and the default register budget (where the pooled
// kernel exists), and more than kPooledAbove particles on the card.
inline bool pools_by_default(const CudaExecution& e, long long particles, bool float_forces) {
  return e.pooling == Pooling::Auto && !float_forces && (e.blocks_per_sm == 0 || e.blocks_per_sm == 4) &&
         (e.threads_per_particle == 0 || e.threads_per_particle == 1) && e.path != StepPath::Persistent &&
         particles_on_card(e, particles) > kPooledAbove;
}

// Threads per particle when CudaExecution::threads_per_particle is 0, from the particles
// on the card. Few particles leave the card latency-bound and want several threads per
// particle; many fill it, and one thread per particle does the least work per
// particle-step, pooled where the default pools (pools_by_default above). Measured on an
// H200 on 2026-12-16 (session 20, bench/RESULTS.md, per particle): one base case (14,030
// particles) 15.7 µs per step with 4 lanes, 19.8 with 2; 4, 16 and 32 concurrent base
// cases fastest with 2 lanes (29.3, 111.5, 217.6 µs per step of all, against 32.8, 132.8,
// 264.0 with 4 and 36.0, 114.3, 232.4 with 1); 98,210 particles 55.2 µs (1 lane), 55.9
// (2), 65.8 (4); 996,130 particles 381 (1), 470 (2). The 3e4 boundary lies between the
// one- and four-scene measurements (nothing measured closer). Without pooling (float
// forces, --no-pooled, a register budget or path without a pooled kernel) 2 lanes are
// kept up to 5e5, between 32 base cases (4.5e5, 2 best) and 1e6 (1 best).
// Where no 2-lane kernel exists (two_lanes_compiled), 1 is taken where the rule says 2.
inline int threads_per_particle(const CudaExecution& e, long long particles, bool float_forces) {
  if (e.threads_per_particle > 0) return e.threads_per_particle;
  if (pools_by_default(e, particles, float_forces)) return 1;
  const double on_card = particles_on_card(e, particles);
  const int lanes = on_card <= 3e4 ? 4 : on_card <= 5e5 ? 2 : 1;
  return lanes == 2 && !two_lanes_compiled(e) ? 1 : lanes;
}

// The step path when CudaExecution::path is Auto: the graph where the default pools
// (pools_by_default: the pooled kernel runs on the graph and plain paths); else the
// persistent kernel for a scene alone on the card (concurrent_scenes 1) of at most 2e5
// particles where one is compiled (double forces, not pooled, the default register
// budget), else the graph. Why, measured (bench/RESULTS.md): one base case 16.4 µs per
// step persistent against 19.1 graph (H100, 2026-12-14), 12.84 against 15.70 (H200,
// 2026-12-16); 98,210 particles 81.6 against 85.8, but 996,130 particles 655 against 614
// (H100, 2026-12-14); and cooperative launches of concurrent scenes serialise (4 base
// cases 65.5 µs per step of all against 42.2).
inline StepPath resolved_step_path(const CudaExecution& e, long long particles, bool float_forces) {
  if (e.path != StepPath::Auto) return e.path;
  if (pools_by_default(e, particles, float_forces)) return StepPath::Graph;
  const bool persistent_kernel =
      !float_forces && e.pooling != Pooling::On && (e.blocks_per_sm == 0 || e.blocks_per_sm == 4);
  const bool alone = e.concurrent_scenes <= 1 && particles <= 200000;
  return persistent_kernel && alone ? StepPath::Persistent : StepPath::Graph;
}

// Whether the step evaluates its contacts pooled: On and Off as asked; Auto where the
// defaults pool (pools_by_default: one lane, more than kPooledAbove particles on the
// card, graph or plain path, double forces, the default register budget). Left per
// particle by Auto: up to 4 concurrent base cases (56,120 particles; 4 measured 13 % slower pooled), one
// base case alone (4 lanes on the persistent path, 12.9-13.4 µs against about 16 pooled on
// the graph; the persistent path has no pooled kernel).
inline bool resolved_pooled(const CudaExecution& e, long long particles, bool float_forces) {
  if (e.pooling != Pooling::Auto) return e.pooling == Pooling::On;
  return pools_by_default(e, particles, float_forces);
}

inline const char* to_string(StepPath p) {
  switch (p) {
    case StepPath::Auto: return "auto";
    case StepPath::Graph: return "graph";
    case StepPath::Plain: return "plain";
    case StepPath::Persistent: return "persistent";
  }
  return "?";
}

// "auto", "graph", "plain", "persistent"; throws std::invalid_argument otherwise.
inline StepPath step_path_from_name(const std::string& name) {
  if (name == "auto") return StepPath::Auto;
  if (name == "graph") return StepPath::Graph;
  if (name == "plain") return StepPath::Plain;
  if (name == "persistent") return StepPath::Persistent;
  throw std::invalid_argument("unknown CUDA step path " + name);
}

}  // namespace engine
