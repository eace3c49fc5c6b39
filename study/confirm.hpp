#pragma once
// Confirmation of a study's best designs at another fidelity (issue 7: "the best point
// confirmed at production fidelity with replicates"). A screening study ranks designs
// cheaply; `tumbler confirm` takes its K best designs from the cache and evaluates each
// again at the confirmation level (default production) with R seeds, as an explicit sweep
// of those designs, through the same Evaluator and cache as every other study.
//
// Choices:
// - A design is a distinct parameter vector; its screening value is the mean of the
//   finite objectives of its seeds (unstable or failed seeds do not count; a design
//   without any finite objective is not a candidate). Ties keep the study's order.
// - The confirmation study is the screening study with its fidelity replaced, the
//   driver a sweep of the chosen designs, each with the given replicates (seeds
//   base_seed, base_seed + 1, ...), named "<study>_confirm". The study's parameters,
//   base scene and objective stay, so the scenes differ only by the level's fields.
// - Its report is the usual one (evaluations.csv, ...) in results/<study>_confirm, plus
//   confirm.csv: per design the screening and the confirmed mean, sd and seed count, and
//   the ranks by each.
#include <string>
#include <vector>

#include "study/evaluator.hpp"
#include "study/fidelity_levels.hpp"

namespace study {

struct DesignSummary {
  std::vector<double> values;  // the design's parameter vector
  double mean = 0.0, sd = 0.0;  // over the finite objectives of its seeds (sd: n - 1)
  int finite = 0;               // seeds with a finite objective
  int seeds = 0;                // seeds evaluated
  int censored = 0;             // of the finite ones, runs that never reached the target
                                // (their objective is the fit's extrapolation past t_max)
};

// Every design of the evaluations (cache-only misses skipped), in order of first
// appearance, with the mean and spread of its finite objectives.
std::vector<DesignSummary> summarise_designs(const std::vector<Evaluation>& evaluations);

// The `count` designs with the lowest mean (designs without a finite objective never),
// lowest first; fewer when fewer have one.
std::vector<DesignSummary> best_designs(const std::vector<Evaluation>& evaluations, int count);

// Whether the screening study's designs can be confirmed at `fidelity`; returns the
// level. Throws InputError naming `fidelity_pointer` for an unknown level, the study's own
// level (its cache already holds those runs, seeds and all) or a level that makes the base
// scene invalid, and naming the parameter when the study varies a field the level sets
// (every design would become the same scene).
const FidelityLevel& check_confirmation(const Study& screening, const std::string& fidelity,
                                        const std::string& fidelity_pointer = "--fidelity");

// The confirmation study of `designs` (see above), after check_confirmation.
Study confirmation_study(const Study& screening, const std::vector<DesignSummary>& designs,
                         const std::string& fidelity, int replicates,
                         const std::string& fidelity_pointer = "--fidelity");

// Writes DIR/confirm.csv (atomically): one row per design, screening against confirmed.
std::string write_confirmation_table(const Study& screening, const std::vector<DesignSummary>& screened,
                                     const std::vector<DesignSummary>& confirmed,
                                     const std::string& fidelity, const std::string& dir);

}  // namespace study
