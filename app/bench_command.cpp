// tumbler bench: per-step latency and particle-steps per second on the base case and a
// 1/8-size case. A benchmark, never a test: it prints figures and asserts nothing.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
#include "engine/scene_file.hpp"
#include "engine/backends.hpp"

namespace app {

namespace {

struct BenchArgs {
  std::string backend = "cpu";
  std::string base_case = std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json";
  long long steps = 2000;
  int repeats = 5;
  double settle_time = 0.1;
  bool json = false;
  int threads = 0;
};

struct Figure {
  std::string name;
  long long particles = 0;
  double us_per_step = 0.0;      // median over repeats
  double us_per_step_min = 0.0;
  double us_per_step_max = 0.0;
  double particle_steps_per_second = 0.0;
  long long rebuilds = 0;
  int max_neighbours = 0;
  double contacts_per_particle = 0.0;
  double device_bytes_per_particle = 0.0;
};

// The bed settles for settle_time (default 0.1 s, the scenes' minimum settling: the loose
// lattice has collapsed into a dense bed by then, about 3 contacts per particle) so the
// benchmark measures the contact network of a real run; the drum then turns while it is
// timed.
Figure bench_scene(const std::string& name, engine::Scene scene, engine::Backend backend,
                   const BenchArgs& a) {
  scene.settling.min_time = a.settle_time;
  scene.settling.max_time = a.settle_time;
  auto sim = engine::make_simulation(scene, backend);
  sim->settle();
  sim->start_mixing();
  sim->advance(std::max(100LL, a.steps / 10));  // warm-up
  std::vector<double> us;
  for (int r = 0; r < a.repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    sim->advance(a.steps);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    us.push_back(1e6 * s / static_cast<double>(a.steps));
  }
  std::sort(us.begin(), us.end());
  Figure f;
  f.name = name;
  f.particles = sim->particle_count();
  f.us_per_step = us[us.size() / 2];
  f.us_per_step_min = us.front();
  f.us_per_step_max = us.back();
  f.particle_steps_per_second = static_cast<double>(f.particles) / (f.us_per_step * 1e-6);
  const engine::Diagnostics d = sim->diagnostics();
  f.rebuilds = d.rebuilds;
  f.max_neighbours = d.max_neighbours;
  f.contacts_per_particle = static_cast<double>(d.contacts) / static_cast<double>(f.particles);
  f.device_bytes_per_particle =
      static_cast<double>(sim->device_memory_bytes()) / static_cast<double>(f.particles);
  return f;
}

int bench(const BenchArgs& a) {
  apply_threads(a.threads);
  const engine::Backend backend = resolve_backend(a.backend);
  const engine::Scene base = engine::read_scene_file(a.base_case);
  // The 1/8-size case: the base drum halved in radius and length, same fill and grains.
  engine::Scene eighth = base;
  eighth.name = "base_case_eighth";
  eighth.drum.radius *= 0.5;
  eighth.drum.length *= 0.5;
  eighth.particles.count = engine::particle_count_from_fill(
      eighth.particles.fill, eighth.drum.radius, eighth.drum.length,
      eighth.particles.packing_fraction, eighth.particles.diameter);
  eighth.baffles.plates = engine::resolve_plates(eighth.baffles, eighth.drum);

  std::vector<Figure> figures;
  figures.push_back(bench_scene("base case", base, backend, a));
  figures.push_back(bench_scene("1/8-size base case", eighth, backend, a));
  const int threads = omp_get_max_threads();
  if (a.json) {
    nlohmann::json j;
    j["backend"] = engine::to_string(backend);
    j["threads"] = threads;
    j["steps_per_repeat"] = a.steps;
    j["repeats"] = a.repeats;
    for (const Figure& f : figures) {
      j["cases"].push_back({{"name", f.name},
                            {"particles", f.particles},
                            {"us_per_step_median", f.us_per_step},
                            {"us_per_step_min", f.us_per_step_min},
                            {"us_per_step_max", f.us_per_step_max},
                            {"particle_steps_per_second", f.particle_steps_per_second},
                            {"rebuilds", f.rebuilds},
                            {"max_neighbours", f.max_neighbours},
                            {"contacts_per_particle", f.contacts_per_particle},
                            {"device_bytes_per_particle", f.device_bytes_per_particle}});
    }
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf("backend %s, %d threads, %lld steps x %d repeats (median)\n",
                engine::to_string(backend), threads, a.steps, a.repeats);
    std::printf("%-22s %10s %12s %12s %12s %16s %10s %10s\n", "case", "particles", "us/step",
                "min", "max", "particle-steps/s", "contacts/p", "dev B/p");
    for (const Figure& f : figures) {
      std::printf("%-22s %10lld %12.2f %12.2f %12.2f %16.3e %10.2f %10.0f\n", f.name.c_str(),
                  f.particles, f.us_per_step, f.us_per_step_min, f.us_per_step_max,
                  f.particle_steps_per_second, f.contacts_per_particle, f.device_bytes_per_particle);
    }
  }
  return kExitOk;
}

}  // namespace

Command add_bench_command(CLI::App& root) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* cmd = root.add_subcommand("bench", "Per-step latency and particle-steps per second");
  cmd->add_flag("--json", args->json, "print the figures as JSON");
  cmd->add_option("--steps", args->steps, "steps per timed repeat")->check(CLI::PositiveNumber);
  cmd->add_option("--repeats", args->repeats, "timed repeats (the median is reported)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--settle-time", args->settle_time, "settling before timing [s]");
  cmd->add_option("--base-case", args->base_case, "base case scene file")->check(CLI::ExistingFile);
  add_backend_option(*cmd, args->backend);
  add_threads_option(*cmd, args->threads);
  return [args] { return bench(*args); };
}

}  // namespace app
