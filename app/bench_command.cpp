// tumbler bench: per-step latency and particle-steps per second. A benchmark, never a
// test: it prints figures and asserts nothing.
//
// Cases: the base case and a 1/8-size case; with --variants, the base case for every CUDA
// step path (graph / persistent / plain) and threads per particle (1, 2, 4, 8); with --sizes, drums
// made longer to hold ~1e5, 1e6, 1e7 particles (copies of the base bed, see
// bench_scenes.hpp); with --concurrent, K base-case scenes advancing at once in one
// process, one host thread and one CUDA stream each (the study layer's --concurrent).
// Every case starts from the settled base bed, or with --flow-time from the bed the
// turning drum leaves after that long (timed_bed), the long drums from copies of it.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "app/backend_option.hpp"
#include "app/bench_scenes.hpp"
#include "app/commands.hpp"
#include "app/json_output.hpp"
#include "app/output_directory.hpp"
#include "engine/backends.hpp"
#include "engine/errors.hpp"
#include "engine/json_file.hpp"
#include "engine/packing.hpp"
#include "engine/scene_file.hpp"
#include "study/fidelity_levels.hpp"

namespace app {

namespace {

struct BenchArgs {
  std::string backend = "cpu";
  std::string base_case = std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json";
  long long steps = 2000;
  int repeats = 5;
  double settle_time = 0.1;
  double flow_time = 0.0;  // --flow-time: the drum turns this long before the timing
  bool json = false;
  int threads = 0;
  bool variants = false;
  bool skip_base = false;
  int check_interval = 0;  // 0: the scene's
  int reorder_every = -1;  // < 0: the scene's neighbours.reorder_every
  std::string path = "auto";
  int lanes = 0;  // 0: chosen from the particle count
  int blocks_per_sm = 0;  // 0: the default register budget
  engine::Pooling pooling = engine::Pooling::Auto;  // --pooled / --no-pooled
  std::string cell_order = "xyz";  // --cell-order: CudaExecution::cell_order (cell_order_of)
  bool shuffled = false;  // every bed in a random particle order (shuffle_particles)
  std::vector<double> sizes;
  std::vector<int> concurrent;
  bool phases = false;
  std::string fidelity;  // "": the base case as written
  std::string out;  // --out: also DIR/bench.json
};

struct Figure {
  std::string name;
  std::string execution;  // "cpu, 16 threads" or "graph, 4 threads/particle"
  long long particles = 0;
  int scenes = 1;
  long long steps = 0;       // steps per timed repeat, as timed (a long drum takes fewer)
  int repeats = 0;           // timed repeats, as timed (the sizes take at most 3)
  double us_per_step = 0.0;  // median over repeats (wall time of one step of every scene)
  double us_per_step_min = 0.0;
  double us_per_step_max = 0.0;
  double particle_steps_per_second = 0.0;  // all scenes together
  double rebuilds_per_1000_steps = 0.0;  // during the timed repeats
  long long sorts = 0;  // sorts of the particles by cell during the timed repeats
  int max_neighbours = 0;
  double contacts_per_particle = 0.0;
  double device_bytes_per_particle = 0.0;
  std::vector<engine::PhaseTime> phases;  // --phases, one scene only
};

// The path and threads per particle the CUDA backend takes for this scene ("(auto)" where
// the defaults chose them: engine/cuda_execution.hpp).
std::string describe(engine::Backend backend, const engine::CudaExecution& e, const engine::Scene& scene,
                     long long particles) {
  if (backend == engine::Backend::Cpu) return "cpu, " + std::to_string(omp_get_max_threads()) + " threads";
  std::ostringstream s;
  const bool float_forces = scene.numerics.force_precision == engine::ForcePrecision::Float;
  s << engine::to_string(engine::resolved_step_path(e, particles, float_forces))
    << (e.path == engine::StepPath::Auto ? " (auto)" : "") << ", "
    << engine::threads_per_particle(e, particles, float_forces) << " threads/particle"
    << (e.threads_per_particle == 0 ? " (auto)" : "");
  if (e.blocks_per_sm > 0) s << ", " << e.blocks_per_sm << " blocks/SM";
  if (engine::resolved_pooled(e, particles, float_forces)) {
    s << ", pooled" << (e.pooling == engine::Pooling::Auto ? " (auto)" : "");
  }
  if (e.cell_order == engine::CellOrder::Axial) s << ", cells axial";
  return s.str();
}

// The bed a case is timed from. It settles for settle_time (default 0.1 s, the scenes'
// minimum settling: the loose lattice has collapsed into a dense bed by then, about 3
// contacts per particle), so the benchmark measures the contact network of a real run.
// With --flow-time the drum then turns for that long, the bed flowing as in a study's
// mixing run: there a warp's grains have their contacts spread less evenly than in the
// settled bed (on a small drum's flowing bed the pooled evaluation needs half the
// contact-law rounds per warp at 1 thread per particle, on the settled base bed 1/1.6:
// scripts/warp_work.py, bench/RESULTS.md session 27). The drum's angle comes with the
// bed: the timed scenes are built with their baffles turned by it (timed_scene), so that
// their plates stand where the bed left them. The bed is made with the default CUDA
// execution whatever the timed one (--lanes 1 would take about 2.6x longer on the base
// bed: 42.6 against 16.5 µs a step, H100, bench/RESULTS.md session 11; every path and
// lane count gives the same state bit for bit).
struct TimedBed {
  engine::Snapshot snapshot;
  double drum_angle = 0.0;  // [rad], 0 for a settled bed
};
// Said on stderr as it starts (unless quiet): the settling alone is 1e5 steps of the base
// case, minutes on a CPU, before the first figure (a review, session 37: two minutes
// without a word for --steps 20).
TimedBed timed_bed(const engine::Scene& scene, engine::Backend backend, const engine::CudaExecution& execution,
                   double settle_time, double flow_time, bool quiet) {
  engine::Scene s = scene;
  s.settling.min_time = settle_time;
  s.settling.max_time = settle_time;
  if (!quiet) {
    const long long steps = std::llround((settle_time + flow_time) / s.time.dt);
    char flow[64] = "";
    if (flow_time > 0.0) std::snprintf(flow, sizeof flow, " and %g s turning", flow_time);
    std::fprintf(stderr, "bench: making the %s bed (%lld particles, %g s settling%s: %lld steps on the %s backend)\n",
                 s.name.c_str(), static_cast<long long>(s.particles.count), settle_time, flow, steps,
                 engine::to_string(backend));
  }
  auto sim = engine::make_simulation(s, backend, execution);
  sim->settle();
  if (flow_time > 0.0) {
    sim->start_mixing();
    sim->advance(std::max(1LL, std::llround(flow_time / s.time.dt)));
  }
  return {sim->snapshot(true), sim->drum_angle()};
}

// The scene a bed is timed in: its baffles turned by the drum's angle at the bed, so that a
// new simulation, whose drum starts at angle 0, has every plate where the bed saw it.
engine::Scene timed_scene(engine::Scene scene, const TimedBed& bed) {
  scene.baffles = engine::baffles_turned_by(scene.baffles, bed.drum_angle);
  return scene;
}

// Times `scenes` simulations of the same scene, each from the same bed, the drum turning.
Figure time_scenes(const std::string& name, const engine::Scene& scene, const BedState& bed,
                   engine::Backend backend, const engine::CudaExecution& execution, int scenes,
                   long long steps, int repeats, bool phases = false) {
  std::vector<std::unique_ptr<engine::Simulation>> sims;
  for (int k = 0; k < scenes; ++k) {
    sims.push_back(engine::make_simulation(scene, backend, execution));
    sims.back()->set_state(bed.position, bed.velocity, bed.angular_velocity, bed.radius);
    sims.back()->start_mixing();
  }
  auto advance_all = [&](long long n) {
    if (scenes == 1) {
      sims[0]->advance(n);
      return;
    }
    std::vector<std::thread> pool;
    for (auto& s : sims) pool.emplace_back([&s, n] { s->advance(n); });
    for (auto& t : pool) t.join();
  };
  advance_all(std::max(100LL, steps / 10));  // warm-up (graphs built, caches warm)
  const engine::Diagnostics before = sims[0]->diagnostics();
  std::vector<double> us;
  engine::cuda_profiler_range(true);  // ncu --profile-from-start off: the timed steps only
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    advance_all(steps);
    for (auto& sim : sims) sim->diagnostics();  // waits for the device
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    us.push_back(1e6 * s / static_cast<double>(steps));
  }
  engine::cuda_profiler_range(false);
  std::sort(us.begin(), us.end());
  Figure f;
  f.name = name;
  f.execution = describe(backend, execution, scene, sims[0]->particle_count());
  f.particles = sims[0]->particle_count();
  f.scenes = scenes;
  f.steps = steps;
  f.repeats = repeats;
  // The median: the middle value, or the mean of the middle two for an even count.
  const std::size_t mid = us.size() / 2;
  f.us_per_step = us.size() % 2 == 1 ? us[mid] : 0.5 * (us[mid - 1] + us[mid]);
  f.us_per_step_min = us.front();
  f.us_per_step_max = us.back();
  f.particle_steps_per_second =
      static_cast<double>(f.particles) * scenes / (f.us_per_step * 1e-6);
  const engine::Diagnostics d = sims[0]->diagnostics();
  f.rebuilds_per_1000_steps = 1000.0 * static_cast<double>(d.rebuilds - before.rebuilds) /
                              static_cast<double>(steps * repeats);
  f.sorts = d.reorders - before.reorders;
  f.max_neighbours = d.max_neighbours;
  f.contacts_per_particle = static_cast<double>(d.contacts) / static_cast<double>(f.particles);
  f.device_bytes_per_particle =
      static_cast<double>(sims[0]->device_memory_bytes()) / static_cast<double>(f.particles);
  // Last: the breakdown forces extra rebuilds.
  if (phases && scenes == 1) f.phases = sims[0]->phase_times(steps);
  return f;
}

BedState as_bed(const engine::Snapshot& s) { return tile_along_axis(s, 1, 0.0); }

// The base case at a study fidelity level (study/fidelity_levels.hpp), as a study at that
// level evaluates it: softened grains, the level's time step.
engine::Scene scene_at_fidelity(const std::string& file, const std::string& level_name) {
  const nlohmann::json user = engine::read_json_file(file, "scene");
  // The level is the command line's choice: an unknown one is its error, not the scene file's.
  const study::FidelityLevel& level = study::fidelity_level(level_name, "command line", "--fidelity");
  return engine::scene_from_json(study::apply_fidelity(level, user, file), file);
}

nlohmann::json figures_json(const std::vector<Figure>& figures, const BenchArgs& a, engine::Backend backend) {
  nlohmann::json j;
  j["backend"] = engine::to_string(backend);
  j["threads"] = omp_get_max_threads();
  j["steps_per_repeat"] = a.steps;  // as asked; each case says what it timed
  j["repeats"] = a.repeats;
  for (const Figure& f : figures) {
    j["cases"].push_back({{"name", f.name},
                          {"execution", f.execution},
                          {"steps_per_repeat", f.steps},
                          {"repeats", f.repeats},
                          {"particles", f.particles},
                          {"scenes", f.scenes},
                          {"us_per_step_median", f.us_per_step},
                          {"us_per_step_min", f.us_per_step_min},
                          {"us_per_step_max", f.us_per_step_max},
                          {"particle_steps_per_second", f.particle_steps_per_second},
                          {"rebuilds_per_1000_steps", f.rebuilds_per_1000_steps},
                          {"sorts_by_cell", f.sorts},
                          {"max_neighbours", f.max_neighbours},
                          {"contacts_per_particle", f.contacts_per_particle},
                          {"device_bytes_per_particle", f.device_bytes_per_particle}});
    for (const engine::PhaseTime& p : f.phases) {
      j["cases"].back()["phases"].push_back({{"name", p.name}, {"value", p.value}, {"unit", p.unit}});
    }
  }
  return j;
}

void print(const std::vector<Figure>& figures, const BenchArgs& a, engine::Backend backend) {
  if (a.json) {
    std::cout << figures_json(figures, a, backend).dump(2) << "\n";
    return;
  }
  std::printf("backend %s, %lld steps x %d repeats (median; min, max)\n", engine::to_string(backend),
              a.steps, a.repeats);
  std::printf("%-30s %-46s %10s %6s %10s %10s %10s %16s %9s %8s %8s %10s %6s\n", "case", "execution",
              "particles", "scenes", "us/step", "min", "max", "particle-steps/s", "contacts/p",
              "max nbr", "dev B/p", "rebuilds/1k", "sorts");
  for (const Figure& f : figures) {
    std::printf("%-30s %-46s %10lld %6d %10.2f %10.2f %10.2f %16.3e %9.2f %8d %8.0f %10.2f %6lld\n",
                f.name.c_str(), f.execution.c_str(), f.particles, f.scenes, f.us_per_step,
                f.us_per_step_min, f.us_per_step_max, f.particle_steps_per_second,
                f.contacts_per_particle, f.max_neighbours, f.device_bytes_per_particle,
                f.rebuilds_per_1000_steps, f.sorts);
    std::fflush(stdout);
  }
  // The table's columns are read by the device scripts (scripts/device_ab.sh): cases timed
  // otherwise than the header says are listed below it instead.
  for (const Figure& f : figures) {
    if (f.steps != a.steps || f.repeats != a.repeats) {
      std::printf("  (%s, %s: %lld steps x %d repeats)\n", f.name.c_str(), f.execution.c_str(), f.steps,
                  f.repeats);
    }
  }
  for (const Figure& f : figures) {
    if (f.phases.empty()) continue;
    std::printf("\nwhere the time goes: %s, %lld particles, %s\n", f.name.c_str(), f.particles,
                f.execution.c_str());
    for (const engine::PhaseTime& p : f.phases) {
      std::printf("  %-72s %10.2f %s\n", p.name.c_str(), p.value, p.unit.c_str());
    }
  }
}

// --cell-order's name (checked by the option) as the engine's choice.
engine::CellOrder cell_order_of(const BenchArgs& a) {
  return a.cell_order == "axial" ? engine::CellOrder::Axial : engine::CellOrder::Xyz;
}

int bench(const BenchArgs& a) {
  if (!a.out.empty()) check_output_directory(a.out, "command line", "--out");  // before minutes of timing
  apply_threads(a.threads);
  const engine::Backend backend = resolve_backend(a.backend);
  const bool cuda = backend == engine::Backend::Cuda;
  // Options that would time nothing are refused before the base case is settled (which
  // alone takes minutes on the CPU), not answered with an empty table.
  if (a.variants && !cuda) {
    throw engine::InputError("command line", "--variants",
                             "expected the CUDA backend (--backend cuda, or auto on a machine with a GPU): "
                             "the variants are its step paths and threads per particle");
  }
  // The CUDA backend's execution options mean nothing on the CPU: refused like --variants
  // rather than silently ignored, so a CPU row is never read as a timing of one of them.
  if (!cuda) {
    const char* cuda_only = a.phases                             ? "--phases"
                            : a.pooling == engine::Pooling::On  ? "--pooled"
                            : a.pooling == engine::Pooling::Off ? "--no-pooled"
                            : a.lanes != 0                       ? "--lanes"
                            : a.blocks_per_sm != 0               ? "--blocks-per-sm"
                            : a.path != "auto"                   ? "--path"
                            : cell_order_of(a) != engine::CellOrder::Xyz ? "--cell-order"
                                                                 : nullptr;
    if (cuda_only) {
      throw engine::InputError("command line", cuda_only,
                               std::string("expected the CUDA backend (--backend cuda, or auto on a machine with a GPU): ") +
                                   (a.phases ? "it times the parts of a CUDA step"
                                             : "it chooses how the CUDA backend runs a step"));
    }
  }
  if (a.skip_base && !a.variants && a.sizes.empty() && a.concurrent.empty()) {
    throw engine::InputError("command line", "--skip-base",
                             "expected something else to time with it: --sizes, --concurrent or --variants");
  }
  // (scene_at_fidelity refuses a labelled scene: it would be resolved twice)
  engine::Scene base = a.fidelity.empty() ? study::read_labelled_scene_file(a.base_case)
                                          : scene_at_fidelity(a.base_case, a.fidelity);
  if (a.check_interval > 0) base.diagnostics.check_interval = a.check_interval;
  if (a.reorder_every >= 0) base.neighbours.reorder_every = a.reorder_every;
  const engine::Scene eighth = eighth_scene(base);
  // The 1/8-size case is made here, not read: its errors name the base case it comes from.
  auto eighth_error = [&a](const std::string& json_path, const std::string& message) {
    return engine::InputError(a.base_case, json_path,
                              "the benchmark's 1/8-size case of this base case (half its radius and "
                              "length at the same fill): " + message + "; give a larger base case, or --skip-base");
  };
  // Whether its particles fit is known before anything is settled or timed.
  if (!a.skip_base) {
    const std::string shortfall = engine::lattice_shortfall(eighth);
    if (!shortfall.empty()) throw eighth_error("/particles", shortfall);
  }
  engine::CudaExecution automatic{a.lanes, engine::step_path_from_name(a.path), a.blocks_per_sm,
                                  a.pooling, 1, cell_order_of(a)};
  check_cuda_options(automatic);
  const engine::CudaExecution bed_execution{};  // see timed_bed
  if (!a.json && a.settle_time == 0.0) {
    std::fprintf(stderr, "bench: --settle-time 0 times the loose starting lattice, whose grains barely touch: "
                         "not the work per step of a bed\n");
  }
  const TimedBed base_timed = timed_bed(base, backend, bed_execution, a.settle_time, a.flow_time, a.json);
  const engine::Snapshot& base_bed = base_timed.snapshot;
  const engine::Scene base_scene = timed_scene(base, base_timed);
  // --shuffled: every timed bed's particles in a random order, the same for every case.
  auto prepared = [&a](BedState b) {
    if (a.shuffled) shuffle_particles(b, 1u);
    return b;
  };
  std::ostringstream labels;
  if (a.flow_time > 0.0) labels << ", flowing " << a.flow_time << " s";
  if (a.shuffled) labels << ", shuffled";
  const std::string order = labels.str();
  const BedState bed = prepared(as_bed(base_bed));

  std::vector<Figure> figures;
  auto add = [&](Figure f) {
    figures.push_back(std::move(f));
    if (!a.json) std::fprintf(stderr, "  %s / %s: %.2f us/step\n", figures.back().name.c_str(),
                              figures.back().execution.c_str(), figures.back().us_per_step);
  };
  if (!a.skip_base) {
    add(time_scenes("base case" + order, base_scene, bed, backend, automatic, 1, a.steps, a.repeats, a.phases));
    TimedBed eighth_bed;
    try {
      eighth_bed = timed_bed(eighth, backend, bed_execution, a.settle_time, a.flow_time, a.json);
    } catch (const engine::InputError& e) {
      if (!e.file().empty()) throw;
      throw eighth_error(e.json_path(), e.message());
    }
    add(time_scenes("1/8-size base case" + order, timed_scene(eighth, eighth_bed),
                    prepared(as_bed(eighth_bed.snapshot)), backend, automatic, 1, a.steps, a.repeats));
  }
  if (a.variants && cuda) {
    for (const engine::StepPath path :
         {engine::StepPath::Graph, engine::StepPath::Persistent, engine::StepPath::Plain}) {
      for (const int lanes : {1, 2, 4, 8}) {
        // A register budget other than the default exists for 1 or 4 lanes off the
        // persistent path only; the other variants keep the default.
        const bool budget = (lanes == 1 || lanes == 4) && path != engine::StepPath::Persistent;
        add(time_scenes("base case" + order, base_scene, bed, backend,
                        engine::CudaExecution{lanes, path, budget ? a.blocks_per_sm : 0}, 1,
                        a.steps, a.repeats));
      }
    }
  }
  for (const double target : a.sizes) {
    const int copies = std::max(1, static_cast<int>(std::lround(target / base_bed.position.size())));
    const engine::Scene s = long_drum_scene(base, copies, static_cast<std::int64_t>(base_bed.position.size()));
    const BedState tiled = prepared(tile_along_axis(base_bed, copies, base.drum.length));
    // Fewer steps for the big drums (each step is long enough to time on its own), but not
    // below 50 on that account; never more than --steps asks for.
    const long long budget = static_cast<long long>(4e8 / (cuda ? 1.0 : 50.0) / s.particles.count);
    const long long steps = std::min<long long>(a.steps, std::max(50LL, budget));
    // Without --lanes, every lane count a default can take (2 where a kernel exists for it).
    std::vector<engine::CudaExecution> runs{automatic};
    if (cuda && a.lanes == 0) {
      runs.clear();
      for (const int lanes : {1, 2, 4}) {
        engine::CudaExecution e = automatic;
        e.threads_per_particle = lanes;
        if (lanes != 2 || engine::two_lanes_compiled(e)) runs.push_back(e);
      }
    }
    for (const engine::CudaExecution& e : runs) {
      add(time_scenes("long drum x" + std::to_string(copies) + order, s, tiled, backend, e, 1, steps,
                      std::min(a.repeats, 3), a.phases));
    }
  }
  for (const int k : a.concurrent) {
    engine::CudaExecution shared = automatic;
    shared.concurrent_scenes = k;  // the default lanes count all k scenes' particles, as a study's
    add(time_scenes("base case" + order, base_scene, bed, backend, shared, k, a.steps, a.repeats));
  }
  print(figures, a, backend);
  if (cuda && !a.json) {
    std::printf("device copy bandwidth (cudaMemcpy, read + write): %.3e bytes/s\n",
                engine::cuda_copy_bandwidth());
  }
  if (!a.out.empty()) write_json_output(a.out, "bench.json", figures_json(figures, a, backend));
  return kExitOk;
}

}  // namespace

Command add_bench_command(CLI::App& root) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* cmd = root.add_subcommand("bench", "Per-step latency and particle-steps per second");
  cmd->add_flag("--json", args->json, "print the figures as JSON");
  cmd->add_option("--out", args->out, "also write the figures as JSON to DIR/bench.json")
      ->transform(non_empty_path());
  cmd->add_option("--steps", args->steps, "steps per timed repeat (default 2000; a long drum of --sizes takes fewer)")->transform(whole_number(1, 1000000000000LL));
  cmd->add_option("--repeats", args->repeats, "timed repeats, the median reported (default 5; --sizes take at most 3)")
      ->transform(whole_number(1, 1000000));
  cmd->add_option("--settle-time", args->settle_time, "settling before timing [s] (default 0.1)")
      ->check(finite_non_negative());
  cmd->add_option("--flow-time", args->flow_time,
                  "after settling, turn the drum this long [s] and time the flowing bed (a study's "
                  "mixing run) instead of the settled one (default 0)")
      ->check(finite_non_negative());
  cmd->add_option("--base-case", args->base_case, "base case scene file")->check(CLI::ExistingFile);
  cmd->add_flag("--variants", args->variants,
                "CUDA: the base case for every step path and threads per particle");
  cmd->add_option("--check-interval", args->check_interval,
                  "steps between instability checks (default: the scene's)")
      ->transform(whole_number(1, 2147483647));
  cmd->add_option("--path", args->path,
                  "CUDA step path: graph, persistent, plain, or auto (persistent for one scene of at "
                  "most 2e5 particles, else graph)")
      ->check(CLI::IsMember({"auto", "graph", "persistent", "plain"}));
  cmd->add_option("--lanes", args->lanes, "CUDA threads per particle (1, 2, 4, 8; default: by the particles on the card)")
      ->check(CLI::IsMember({0, 1, 2, 4, 8}));
  cmd->add_flag("--phases", args->phases,
                "CUDA: after timing each single scene, the device time of each part of a step");
  cmd->add_option("--fidelity", args->fidelity,
                  "time the base case at a study fidelity level (screening, fine, production)");
  cmd->add_option("--blocks-per-sm", args->blocks_per_sm,
                  "CUDA: register budget of the step kernel in resident blocks per SM (4, 6, 8)")
      ->check(CLI::IsMember({0, 4, 6, 8}));
  add_pooling_options(*cmd, args->pooling);
  cmd->add_option("--cell-order", args->cell_order,
                  "CUDA: how the device numbers its cells, so the particles' order after a sort by "
                  "cell: xyz (x fastest; the default) or axial (along the drum's axis first, the "
                  "initial lattice's order; measured mixed, engine/cuda/cell_grid.hpp)")
      ->check(CLI::IsMember({"xyz", "axial"}));
  cmd->add_flag("--shuffled", args->shuffled,
                  "time every bed with its particles in a random order (the memory layout of a "
                  "bed that has mixed), not the settled lattice's nearly spatial one; both backends "
                  "sort it by cell before timing unless --reorder-every 0");
  cmd->add_option("--reorder-every", args->reorder_every,
                  "sort the particles by cell every N neighbour rebuilds (0: never; default: the "
                  "scene's neighbours.reorder_every)")
      ->transform(whole_number(0, 2147483647));
  cmd->add_flag("--skip-base", args->skip_base, "leave out the base and 1/8-size cases");
  cmd->add_option("--sizes", args->sizes,
                  "particle counts of long drums to time (e.g. 1e5 1e6 1e7; each the nearest whole number of copies "
                  "of the base bed, at least one; at most a scene's "
                  "40,000,000, engine::kMaxParticleCount)")
      ->transform(whole_number(1, engine::kMaxParticleCount));
  cmd->add_option("--concurrent", args->concurrent,
                  "numbers of base-case scenes to advance at once (e.g. 1 4 16 32; at most 1024)")
      ->transform(whole_number(1, kMaxConcurrent));
  add_backend_option(*cmd, args->backend);
  add_threads_option(*cmd, args->threads);
  return [args] { return bench(*args); };
}

}  // namespace app
