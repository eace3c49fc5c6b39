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
  Auto,  // pooled where measured faster: one thread per particle on a full card (resolved_pooled)
  On,
  Off,
};

// How the device numbers its cells, which sets the particles' order after a sort by cell
// (engine/cuda/cell_grid.hpp): x fastest (the default), or along the drum's axis first (an
// experiment, bench --cell-order axial). The same results either way.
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

// The particles on the card: a scene's times the scenes sharing it.
inline double particles_on_card(const CudaExecution& e, long long particles) {
  return static_cast<double>(particles) * (e.concurrent_scenes > 1 ? e.concurrent_scenes : 1);
}

// Threads per particle when CudaExecution::threads_per_particle is 0, from the particles
// on the card (a scene's particles times concurrent_scenes). Few particles leave the card
// latency-bound and want several threads per particle; many fill it, and one thread per
// particle does the least work per particle-step. Measured on an H200 on 2026-12-16
// (session 20, bench/RESULTS.md): one base case (14,030 particles) 15.7 µs per step with 4 lanes,
// 19.8 with 2; 4, 16 and 32 concurrent base cases fastest with 2 lanes (29.3, 111.5,
// 217.6 µs per step of all, against 32.8, 132.8, 264.0 with 4 and 36.0, 114.3, 232.4
// with 1); 98,210 particles 55.2 µs (1 lane), 55.9 (2), 65.8 (4); 996,130 particles
// 381 (1), 470 (2). The 3e4 boundary lies between the one- and four-scene measurements
// (nothing measured closer), 5e5 between 32 base cases (4.5e5, 2 best) and 1e6 (1 best);
// at 98,210 particles 1 and 2 lanes are within 1.2 %.
// Where no 2-lane kernel exists (two_lanes_compiled), 1 is taken where the rule says 2.
inline int threads_per_particle(const CudaExecution& e, long long particles) {
  if (e.threads_per_particle > 0) return e.threads_per_particle;
  const double on_card = particles_on_card(e, particles);
  const int lanes = on_card <= 3e4 ? 4 : on_card <= 5e5 ? 2 : 1;
  return lanes == 2 && !two_lanes_compiled(e) ? 1 : lanes;
}

// The step path when CudaExecution::path is Auto: the persistent kernel for a scene alone
// on the card (concurrent_scenes 1) of at most 2e5 particles where one is compiled
// (double forces, not pooled, the default register budget), else the graph. Why, measured
// (bench/RESULTS.md): one base case 16.4 µs per step persistent against 19.1 graph (H100,
// 2026-12-14), 12.84 against 15.70 (H200, 2026-12-16); 98,210 particles 81.6 against
// 85.8, but 996,130 particles 655 against 614 (H100, 2026-12-14); and cooperative launches
// of concurrent scenes serialise (4 base cases 65.5 µs per step of all against 42.2).
inline StepPath resolved_step_path(const CudaExecution& e, long long particles, bool float_forces) {
  if (e.path != StepPath::Auto) return e.path;
  const bool persistent_kernel =
      !float_forces && e.pooling != Pooling::On && (e.blocks_per_sm == 0 || e.blocks_per_sm == 4);
  const bool alone = e.concurrent_scenes <= 1 && particles <= 200000;
  return persistent_kernel && alone ? StepPath::Persistent : StepPath::Graph;
}

// Whether the step evaluates its contacts pooled. On and Off as asked; Auto pools where
// it was measured faster: one thread per particle (chosen or given) with more than 5e5
// particles on the card, on the graph or plain path, with double forces and the default
// register budget. Measured on an H200 on 2026-12-17 (session 28, bench/RESULTS.md, three
// runs each, medians of 3): 996,130 particles, 1 lane, 384 against 408 µs per step on the
// settled bed and 394 against 433 after 0.5 s of flow. So more than 35 concurrent base
// cases (over 5e5 particles on the card, one lane each) pool too: not measured. Left per particle: one scene of the
// base case (4 lanes: 15.97 against 15.73 µs settled, 16.27 against 16.72 flowing, within
// 3 % either way; the persistent path it takes alone has no pooled kernel), and 16
// concurrent base cases (224,480 particles; pooled at 1 lane 117.7 against 115.6 µs per step
// of all with 2 lanes settled, 116.3 against 123.6 flowing): one mixed result, 4 and 32
// scenes not yet measured.
inline bool resolved_pooled(const CudaExecution& e, long long particles, bool float_forces) {
  if (e.pooling != Pooling::Auto) return e.pooling == Pooling::On;
  if (float_forces || (e.blocks_per_sm != 0 && e.blocks_per_sm != 4)) return false;
  if (threads_per_particle(e, particles) != 1 || particles_on_card(e, particles) <= 5e5) return false;
  return resolved_step_path(e, particles, float_forces) != StepPath::Persistent;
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
