#pragma once
// The three study drivers (SPEC §7). Each hands its design points to the Evaluator, so
// every point of every study lands in the same cache and is reused.
//  - sweep: the full-factorial table over every parameter's values, x replicates.
//  - sample: a Latin hypercube or scrambled Sobol design over the continuous parameters,
//    stratified by the integer ones (N_b), x replicates.
//  - optimise: NLopt over the continuous parameters (L_b/L, W_b/R, ...) for each level of
//    the integer ones (N_b): an outer loop of independent searches.
#include <functional>
#include <string>
#include <vector>

#include "study/evaluator.hpp"

namespace study {

// Called after every evaluation: (index, total or 0 if open-ended, evaluation).
using PointReport = std::function<void(int, int, const Evaluation&)>;

std::vector<PointRequest> sweep_points(const Study& s);
std::vector<PointRequest> sample_points(const Study& s);

// A job-array shard: the points with index % count == index_of_shard, in order. The
// interleaving balances the shards when cost varies smoothly along the list.
std::vector<PointRequest> shard_of(const std::vector<PointRequest>& points, int shard, int count);

// Evaluates the points, up to `concurrency` at once (each a separate simulation; on the
// CUDA backend they share the GPU through their own streams). Returned in request order;
// `report` is called in request order too, as each leading point completes.
std::vector<Evaluation> evaluate_points(const std::vector<PointRequest>& points, Evaluator& ev,
                                        const PointReport& report, int concurrency = 1);

struct SearchResult {
  std::vector<double> level;  // values of the integer parameters of this search
  std::vector<double> best_values;  // full parameter vector of the best point
  double best_objective = 0.0;      // mean over replicates
  // Replicates of the best point that were censored (never reached the target by t_max,
  // so their objective is the fit's extrapolation): the printed optimum says so.
  int best_censored = 0;
  int evaluations = 0;              // design points (each with all its replicates)
  std::string stop_reason;          // NLopt's result code, or the exception it raised
};

struct OptimiseResult {
  std::vector<SearchResult> searches;  // one per level of the integer parameters
  int best = -1;                       // index of the overall best search
  // Every evaluation, in the order of a serial run whatever the concurrency: the searches
  // in level order, each search's points in its own (sequential) order. Concurrent
  // searches finish their points interleaved; the table must not depend on that.
  std::vector<Evaluation> evaluations;
};

// A failed point (unstable, failed, no objective) counts as this to NLopt, so the search
// moves away from it; it is recorded in the cache with its real status.
inline constexpr double kFailedObjective = 1e6;

// The levels of the integer parameters (first parameter slowest), one search each, in the
// order of OptimiseResult::searches. A study without integer parameters has one level, {}.
std::vector<std::vector<double>> optimise_levels(const Study& s);

// The parameter values (study order) at NLopt's point x of a search at `level`: the
// continuous parameters from x, in their order, each clamped into [min, max] (NLopt may
// step a rounding error outside its bounds; the scene must never see such a value), the
// integer ones from the level.
std::vector<double> search_point_values(const Study& s, const std::vector<double>& x,
                                        const std::vector<double>& level);

// The search of one level (an index into optimise_levels): NLopt over the continuous
// parameters, each point with all its replicates through ev (request.search = the level
// index). Sequential: NLopt's next point depends on the last. on_evaluation is called
// after every evaluation, on this thread. The unit of work of run_optimise, and what one
// MPI worker runs (study/farm_drivers.hpp).
SearchResult run_search(const Study& s, Evaluator& ev, int level_index,
                        const std::function<void(const Evaluation&)>& on_evaluation = {});

// For an optimise study: that NLopt accepts its search setup (algorithm, start, initial
// step, bounds), without evaluating anything; throws engine::InputError naming the study
// file and the field otherwise (BOBYQA refuses a start and step whose trust region leaves
// the bounds). run_optimise and the farm's optimise call it before any search starts.
void check_search_setup(const Study& s);

// The index of the search with the lowest best_objective (the first of equals), -1 if none.
int best_search(const std::vector<SearchResult>& searches);

// The searches of the levels run `concurrency` at a time (each search is sequential:
// NLopt's next point depends on the last); report is then called from several threads,
// one call at a time.
OptimiseResult run_optimise(const Study& s, Evaluator& ev, const PointReport& report,
                            int concurrency = 1);

// The parameter values of a point as "name=value" pairs, for progress lines.
std::string describe(const Study& s, const std::vector<double>& values);

}  // namespace study
