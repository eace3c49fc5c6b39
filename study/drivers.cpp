#include "study/drivers.hpp"

#include <algorithm>
#include <system_error>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <nlopt.hpp>
#include <omp.h>
#include <exception>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "engine/errors.hpp"
#include "study/sampling.hpp"

namespace study {

namespace {

std::vector<int> integer_indices(const Study& s) {
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(s.parameters.size()); ++i) {
    if (s.parameters[i].integer) out.push_back(i);
  }
  return out;
}

std::vector<int> continuous_indices(const Study& s) {
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(s.parameters.size()); ++i) {
    if (!s.parameters[i].integer) out.push_back(i);
  }
  return out;
}

// The values an integer (or swept) parameter takes: its list, or every integer in range.
std::vector<double> levels_of(const Parameter& p) {
  if (!p.values.empty()) return p.values;
  std::vector<double> out;
  for (double v = std::ceil(p.min); v <= p.max; v += 1.0) out.push_back(v);
  return out;
}

// Cartesian product of the given parameters' levels, first parameter slowest.
std::vector<std::vector<double>> product(const Study& s, const std::vector<int>& which) {
  std::vector<std::vector<double>> rows = {{}};
  for (int idx : which) {
    std::vector<std::vector<double>> next;
    for (const auto& row : rows) {
      for (double v : levels_of(s.parameters[idx])) {
        auto r = row;
        r.push_back(v);
        next.push_back(r);
      }
    }
    rows = std::move(next);
  }
  return rows;
}

std::vector<PointRequest> with_replicates(const Study& s, const std::vector<std::vector<double>>& xs) {
  std::vector<PointRequest> out;
  for (const auto& x : xs) {
    for (int r = 0; r < s.replicates; ++r) out.push_back({x, s.base_seed + static_cast<std::uint64_t>(r)});
  }
  return out;
}

}  // namespace

std::string describe(const Study& s, const std::vector<double>& values) {
  std::string out;
  char buf[64];
  for (std::size_t i = 0; i < values.size() && i < s.parameters.size(); ++i) {
    const Parameter& p = s.parameters[i];
    if (!p.labels.empty()) {
      out += (i ? " " : "") + p.name + "=" + value_text(p, values[i]);
      continue;
    }
    std::snprintf(buf, sizeof buf, p.integer ? "%s=%.0f" : "%s=%.4g", p.name.c_str(), values[i]);
    out += (i ? " " : "") + std::string(buf);
  }
  return out;
}

std::vector<PointRequest> sweep_points(const Study& s) {
  if (!s.sweep.points.empty()) {
    std::vector<PointRequest> out;
    for (std::size_t k = 0; k < s.sweep.points.size(); ++k)
      for (int r = 0; r < s.sweep.replicates[k]; ++r)
        out.push_back({s.sweep.points[k], s.base_seed + static_cast<std::uint64_t>(r)});
    return out;
  }
  std::vector<int> all(s.parameters.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  return with_replicates(s, product(s, all));
}

std::vector<PointRequest> sample_points(const Study& s) {
  const std::vector<int> ints = integer_indices(s), conts = continuous_indices(s);
  const std::vector<std::vector<double>> levels = product(s, ints);
  const auto design = stratified(s.sample.method, static_cast<int>(levels.size()), s.sample.points,
                                 static_cast<int>(conts.size()), s.sample.seed);
  std::vector<double> lo, hi;
  for (int c : conts) {
    lo.push_back(s.parameters[c].min);
    hi.push_back(s.parameters[c].max);
  }
  std::vector<std::vector<double>> xs;
  for (const StratifiedPoint& p : design) {
    std::vector<double> values(s.parameters.size());
    const std::vector<double> x = scale_to_bounds(p.x, lo, hi);
    for (std::size_t k = 0; k < conts.size(); ++k) values[conts[k]] = x[k];
    for (std::size_t k = 0; k < ints.size(); ++k) values[ints[k]] = levels[p.level][k];
    xs.push_back(values);
  }
  return with_replicates(s, xs);
}

std::vector<PointRequest> shard_of(const std::vector<PointRequest>& points, int shard, int count) {
  if (count < 1 || shard < 0 || shard >= count) throw std::invalid_argument("shard out of range");
  std::vector<PointRequest> out;
  for (std::size_t i = static_cast<std::size_t>(shard); i < points.size(); i += count) {
    out.push_back(points[i]);
  }
  return out;
}

// Runs task(i) for i in [0, n) on up to `concurrency` threads; done(i) is called in
// index order (under a lock) as soon as i and everything before it have finished.
// on_idle (optional) is called by each worker thread as it leaves, once no task is left
// for it.
static void parallel_in_order(std::size_t n, int concurrency, const std::function<void(std::size_t)>& task,
                       const std::function<void(std::size_t)>& done,
                       const std::function<void()>& on_idle = {}) {
  if (concurrency <= 1 || n <= 1) {
    for (std::size_t i = 0; i < n; ++i) {
      task(i);
      done(i);
    }
    return;
  }
  std::mutex m;
  std::vector<char> finished(n, 0);
  std::size_t next = 0, reported = 0;
  std::exception_ptr error;
  // OpenMP's thread count (--threads) is a per-thread setting that a new std::thread does
  // not inherit: hand the caller's on, or every concurrent point would take all the cores.
  const int omp_threads = omp_get_max_threads();
  auto worker = [&] {
    omp_set_num_threads(omp_threads);
    for (;;) {
      std::size_t i;
      {
        std::lock_guard<std::mutex> g(m);
        if (next >= n || error) {
          if (on_idle) on_idle();
          return;
        }
        i = next++;
      }
      try {
        task(i);
      } catch (...) {
        std::lock_guard<std::mutex> g(m);
        if (!error) error = std::current_exception();
        return;
      }
      std::lock_guard<std::mutex> g(m);
      finished[i] = 1;
      while (reported < n && finished[reported]) done(reported++);
    }
  };
  // No more threads than tasks (a worker without a task only leaves). A thread the system
  // refuses (std::system_error) ends the run as a task's error would: no new task starts,
  // the started ones finish, every thread is joined (a joinable std::thread destroyed
  // would terminate the process), and the error is reported.
  const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(concurrency), n);
  std::vector<std::thread> threads;
  threads.reserve(count);
  for (std::size_t t = 0; t < count; ++t) {
    try {
      threads.emplace_back(worker);
    } catch (const std::system_error& e) {
      std::lock_guard<std::mutex> g(m);
      if (!error) {
        error = std::make_exception_ptr(std::runtime_error(
            "could not start thread " + std::to_string(t + 1) + " of " + std::to_string(count) +
            " for the points evaluated at once (" + e.what() + "); a smaller --concurrent helps"));
      }
      break;
    }
  }
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
}

std::vector<Evaluation> evaluate_points(const std::vector<PointRequest>& points, Evaluator& ev,
                                        const PointReport& report, int concurrency) {
  std::vector<Evaluation> out(points.size());
  parallel_in_order(
      points.size(), concurrency, [&](std::size_t i) { out[i] = ev.evaluate(points[i]); },
      [&](std::size_t i) {
        if (report) report(static_cast<int>(i), static_cast<int>(points.size()), out[i]);
      });
  return out;
}

std::vector<std::vector<double>> optimise_levels(const Study& s) {
  return product(s, integer_indices(s));
}

namespace {
// Thrown by a search's objective in a cache-only replay at the first design not cached.
struct NextDesignNotCached {};

// One level's NLopt search as the study sets it up (every level alike: the integer
// parameters enter only through the objective).
struct SearchSetup {
  nlopt::opt opt;
  std::vector<double> lo, hi, x0;
};

SearchSetup search_setup(const Study& s) {
  const std::vector<int> conts = continuous_indices(s);
  if (conts.empty()) throw std::invalid_argument("optimise needs a continuous parameter");
  const auto algorithm = nlopt::opt(s.optimise.algorithm.c_str(), conts.size()).get_algorithm();
  SearchSetup su{nlopt::opt(algorithm, static_cast<unsigned>(conts.size())), {}, {}, {}};
  std::vector<double> step;
  for (std::size_t k = 0; k < conts.size(); ++k) {
    const Parameter& p = s.parameters[conts[k]];
    su.lo.push_back(p.min);
    su.hi.push_back(p.max);
    su.x0.push_back(s.optimise.start.empty() ? 0.5 * (p.min + p.max) : s.optimise.start[k]);
    step.push_back(s.optimise.initial_step.empty() ? 0.25 * (p.max - p.min)
                                                   : s.optimise.initial_step[k]);
  }
  su.opt.set_lower_bounds(su.lo);
  su.opt.set_upper_bounds(su.hi);
  su.opt.set_maxeval(s.optimise.maxeval);
  if (s.optimise.ftol_abs > 0.0) su.opt.set_ftol_abs(s.optimise.ftol_abs);
  if (s.optimise.xtol_abs > 0.0) su.opt.set_xtol_abs(s.optimise.xtol_abs);
  if (algorithm != nlopt::GN_DIRECT_L) su.opt.set_initial_step(step);
  return su;
}

}  // namespace

void check_search_setup(const Study& s) {
  if (s.driver != Driver::Optimise) return;
  SearchSetup su = search_setup(s);
  // Where a local algorithm's first steps from the start would leave the bounds, NLopt
  // does not refuse: it changes the search without a word, which the study file did not
  // ask for, so that is bad input here. What NLopt 2.7 does (its first points recorded
  // for each algorithm, session 35):
  //   LN_BOBYQA    x +- h both; a start nearer a bound than h moves to one step from it
  //                (Powell's rule), a start on a bound stays;
  //   LN_COBYLA    x + h, or x - h where x + h is past the upper bound; the step shrinks
  //                where both are past;
  //   LN_SBPLX,    x + h, cut at the upper bound where it is past, or x - h where the
  //   LN_NELDERMEAD start is within h/10 of the upper bound.
  const nlopt::algorithm algorithm = su.opt.get_algorithm();
  if (algorithm != nlopt::GN_DIRECT_L) {
    const std::vector<int> conts = continuous_indices(s);
    const std::vector<double> step = su.opt.get_initial_step_(su.x0);
    for (std::size_t k = 0; k < conts.size(); ++k) {
      const double x = su.x0[k], lo = su.lo[k], hi = su.hi[k], h = step[k];
      const double slack = 1e-12 * (hi - lo);  // a start and step that meet a bound exactly, rounded
      const bool up = x + h <= hi + slack, down = x - h >= lo - slack;
      const char* rule = nullptr;  // what the first steps need, where they do not have it
      const char* change = nullptr;
      if (algorithm == nlopt::LN_BOBYQA) {
        if ((up && down) || (x == lo && up) || (x == hi && down)) continue;
        rule = "start +- initial_step within the bounds, or the start on a bound and one step inside";
        change = "move the start";
      } else if (algorithm == nlopt::LN_COBYLA) {
        if (up || down) continue;
        rule = "start + initial_step or start - initial_step within the bounds";
        change = "shrink the step";
      } else {
        if (up || (hi - x <= 0.1 * h && down)) continue;
        rule = "start + initial_step within the bounds (or the start within a tenth of a step of the "
               "upper bound and start - initial_step within them)";
        change = "cut the step at the bound";
      }
      char text[600];
      std::snprintf(text, sizeof text,
                    "expected %s for %s ([%.6g, %.6g]); start %.6g with step %.6g reaches %.6g "
                    "(NLopt's %s would %s without a word)",
                    rule, s.parameters[conts[k]].name.c_str(), lo, hi, x, h, up ? x - h : x + h,
                    s.optimise.algorithm.c_str(), change);
      throw engine::InputError(s.file, s.optimise.start_given ? "/optimise/start" : "/optimise/initial_step",
                               text);
    }
  }
  // NLopt checks its arguments when a search starts, before or at its first point: an
  // objective that stops at once finds out without evaluating anything.
  su.opt.set_min_objective(
      [](const std::vector<double>&, std::vector<double>&, void*) -> double { throw nlopt::forced_stop(); },
      nullptr);
  double minf = 0.0;
  try {
    su.opt.optimize(su.x0, minf);
  } catch (const nlopt::forced_stop&) {
    // the setup was accepted
  } catch (const std::invalid_argument& e) {
    const std::string field = !s.optimise.initial_step.empty() ? "/optimise/initial_step"
                              : s.optimise.start_given         ? "/optimise/start"
                                                               : "/optimise/algorithm";
    throw engine::InputError(s.file, field,
                             "expected a search setup that NLopt's " + s.optimise.algorithm +
                                 " accepts; it refused it: " + e.what() +
                                 " (the start, the initial step and the continuous parameters' "
                                 "bounds must suit the algorithm)");
  } catch (const std::exception&) {
    // any other stop at once (a roundoff limit, ...) is the search's own, not bad input
  }
}

std::vector<double> search_point_values(const Study& s, const std::vector<double>& x,
                                        const std::vector<double>& level) {
  const std::vector<int> ints = integer_indices(s), conts = continuous_indices(s);
  if (x.size() != conts.size() || level.size() != ints.size()) {
    throw std::invalid_argument("search_point_values: a point or level of another study");
  }
  std::vector<double> values(s.parameters.size());
  for (std::size_t k = 0; k < conts.size(); ++k) {
    const Parameter& p = s.parameters[conts[k]];
    values[conts[k]] = std::clamp(x[k], p.min, p.max);
  }
  for (std::size_t k = 0; k < ints.size(); ++k) values[ints[k]] = level[k];
  return values;
}

SearchResult run_search(const Study& s, Evaluator& ev, int level_index,
                        const std::function<void(const Evaluation&)>& on_evaluation) {
  const std::vector<std::vector<double>> levels = optimise_levels(s);
  const std::vector<double>& level = levels.at(static_cast<std::size_t>(level_index));
  SearchResult sr;
  sr.level = level;
  sr.best_objective = HUGE_VAL;
  SearchSetup su = search_setup(s);
  nlopt::opt& opt = su.opt;
  std::vector<double>& x0 = su.x0;

  auto objective = [&](const std::vector<double>& x) {
    const std::vector<double> values = search_point_values(s, x, level);
    double sum = 0.0;
    int finite = 0, censored = 0;
    bool missing = false;
    for (int r = 0; r < s.replicates; ++r) {
      const Evaluation e =
          ev.evaluate({values, s.base_seed + static_cast<std::uint64_t>(r), level_index});
      if (on_evaluation) on_evaluation(e);
      missing = missing || !e.evaluated;
      if (std::isfinite(e.objective)) {
        // Only runs whose extrapolation entered the mean: a failed fit has no objective.
        if (e.result.status == RunStatus::Censored) ++censored;
        sum += e.objective;
        ++finite;
      }
    }
    // A cache-only replay (`tumbler report`, `confirm`'s reading of the screening) ends the
    // search at its first design not in the cache: that design is the one the search asks
    // for next, listed as not evaluated. Going on with a penalty in its place would list
    // designs the real search never asks for.
    if (missing) throw NextDesignNotCached{};
    const double f = finite == s.replicates ? sum / finite : kFailedObjective;
    ++sr.evaluations;
    if (f < sr.best_objective) {
      sr.best_objective = f;
      sr.best_values = values;
      sr.best_censored = censored;
    }
    return f;
  };
  // NLopt's C++ wrapper turns any exception of the objective into a generic "nlopt
  // failure" stop. Bad input (exit 2) and the stop time (exit 4) must reach the command as
  // themselves, so the objective keeps the exception, stops NLopt, and it is thrown again
  // once NLopt has returned.
  std::exception_ptr pending;
  bool replay_ended = false;
  std::function<double(const std::vector<double>&)> fn = [&](const std::vector<double>& x) {
    try {
      return objective(x);
    } catch (const NextDesignNotCached&) {
      replay_ended = true;
      throw nlopt::forced_stop();
    } catch (...) {
      pending = std::current_exception();
      throw nlopt::forced_stop();
    }
  };
  opt.set_min_objective(
      [](const std::vector<double>& x, std::vector<double>&, void* data) {
        return (*static_cast<std::function<double(const std::vector<double>&)>*>(data))(x);
      },
      &fn);
  double minf = 0.0;
  try {
    const nlopt::result r = opt.optimize(x0, minf);
    sr.stop_reason = nlopt_result_to_string(static_cast<nlopt_result>(r));
  } catch (const std::exception& e) {
    // roundoff_limited, forced stops, ...: the best point so far still stands.
    sr.stop_reason = std::string("stopped: ") + e.what();
  }
  if (pending) std::rethrow_exception(pending);
  if (replay_ended) sr.stop_reason = "replay: the next design is not in the cache yet";
  return sr;
}

int best_search(const std::vector<SearchResult>& searches) {
  int best = -1;
  for (std::size_t li = 0; li < searches.size(); ++li) {
    if (best < 0 || searches[li].best_objective < searches[best].best_objective) {
      best = static_cast<int>(li);
    }
  }
  return best;
}

OptimiseResult run_optimise(const Study& s, Evaluator& ev, const PointReport& report,
                            int concurrency) {
  if (continuous_indices(s).empty()) throw std::invalid_argument("optimise needs a continuous parameter");
  check_search_setup(s);  // bad input before any point of any search
  const std::size_t levels = optimise_levels(s).size();
  OptimiseResult out;
  out.searches.resize(levels);
  std::mutex report_mutex;
  int counter = 0;
  // The cores a finished search leaves are handed on: the CPU threads of the run
  // (--threads) times the searches at once (--concurrent) are the budget, and each search
  // still running starts its next point with the budget shared among those still
  // running (never fewer threads than the caller's, never more than the machine's cores
  // unless the caller's count already is). Without it, the last search of a study runs
  // alone on its share, the others' cores idle (session 16, docs/reproduction.md). The CPU
  // backend's results do not depend on its thread count
  // (EngineInvariants.ResultsIndependentOfThreadCount), so only the speed changes.
  const int caller_threads = omp_get_max_threads();
  const int workers = std::max(1, concurrency);
  const int budget = std::max(caller_threads, std::min(caller_threads * workers, omp_get_num_procs()));
  // parallel_in_order runs a single search on this thread (no worker to leave), more on
  // min(workers, levels) threads (no more threads than searches), each of which leaves
  // through on_idle.
  std::atomic<int> working{levels <= 1 ? 1 : std::min(workers, static_cast<int>(levels))};
  struct RestoreThreads {  // the single search ran here: give the caller its count back
    int n;
    ~RestoreThreads() { omp_set_num_threads(n); }
  } restore{caller_threads};
  // Before each point of a search, on the thread that runs it.
  auto share_threads = [&] {
    if (workers > 1) omp_set_num_threads(std::max(caller_threads, budget / std::max(1, working.load())));
  };
  auto on_evaluation = [&](const Evaluation& e) {
    {
      std::lock_guard<std::mutex> g(report_mutex);
      if (report) report(counter, 0, e);
      ++counter;
    }
    share_threads();  // for the search's next point
  };
  std::vector<std::vector<Evaluation>> per_search(levels);  // each written by its search's thread only
  parallel_in_order(
      levels, concurrency,
      [&](std::size_t li) {
        share_threads();
        out.searches[li] = run_search(s, ev, static_cast<int>(li), [&, li](const Evaluation& e) {
          per_search[li].push_back(e);
          on_evaluation(e);
        });
      },
      [](std::size_t) {}, [&] { --working; });
  out.best = best_search(out.searches);
  for (std::vector<Evaluation>& v : per_search) {
    for (Evaluation& e : v) out.evaluations.push_back(std::move(e));
  }
  return out;
}

}  // namespace study
