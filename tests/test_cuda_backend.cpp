// The CUDA backend against the CPU reference, on the device (skipped without one): the
// same steps from the same settled start, the validation cases, and the angle of repose.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <vector>

#include "engine/backends.hpp"
#include "engine/errors.hpp"
#include "engine/scene_file.hpp"
#include "engine/validation/validation_cases.hpp"
#include "expect_case_within_tolerance.hpp"
#include "require_device.hpp"

using namespace engine;

namespace {

#define REQUIRE_DEVICE() TUMBLER_REQUIRE_DEVICE(cuda_backend_available)

// How far the device may be from the CPU reference. The device code is built without
// multiply-add contraction and runs the shared law's double arithmetic in the CPU's order,
// so the default build agrees bit for bit: 0, as every comparison printed on the H100 and
// H200 in session 20 (0.000e+00 on every path, lane count and blocks-per-SM budget).
// The contracted build (TUMBLER_CUDA_FMAD, an experiment) rounds differently and is held
// to the bound, 1e-9 relative in positions after 1,000 steps.
#ifdef TUMBLER_CUDA_FMAD_BUILD
constexpr double kCpuAgreement = 1e-9;
#else
constexpr double kCpuAgreement = 0.0;
#endif

std::map<std::uint32_t, Vec3> by_id(const Snapshot& s) {
  std::map<std::uint32_t, Vec3> m;
  for (std::size_t i = 0; i < s.id.size(); ++i) m[s.id[i]] = s.position[i];
  return m;
}

// Largest |x_gpu - x_cpu| / |x_cpu| over all particles; infinite where either is not finite
// (std::max would drop a NaN and count it as agreement).
double max_relative_difference(const Snapshot& a, const Snapshot& b) {
  const auto ma = by_id(a), mb = by_id(b);
  double worst = 0.0;
  for (const auto& [id, x] : ma) {
    const double d = norm(x - mb.at(id)) / norm(x);
    if (!std::isfinite(d)) return std::numeric_limits<double>::infinity();
    worst = std::max(worst, d);
  }
  return worst;
}

// A bed settled on the device: the common start of every backend compared below.
Snapshot settled_on_device(const Scene& s) {
  auto sim = make_simulation(s, Backend::Cuda);
  sim->settle();
  return sim->snapshot(true);
}

// A simulation of s on backend b from the settled bed, the drum turning.
std::unique_ptr<Simulation> started_from(const Scene& s, Backend b, const Snapshot& bed,
                                         const CudaExecution& e = {}) {
  auto sim = make_simulation(s, b, e);
  sim->set_state(bed.position, bed.velocity, bed.angular_velocity, bed.radius);
  sim->start_mixing();
  return sim;
}

}  // namespace

namespace {

// 1,050 steps (ten 100-step graphs, then a 50-step plain chunk) of scene s from the same
// settled start on the CPU and on the device for each execution: positions within
// kCpuAgreement relative (bit for bit; the bound is 1e-9), and the
// same rebuilds, contacts, stability number and largest overlap (the run-time checks see
// the same numbers on both backends).
void expect_device_matches_cpu(const Scene& s, const std::vector<CudaExecution>& runs,
                               const char* label, double bound = kCpuAgreement) {
  const long long steps = 1050;
  const Snapshot settled = settled_on_device(s);
  auto cpu = started_from(s, Backend::Cpu, settled);
  cpu->advance(steps);
  const Snapshot a = cpu->snapshot(false);
  const Diagnostics cpu_diag = cpu->diagnostics();
  for (const CudaExecution& e : runs) {
    auto gpu = started_from(s, Backend::Cuda, settled, e);
    gpu->advance(steps);
    const double diff = max_relative_difference(a, gpu->snapshot(false));
    std::printf("%s, %s, %d threads/particle%s: max relative position difference after %lld "
                "steps: %.3e\n", label, to_string(e.path), e.threads_per_particle,
                e.pooling == engine::Pooling::On ? ", pooled" : "", steps, diff);
    EXPECT_LE(diff, bound) << label << ", " << to_string(e.path) << ", " << e.threads_per_particle
                           << " lanes" << (e.pooling == engine::Pooling::On ? ", pooled" : "");
    const Diagnostics d = gpu->diagnostics();
    EXPECT_EQ(cpu_diag.rebuilds, d.rebuilds);
    EXPECT_EQ(cpu_diag.contacts, d.contacts);
    // The run-time checks' numbers are equal where the positions are bit for bit; the
    // contracted build (bound > 0) only prints them: its allowed drift, 1e-9 of a 0.1 m
    // position, is 1e-4 of a 1 µm overlap, too much for a bound derived from the first.
    if (bound == 0.0) {
      EXPECT_EQ(cpu_diag.stability_number, d.stability_number);
      EXPECT_EQ(cpu_diag.max_overlap_ratio, d.max_overlap_ratio);
    } else {
      std::printf("  stability number %.17g (CPU %.17g), largest overlap / d %.17g (CPU %.17g)\n",
                  d.stability_number, cpu_diag.stability_number, d.max_overlap_ratio,
                  cpu_diag.max_overlap_ratio);
    }
  }
}

Scene base_case_for_comparison() {
  Scene s = read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json");
  s.settling.max_time = 0.2;
  return s;
}

}  // namespace

// Every way the CUDA backend can run a step (1, 2, 4, 8 threads per particle; graph,
// persistent kernel or plain launches) runs the same double arithmetic in the same order
// as the CPU backend, so they agree bit for bit.
TEST(CudaBackend, BaseCaseThousandStepsMatchCpu) {
  REQUIRE_DEVICE();
  std::vector<CudaExecution> runs;
  for (const StepPath path : {StepPath::Graph, StepPath::Persistent, StepPath::Plain}) {
    for (const int lanes : {1, 2, 4, 8}) runs.push_back(CudaExecution{lanes, path});
  }
  expect_device_matches_cpu(base_case_for_comparison(), runs, "double forces");
}

// Float forces (numerics.force_precision "float"): the device evaluates each contact in
// float exactly as the CPU backend does (same template of the shared law, same casts at
// the contact's boundary, sums in double), so the two agree bit for bit here too. The
// persistent path has no float kernel and says so by the field's name.
TEST(CudaBackend, FloatForcesMatchCpuFloat) {
  REQUIRE_DEVICE();
  Scene s = base_case_for_comparison();
  s.numerics.force_precision = ForcePrecision::Float;
  expect_device_matches_cpu(s, {CudaExecution{4, StepPath::Graph}, CudaExecution{1, StepPath::Plain}},
                            "float forces");
  try {
    make_simulation(s, Backend::Cuda, CudaExecution{4, StepPath::Persistent});
    FAIL() << "the persistent path accepted float forces";
  } catch (const InputError& e) {
    EXPECT_EQ(e.json_path(), "/numerics/force_precision");
  }
}

// The same through neighbour-list rebuilds: a skin of d/30 makes the list rebuild every
// few hundred steps, so the device's build, history carry-over and conditional rebuild
// nodes are compared against the CPU reference several times.
TEST(CudaBackend, RebuildsMatchCpu) {
  REQUIRE_DEVICE();
  Scene s = read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json");
  s.settling.max_time = 0.2;
  s.neighbours.skin = s.particles.diameter / 30.0;
  const long long steps = 2000;
  const Snapshot settled = settled_on_device(s);
  auto cpu = started_from(s, Backend::Cpu, settled);
  const long long rebuilds_before = cpu->diagnostics().rebuilds;
  cpu->advance(steps);
  const Snapshot a = cpu->snapshot(false);
  const Diagnostics cpu_diag = cpu->diagnostics();
  ASSERT_GE(cpu_diag.rebuilds - rebuilds_before, 3) << "the run should cross several rebuilds";
  // The other register budgets (spilling kernels) compute the same arithmetic too.
  for (const CudaExecution e : {CudaExecution{1, StepPath::Graph}, CudaExecution{4, StepPath::Graph},
                                CudaExecution{4, StepPath::Persistent}, CudaExecution{1, StepPath::Persistent},
                                CudaExecution{8, StepPath::Plain}, CudaExecution{4, StepPath::Graph, 6},
                                CudaExecution{1, StepPath::Graph, 8}, CudaExecution{4, StepPath::Plain, 8}}) {
    auto gpu = started_from(s, Backend::Cuda, settled, e);
    gpu->advance(steps);
    const double diff = max_relative_difference(a, gpu->snapshot(false));
    std::printf("skin d/30, %s, %d threads/particle, %d blocks/SM: %lld rebuilds, max relative "
                "difference %.3e\n",
                to_string(e.path), e.threads_per_particle, e.blocks_per_sm,
                static_cast<long long>(cpu_diag.rebuilds - rebuilds_before), diff);
    EXPECT_LE(diff, kCpuAgreement);
    EXPECT_EQ(cpu_diag.rebuilds, gpu->diagnostics().rebuilds);
  }
}

// Pooled contact evaluation (CudaExecution::pooling): a warp's contacts 32 at a time,
// whoever owns them; each particle still adds its own contributions in its queue order, so
// it agrees with the CPU bit for bit, over plain steps and through rebuilds. The
// combinations it is not compiled for are refused.
TEST(CudaBackend, PooledContactsMatchCpu) {
  REQUIRE_DEVICE();
  // The default execution with 8 scenes' particles on the card (112,240: one lane, and
  // pooled by Pooling::Auto, pools_by_default), as a study with --concurrent 8 runs it.
  CudaExecution crowded;
  crowded.concurrent_scenes = 8;
  ASSERT_TRUE(engine::resolved_pooled(crowded, 14030, false));
  expect_device_matches_cpu(base_case_for_comparison(),
                            {CudaExecution{1, StepPath::Graph, 0, engine::Pooling::On}, CudaExecution{4, StepPath::Graph, 0, engine::Pooling::On},
                             CudaExecution{4, StepPath::Plain, 0, engine::Pooling::On}, crowded},
                            "pooled contacts");  // bit for bit, as every comparison with the CPU
  Scene s = read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json");
  s.settling.max_time = 0.2;
  s.neighbours.skin = s.particles.diameter / 30.0;
  const Snapshot settled = settled_on_device(s);
  auto cpu = started_from(s, Backend::Cpu, settled);
  const long long before = cpu->diagnostics().rebuilds;
  cpu->advance(2000);
  ASSERT_GE(cpu->diagnostics().rebuilds - before, 3);
  for (const CudaExecution e : {CudaExecution{4, StepPath::Graph, 0, engine::Pooling::On}, CudaExecution{1, StepPath::Plain, 0, engine::Pooling::On}}) {
    auto gpu = started_from(s, Backend::Cuda, settled, e);
    gpu->advance(2000);
    EXPECT_LE(max_relative_difference(cpu->snapshot(false), gpu->snapshot(false)), kCpuAgreement)
        << e.threads_per_particle << " lanes, " << to_string(e.path);
    EXPECT_EQ(cpu->diagnostics().rebuilds, gpu->diagnostics().rebuilds);
  }
  const Scene base = base_case_for_comparison();
  EXPECT_THROW(make_simulation(base, Backend::Cuda, CudaExecution{2, StepPath::Graph, 0, engine::Pooling::On}), std::invalid_argument);
  EXPECT_THROW(make_simulation(base, Backend::Cuda, CudaExecution{4, StepPath::Graph, 8, engine::Pooling::On}), std::invalid_argument);
  EXPECT_THROW(make_simulation(base, Backend::Cuda, CudaExecution{4, StepPath::Persistent, 0, engine::Pooling::On}),
               std::invalid_argument);
}

// A device run continued from its saved state (engine::EngineState) is the uninterrupted
// run bit for bit, through rebuilds (skin d/30); so is a CPU run continued on the device
// from the CPU's state, against the CPU's own continuation (the same arithmetic). Passed on
// an H100 on 2026-12-15 (session 11), since when CudaSimulation::can_save_state() is true.
TEST(CudaBackend, ContinuingFromASavedStateIsTheUninterruptedRun) {
  REQUIRE_DEVICE();
  Scene s = read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json");
  s.settling.max_time = 0.2;
  s.neighbours.skin = s.particles.diameter / 30.0;
  const Snapshot settled = settled_on_device(s);
  // The graph path and the persistent one (the default here since session 21): each saves and
  // continues; odd advances (1, then 1049) leave whole chunks of 100 steps.
  for (const CudaExecution e : {CudaExecution{0, StepPath::Graph}, CudaExecution{4, StepPath::Persistent}}) {
    auto straight = started_from(s, Backend::Cuda, settled, e);
    auto first = started_from(s, Backend::Cuda, settled, e);
    straight->advance(1000);
    first->advance(1000);
    const EngineState saved = first->state();
    EXPECT_FALSE(saved.pairs.empty());
    straight->advance(1050);
    auto resumed = make_simulation(s, Backend::Cuda, e);
    resumed->restore(saved);
    // Before any step, a restored state carries the count it was restored with, as on the
    // CPU (a review, session 37: one fewer, so that each resume -> save -> resume lost one).
    EXPECT_EQ(resumed->state().rebuilds, saved.rebuilds);
    EXPECT_EQ(resumed->diagnostics().rebuilds, saved.rebuilds);
    // The restore's own build (on the first step) is counted in advance: after it, the
    // count is the saved one.
    resumed->advance(1);
    EXPECT_EQ(resumed->diagnostics().rebuilds, saved.rebuilds);
    resumed->advance(1049);
    EXPECT_EQ(max_relative_difference(straight->snapshot(false), resumed->snapshot(false)), 0.0)
        << to_string(e.path);
    EXPECT_EQ(straight->snapshot(false).drum_angle, resumed->snapshot(false).drum_angle);
    // Rebuilds happened in the continuation (they need not fall on the uninterrupted run's
    // steps: the restore's build moves the displacement reference).
    EXPECT_GT(resumed->diagnostics().rebuilds - saved.rebuilds, 2);
  }

  auto cpu = started_from(s, Backend::Cpu, settled);
  cpu->advance(1000);
  const EngineState cpu_saved = cpu->state();
  cpu->advance(1050);
  auto on_device = make_simulation(s, Backend::Cuda);
  on_device->restore(cpu_saved);
  on_device->advance(1050);
  EXPECT_LE(max_relative_difference(cpu->snapshot(false), on_device->snapshot(false)), kCpuAgreement);
}

// A run as a study samples it: advances of a sampling interval's steps (here 137, not a
// whole number of 100-step chunks), a snapshot after each. Every path agrees with the CPU
// bit for bit at every snapshot, so the persistent path's partial chunks (one cooperative
// launch of 37 steps, odd: the buffers swap) and the graph path's plain remainders keep
// the cadence of a whole run. Written in session 21 (2026-12-16).
TEST(CudaBackend, SamplingCadenceMatchesCpu) {
  REQUIRE_DEVICE();
  const Scene s = base_case_for_comparison();
  const Snapshot settled = settled_on_device(s);
  auto cpu = started_from(s, Backend::Cpu, settled);
  std::vector<std::unique_ptr<Simulation>> gpus;
  for (const CudaExecution e : {CudaExecution{0, StepPath::Graph}, CudaExecution{4, StepPath::Persistent},
                                CudaExecution{1, StepPath::Persistent}}) {
    gpus.push_back(started_from(s, Backend::Cuda, settled, e));
  }
  for (int sample = 0; sample < 8; ++sample) {
    cpu->advance(137);
    const Snapshot a = cpu->snapshot(false);
    for (std::size_t g = 0; g < gpus.size(); ++g) {
      gpus[g]->advance(137);
      const Snapshot b = gpus[g]->snapshot(false);
      EXPECT_LE(max_relative_difference(a, b), kCpuAgreement) << "run " << g << ", sample " << sample;
      EXPECT_EQ(a.step, b.step);
      EXPECT_EQ(a.drum_angle, b.drum_angle);
    }
  }
}

// The sort by cell (engine/cuda/reorder_kernels.cuh) moves every per-particle array, the
// contact histories and the ids, and translates the rows' partner indices; the rows stay
// in partner-id order, so no result changes. Here neighbours.reorder_every is 1 and the
// skin d/30 (a rebuild every few hundred steps), so the device sorts at the start and
// after each rebuild its checks see, and the CPU at each of its rebuilds; the bed is the
// settled one with its particles in a random order, so the first sort moves nearly every
// particle. Device and CPU agree bit for bit through the sorts; the snapshots come back
// in id order with each particle's species; a state saved after sorts continues, on the
// device and on the CPU, as the uninterrupted run. Written in session 21 (2026-12-16).
TEST(CudaBackend, SortingByCellChangesNoResult) {
  REQUIRE_DEVICE();
  Scene s = read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json");
  s.settling.max_time = 0.2;
  s.neighbours.skin = s.particles.diameter / 30.0;
  s.neighbours.reorder_every = 1;
  const Snapshot settled = settled_on_device(s);
  Snapshot bed = settled;
  std::vector<std::size_t> order(settled.position.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::shuffle(order.begin(), order.end(), std::mt19937(11));
  for (std::size_t i = 0; i < order.size(); ++i) {
    bed.position[i] = settled.position[order[i]];
    bed.velocity[i] = settled.velocity[order[i]];
    bed.angular_velocity[i] = settled.angular_velocity[order[i]];
    bed.radius[i] = settled.radius[order[i]];
  }
  const long long steps = 2000;
  auto cpu = started_from(s, Backend::Cpu, bed);
  cpu->advance(steps);
  const Snapshot a = cpu->snapshot(false);
  const Diagnostics cpu_diag = cpu->diagnostics();
  ASSERT_GE(cpu_diag.reorders, 3) << "the CPU should sort at several rebuilds";
  std::map<std::uint32_t, int> cpu_species;
  for (std::size_t i = 0; i < a.id.size(); ++i) cpu_species[a.id[i]] = a.species[i];
  // The last run never sorts (the scene's reorder_every 0; the CPU reference still sorts):
  // the unsorted arrays, the device's only order before session 26, give the same result.
  Scene never_sorted = s;
  never_sorted.neighbours.reorder_every = 0;
  struct SortRun {
    CudaExecution e;
    bool sorts;
  };
  // One sorted run numbers its cells along the drum's axis first (CellOrder::Axial, an
  // experiment): another order of the arrays, the same result.
  CudaExecution axial{4, StepPath::Graph};
  axial.cell_order = engine::CellOrder::Axial;
  for (const auto& [e, sorts] : {SortRun{{4, StepPath::Graph}, true}, SortRun{{4, StepPath::Persistent}, true},
                                 SortRun{{1, StepPath::Plain}, true}, SortRun{{2, StepPath::Graph}, true},
                                 SortRun{axial, true}, SortRun{{4, StepPath::Graph}, false}}) {
    auto gpu = started_from(sorts ? s : never_sorted, Backend::Cuda, bed, e);
    gpu->advance(steps);
    const Snapshot b = gpu->snapshot(false);
    const Diagnostics d = gpu->diagnostics();
    std::printf("%s, %s, %d threads/particle%s: %lld sorts (CPU %lld), max relative difference %.3e\n",
                sorts ? "sorted by cell every rebuild" : "never sorted", to_string(e.path),
                e.threads_per_particle, e.cell_order == engine::CellOrder::Axial ? ", cells axial" : "",
                d.reorders, cpu_diag.reorders, max_relative_difference(a, b));
    if (sorts) {
      EXPECT_GE(d.reorders, 3);
    } else {
      EXPECT_EQ(d.reorders, 0);
    }
    EXPECT_LE(max_relative_difference(a, b), kCpuAgreement) << to_string(e.path) << ", " << e.threads_per_particle;
    EXPECT_EQ(cpu_diag.rebuilds, d.rebuilds);
    EXPECT_EQ(cpu_diag.contacts, d.contacts);
    if (kCpuAgreement == 0.0) {
      EXPECT_EQ(cpu_diag.max_overlap_ratio, d.max_overlap_ratio);
    }
    for (std::size_t i = 0; i < b.id.size(); ++i) {
      ASSERT_EQ(b.id[i], i) << "a snapshot in persistent id order";
      ASSERT_EQ(b.species[i], cpu_species.at(b.id[i])) << "the species of particle " << i;
    }
  }
  const CudaExecution sorting;  // the default execution; s sorts at every rebuild
  auto straight = started_from(s, Backend::Cuda, bed, sorting);
  auto first = started_from(s, Backend::Cuda, bed, sorting);
  straight->advance(1000);
  first->advance(1000);
  ASSERT_GE(first->diagnostics().reorders, 2);
  const EngineState saved = first->state();
  EXPECT_FALSE(saved.pairs.empty());
  straight->advance(1050);
  auto resumed = make_simulation(s, Backend::Cuda, sorting);
  resumed->restore(saved);
  resumed->advance(1050);
  EXPECT_EQ(max_relative_difference(straight->snapshot(false), resumed->snapshot(false)), 0.0);
  auto on_cpu = make_simulation(s, Backend::Cpu);
  on_cpu->restore(saved);
  on_cpu->advance(1050);
  EXPECT_LE(max_relative_difference(straight->snapshot(false), on_cpu->snapshot(false)), kCpuAgreement);

  // Polydisperse grains (diameter_spread 0.2): 44-slot rows, and each partner's own radius
  // and inertia gathered, moved by the sort with the rest.
  // 10,000 of them: the loose starting lattice is spaced for the largest grain, 1.2 d, and
  // holds 12,004 in this drum (the base case's 14,030 are refused, as they should be).
  Scene poly = s;
  poly.particles.diameter_spread = 0.2;
  poly.particles.count = 10000;
  const Snapshot poly_bed = settled_on_device(poly);
  auto poly_cpu = started_from(poly, Backend::Cpu, poly_bed);
  poly_cpu->advance(1000);
  const CudaExecution poly_sorting{4, StepPath::Graph};
  auto poly_gpu = started_from(poly, Backend::Cuda, poly_bed, poly_sorting);
  poly_gpu->advance(1000);
  EXPECT_GE(poly_gpu->diagnostics().reorders, 1);
  EXPECT_LE(max_relative_difference(poly_cpu->snapshot(false), poly_gpu->snapshot(false)), kCpuAgreement);
}

// States the device cannot hold stop where they are seen (a review of the CUDA backend,
// session 37): a grain larger than the scene's, whose neighbours beyond the next cell the
// device's grid (sized from the scene's grains; the CPU's from the radii it is given)
// would miss; and a neighbour row that filled up, which only diagnostics() reported, so a
// snapshot or a saved state taken between the run's checks carried forces from rows with
// partners dropped.
TEST(CudaBackend, StatesTheDeviceCannotHoldAreRefused) {
  REQUIRE_DEVICE();
  const Scene s = read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json");
  auto sim = make_simulation(s, Backend::Cuda);
  Snapshot bed = sim->snapshot(true);  // the initial lattice, spaced apart
  EXPECT_NO_THROW(sim->state());
  const double d = s.particles.diameter;
  std::vector<double> larger = bed.radius;
  larger[3] = 0.75 * d;  // reach 1.5 d + skin: more than the grid's cell, d + skin
  EXPECT_THROW(sim->set_state(bed.position, bed.velocity, bed.angular_velocity, larger), std::invalid_argument);
  // 23 grains on a sphere of radius d / 2 around grain 0: all within d + skin of it, more
  // than a monodisperse row's 20 slots (kMonoNeighbours). set_state builds the new
  // state's rows at once (the first step's rolling cap counts their contacts).
  const Vec3 centre = bed.position[0];
  for (int k = 1; k <= 23; ++k) {
    const double z = -1.0 + 2.0 * (k - 0.5) / 23.0, phi = 2.399963229728653 * k;
    const double rho = std::sqrt(1.0 - z * z);
    bed.position[k] = centre + (0.5 * d) * Vec3{rho * std::cos(phi), rho * std::sin(phi), z};
  }
  sim->set_state(bed.position, bed.velocity, bed.angular_velocity, bed.radius);
  EXPECT_THROW(sim->snapshot(false), std::runtime_error);
  EXPECT_THROW(sim->state(), std::runtime_error);
  EXPECT_THROW(sim->diagnostics(), std::runtime_error);
  // A saved state of such a bed (from the CPU, whose rows have no bound) is refused for its
  // full row, not for a contact history whose partner the truncated row lacks.
  auto cpu = make_simulation(s, Backend::Cpu);
  cpu->set_state(bed.position, bed.velocity, bed.angular_velocity, bed.radius);
  auto fresh = make_simulation(s, Backend::Cuda);
  try {
    fresh->restore(cpu->state());
    ADD_FAILURE() << "restored a state whose neighbour row does not fit";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("neighbour row full"), std::string::npos) << e.what();
  }
  int within_reach = 0;
  for (std::size_t j = 1; j < bed.position.size(); ++j) {
    within_reach += norm(bed.position[j] - centre) < d + s.neighbours.skin;
  }
  EXPECT_GE(within_reach, 23) << "the test's own geometry";
}

TEST(CudaBackend, ValidationCasesPassOnTheDevice) {
  REQUIRE_DEVICE();
  const auto cases =
      validation::run_all(Backend::Cuda, std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json");
  for (const auto& c : cases) {
    expect_case_within_tolerance(c.name, c.expected, c.measured, c.tolerance, c.relative, c.pass);
  }
}

// A revolution of the 2,000-particle drum gives the same dynamic angle of repose on the
// GPU as on the CPU, within 1 degree.
TEST(CudaBackend, AngleOfReposeMatchesCpu) {
  REQUIRE_DEVICE();
  const Scene s =
      read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/repose_drum.json");
  const double angle[2] = {validation::revolution_angle_of_repose(s, Backend::Cpu).angle_degrees,
                           validation::revolution_angle_of_repose(s, Backend::Cuda).angle_degrees};
  std::printf("angle of repose: cpu %.2f deg, cuda %.2f deg\n", angle[0], angle[1]);
  EXPECT_NEAR(angle[1], angle[0], 1.0);
}
