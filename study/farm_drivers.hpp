#pragma once
// The study drivers on a TaskFarm (an MPI job: study/mpi_task_farm.hpp). The seam: the
// serial drivers list the work (sweep_points / sample_points, optimise_levels), the farm
// hands out indices into that list, workers evaluate through the same Evaluator and cache
// as a serial run, and the manager puts the results back in list order, so its table is
// the serial run's table.
//
// Results travel through the point cache, not through the farm: a worker stores each
// point in the cache (as every evaluation does) and sends back only its cache key and
// whether it was a hit; the manager reads the point from the cache with a cache-only
// Evaluator. So the cache directory must be one directory that every rank sees (a shared
// file system on a cluster; the manager says so if it cannot read a point back), and the
// manager's table comes from exactly the files a rerun or `tumbler report` would read.
#include <functional>
#include <string>
#include <vector>

#include "study/drivers.hpp"
#include "study/task_farm.hpp"

namespace study {

// Sweep / sample: one task per point. The manager returns the evaluations in request
// order, each with the worker's cache_hit, and calls report (on the manager) in request
// order as each leading point arrives, like evaluate_points. worker: the Evaluator the
// tasks use, needed where farm.runs_tasks() (may be null elsewhere). Returns {} where the
// farm is not the manager.
std::vector<Evaluation> evaluate_points_on_farm(const Study& s, const std::vector<PointRequest>& points,
                                                Evaluator* worker, const PointReport& report,
                                                TaskFarm& farm);

struct FarmOptimise {
  OptimiseResult result;
  // Every evaluation, the searches one after the other in level order: the history of a
  // serial run with --concurrent 1.
  std::vector<Evaluation> history;
};

// Optimise: one task per level (each search is sequential; different levels run on
// different workers at once). worker_report is called where the tasks run, after each
// evaluation (one call at a time per process); on_search on the manager as each search
// ends, with the rank that ran it. The manager returns the result; elsewhere {}.
FarmOptimise run_optimise_on_farm(const Study& s, Evaluator* worker, const PointReport& worker_report,
                                  TaskFarm& farm,
                                  const std::function<void(const SearchResult&, int worker)>& on_search = {});

// 16 hex digits identifying everything a study's ranks must agree on (the resolved study
// file: base scene, parameters, driver settings, objective, backend, cache directory):
// each rank reads the study itself, so rank 0 compares these before handing out work.
std::string study_fingerprint(const Study& s);

}  // namespace study
