#include "study/confirm.hpp"

#include <cstdint>
#include <limits>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <sstream>

#include "engine/errors.hpp"
#include "study/atomic_text_file.hpp"
#include "study/fidelity_levels.hpp"
#include "study/report.hpp"

namespace study {

std::vector<DesignSummary> summarise_designs(const std::vector<Evaluation>& evaluations) {
  std::vector<DesignSummary> designs;
  std::vector<std::vector<double>> finite;
  for (const Evaluation& e : evaluations) {
    if (!e.evaluated) continue;
    auto it = std::find_if(designs.begin(), designs.end(),
                           [&](const DesignSummary& d) { return d.values == e.request.values; });
    if (it == designs.end()) {
      designs.push_back({e.request.values});
      finite.emplace_back();
      it = designs.end() - 1;
    }
    ++it->seeds;
    if (std::isfinite(e.objective)) {
      finite[it - designs.begin()].push_back(e.objective);
      // As optimise counts its best design's (drivers.cpp): only runs that entered the mean.
      if (e.result.status == RunStatus::Censored) ++it->censored;
    }
  }
  for (std::size_t k = 0; k < designs.size(); ++k) {
    const std::vector<double>& v = finite[k];
    DesignSummary& d = designs[k];
    d.finite = static_cast<int>(v.size());
    d.mean = v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
    double ss = 0.0;
    for (double x : v) ss += (x - d.mean) * (x - d.mean);
    d.sd = v.size() > 1 ? std::sqrt(ss / (v.size() - 1)) : NAN;
  }
  return designs;
}

std::vector<DesignSummary> best_designs(const std::vector<Evaluation>& evaluations, int count) {
  std::vector<DesignSummary> all = summarise_designs(evaluations);
  all.erase(std::remove_if(all.begin(), all.end(), [](const DesignSummary& d) { return d.finite == 0; }),
            all.end());
  std::stable_sort(all.begin(), all.end(),
                   [](const DesignSummary& a, const DesignSummary& b) { return a.mean < b.mean; });
  if (count >= 0 && all.size() > static_cast<std::size_t>(count)) all.resize(count);
  return all;
}

const FidelityLevel& check_confirmation(const Study& screening, const std::string& fidelity,
                                        const std::string& fidelity_pointer) {
  const FidelityLevel& level = fidelity_level(fidelity, "command line", fidelity_pointer);
  if (level.name == screening.fidelity) {
    throw engine::InputError("command line", fidelity_pointer,
                             "the study is already at level \"" + level.name +
                                 "\": its cache holds these very runs; confirm at another level");
  }
  // A study that varies a field the level sets (dt, Y, precision) would have every design
  // collapse onto the level's value: its designs cannot be confirmed at a level.
  for (std::size_t i = 0; i < screening.parameters.size(); ++i) {
    for (const std::string& field : fidelity_fields()) {
      if (screening.parameters[i].pointer == field) {
        throw engine::InputError(screening.file, "/parameters/" + std::to_string(i),
                                 "the study varies " + field + ", which fidelity level \"" +
                                     level.name + "\" sets: its designs cannot be confirmed at a level");
      }
    }
  }
  // The level's scene of the base must be valid (as when a study file names it).
  try {
    apply_fidelity(level, screening.base_scene, screening.file);
  } catch (const engine::InputError& e) {
    throw engine::InputError("command line", fidelity_pointer,
                             "level \"" + level.name + "\" gives an invalid base scene for " +
                                 screening.file + ": " + e.json_path() + ": " + e.message());
  }
  return level;
}

Study confirmation_study(const Study& screening, const std::vector<DesignSummary>& designs,
                         const std::string& fidelity, int replicates,
                         const std::string& fidelity_pointer) {
  const FidelityLevel& level = check_confirmation(screening, fidelity, fidelity_pointer);
  // As read_study_file checks the study's own replicates: the last seed must not wrap.
  if (replicates < 1 ||
      static_cast<std::uint64_t>(replicates - 1) > std::numeric_limits<std::uint64_t>::max() - screening.base_seed) {
    throw engine::InputError("command line", "--replicates",
                             "expected 1 <= replicates and base_seed + replicates - 1 <= 18446744073709551615 "
                             "(replicate r runs seed base_seed + r; the study's base_seed is " +
                                 std::to_string(screening.base_seed) + "), found " + std::to_string(replicates));
  }
  Study s = screening;
  s.name = screening.name + "_confirm";
  s.fidelity = level.name;
  s.driver = Driver::Sweep;
  s.replicates = replicates;
  s.sweep = SweepSpec{};
  for (const DesignSummary& d : designs) {
    s.sweep.points.push_back(d.values);
    s.sweep.replicates.push_back(replicates);
  }
  return s;
}

namespace {

// Rank 1, 2, ... by mean (designs without one: empty).
std::vector<int> ranks(const std::vector<double>& means) {
  std::vector<std::size_t> order(means.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (std::isnan(means[a]) != std::isnan(means[b])) return std::isnan(means[b]);
    return means[a] < means[b];
  });
  std::vector<int> r(means.size(), 0);
  int next = 1;
  for (std::size_t k : order) r[k] = std::isnan(means[k]) ? 0 : next++;
  return r;
}

}  // namespace

std::string write_confirmation_table(const Study& screening, const std::vector<DesignSummary>& screened,
                                     const std::vector<DesignSummary>& confirmed,
                                     const std::string& fidelity, const std::string& dir) {
  std::vector<double> screen_mean, confirm_mean;
  std::vector<const DesignSummary*> match;
  for (const DesignSummary& d : screened) {
    auto it = std::find_if(confirmed.begin(), confirmed.end(),
                           [&](const DesignSummary& c) { return c.values == d.values; });
    match.push_back(it == confirmed.end() ? nullptr : &*it);
    screen_mean.push_back(d.mean);
    confirm_mean.push_back(match.back() ? match.back()->mean : NAN);
  }
  const std::vector<int> screen_rank = ranks(screen_mean), confirm_rank = ranks(confirm_mean);
  const std::string level = screening.fidelity.empty() ? "scene" : screening.fidelity;
  std::ostringstream csv;
  for (const Parameter& p : screening.parameters) csv << '"' << p.name << "\",";
  csv << "objective,screening_fidelity,screening_mean,screening_sd,screening_seeds,screening_rank,"
         "confirm_fidelity,confirm_mean,confirm_sd,confirm_seeds,confirm_finite,confirm_rank\n";
  for (std::size_t k = 0; k < screened.size(); ++k) {
    const DesignSummary& d = screened[k];
    for (std::size_t i = 0; i < d.values.size(); ++i)
      csv << value_text(screening.parameters[i], d.values[i]) << ',';
    const DesignSummary* c = match[k];
    csv << screening.objective << ',' << level << ',' << csv_number(d.mean) << ',' << csv_number(d.sd) << ','
        << d.finite << ',' << screen_rank[k] << ',' << fidelity << ','
        << (c ? csv_number(c->mean) : "") << ',' << (c ? csv_number(c->sd) : "") << ',' << (c ? c->seeds : 0)
        << ',' << (c ? c->finite : 0) << ',' << (confirm_rank[k] ? std::to_string(confirm_rank[k]) : "")
        << '\n';
  }
  const std::filesystem::path path = std::filesystem::path(dir) / "confirm.csv";
  std::filesystem::create_directories(dir);
  write_text_atomically(path, csv.str());
  return path.string();
}

}  // namespace study
