#include "study/farm_drivers.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>

#include "engine/errors.hpp"
#include "study/interrupt.hpp"
#include "study/point_cache.hpp"

namespace study {

namespace {

using nlohmann::json;

// JSON has no inf or NaN (a search that never evaluated keeps HUGE_VAL as its best).
// Finite doubles go as numbers: nlohmann writes the shortest text that reads back to the
// same double, so parameter values arrive bit for bit (the cache key checks it anyway).
json number(double v) {
  if (std::isfinite(v)) return v;
  return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
}

double number(const json& j) {
  if (j.is_number()) return j.get<double>();
  const std::string s = j.get<std::string>();
  return s == "inf" ? HUGE_VAL : s == "-inf" ? -HUGE_VAL : NAN;
}

// A worker's bad input (a point outside what the engine accepts) must reach the user as
// bad input (exit 2) naming the file and field, and a worker's stop time (--stop-after)
// as that (exit 4), so both travel in the payload rather than as the farm's generic
// failure. On the manager they are thrown by done(), which stops the farm: no further task
// is handed out, the ones in flight finish (and are cached).
std::string payload_or_user_error(const std::function<json()>& f) {
  try {
    return f().dump();
  } catch (const engine::InputError& e) {
    return json{{"input_error", {e.file(), e.json_path(), e.message()}}}.dump();
  } catch (const Interrupted& e) {
    return json{{"stop_time", e.what()}, {"interrupted", true}}.dump();
  } catch (const StopTimeReached& e) {
    return json{{"stop_time", e.what()}}.dump();
  }
}

json parse_payload(const std::string& payload) {
  json j = json::parse(payload);
  if (j.contains("input_error")) {
    const json& e = j.at("input_error");
    throw engine::InputError(e.at(0).get<std::string>(), e.at(1).get<std::string>(),
                             e.at(2).get<std::string>());
  }
  if (j.contains("stop_time")) {
    if (j.value("interrupted", false)) throw Interrupted(j.at("stop_time").get<std::string>());
    throw StopTimeReached(j.at("stop_time").get<std::string>());
  }
  return j;
}

// The manager's view of the cache: reads points, never simulates one. Made in the farm's
// done() (whose exceptions stop the farm cleanly), not before run(): a manager that threw
// before run() would leave its workers waiting for tasks.
void make_cache_reader(std::optional<Evaluator>& reader, const Study& s) {
  reader.emplace(s, [](const engine::Scene&) -> RunResult {
    throw std::logic_error("the manager's cache reader does not simulate");
  });
  reader->set_cache_only(true);
}

// The point a worker reported, as stored in the cache, with the worker's hit flag.
Evaluation read_back(Evaluator& reader, const PointRequest& p, const json& done, int worker) {
  Evaluation e = reader.evaluate(p);
  const std::string key = done.at("key").get<std::string>();
  if (e.cache_key != key) {
    throw std::logic_error("rank " + std::to_string(worker) + " evaluated cache key " + key +
                           " where rank 0 expected " + e.cache_key + " (the ranks disagree on a point)");
  }
  if (!e.evaluated) {
    throw std::runtime_error("rank " + std::to_string(worker) + " stored point " + key +
                             " in the cache, but rank 0 cannot read " + reader.study().cache_dir + "/" +
                             key + ".h5: every rank must see the same cache directory (a shared "
                             "file system), see the README");
  }
  e.cache_hit = done.at("hit").get<bool>();
  return e;
}

}  // namespace

std::vector<Evaluation> evaluate_points_on_farm(const Study& s, const std::vector<PointRequest>& points,
                                                Evaluator* worker, const PointReport& report,
                                                TaskFarm& farm) {
  if (farm.runs_tasks() && !worker) throw std::invalid_argument("evaluate_points_on_farm: no evaluator");
  const int n = static_cast<int>(points.size());
  std::vector<Evaluation> out;
  std::vector<char> arrived;
  int reported = 0;
  std::optional<Evaluator> reader;
  if (farm.is_manager()) {
    out.resize(points.size());
    arrived.assign(points.size(), 0);
  }
  farm.run(
      n,
      [&](int i) {
        return payload_or_user_error([&] {
          const Evaluation e = worker->evaluate(points[static_cast<std::size_t>(i)]);
          return json{{"key", e.cache_key}, {"hit", e.cache_hit}};
        });
      },
      [&](int i, int from, const std::string& payload) {
        if (!reader) make_cache_reader(reader, s);
        out[static_cast<std::size_t>(i)] = read_back(*reader, points[static_cast<std::size_t>(i)],
                                                     parse_payload(payload), from);
        arrived[static_cast<std::size_t>(i)] = 1;
        while (reported < n && arrived[static_cast<std::size_t>(reported)]) {
          if (report) report(reported, n, out[static_cast<std::size_t>(reported)]);
          ++reported;
        }
      });
  return out;
}

FarmOptimise run_optimise_on_farm(const Study& s, Evaluator* worker, const PointReport& worker_report,
                                  TaskFarm& farm,
                                  const std::function<void(const SearchResult&, int worker)>& on_search) {
  if (farm.runs_tasks() && !worker) throw std::invalid_argument("run_optimise_on_farm: no evaluator");
  check_search_setup(s);  // every rank, before the farm starts: bad input on all alike
  const std::vector<std::vector<double>> levels = optimise_levels(s);
  FarmOptimise out;
  std::vector<std::vector<Evaluation>> per_search;
  std::optional<Evaluator> reader;
  if (farm.is_manager()) {
    out.result.searches.resize(levels.size());
    per_search.resize(levels.size());
  }
  std::mutex report_mutex;  // the searches of one worker run on threads of their own
  int counter = 0;
  farm.run(
      static_cast<int>(levels.size()),
      [&](int li) {
        return payload_or_user_error([&] {
          json points = json::array();
          const SearchResult sr = run_search(s, *worker, li, [&](const Evaluation& e) {
            json values = json::array();
            for (double v : e.request.values) values.push_back(number(v));
            points.push_back({{"values", values}, {"seed", e.request.seed}, {"key", e.cache_key},
                              {"hit", e.cache_hit}});
            std::lock_guard<std::mutex> guard(report_mutex);
            if (worker_report) worker_report(counter, 0, e);
            ++counter;
          });
          json best = json::array();
          for (double v : sr.best_values) best.push_back(number(v));
          return json{{"best_values", best},
                      {"best_objective", number(sr.best_objective)},
                      {"best_censored", sr.best_censored},
                      {"evaluations", sr.evaluations},
                      {"stop_reason", sr.stop_reason},
                      {"points", points}};
        });
      },
      [&](int li, int from, const std::string& payload) {
        if (!reader) make_cache_reader(reader, s);
        const json j = parse_payload(payload);
        SearchResult sr;
        sr.level = levels[static_cast<std::size_t>(li)];
        for (const json& v : j.at("best_values")) sr.best_values.push_back(number(v));
        sr.best_objective = number(j.at("best_objective"));
        sr.best_censored = j.at("best_censored").get<int>();
        sr.evaluations = j.at("evaluations").get<int>();
        sr.stop_reason = j.at("stop_reason").get<std::string>();
        std::vector<Evaluation>& evals = per_search[static_cast<std::size_t>(li)];
        for (const json& p : j.at("points")) {
          PointRequest q;
          for (const json& v : p.at("values")) q.values.push_back(number(v));
          q.seed = p.at("seed").get<std::uint64_t>();
          q.search = li;
          evals.push_back(read_back(*reader, q, p, from));
        }
        out.result.searches[static_cast<std::size_t>(li)] = sr;
        if (on_search) on_search(sr, from);
      });
  if (farm.is_manager()) {
    for (auto& evals : per_search) {
      for (auto& e : evals) out.history.push_back(std::move(e));
    }
    out.result.best = best_search(out.result.searches);
  }
  return out;
}

std::string study_fingerprint(const Study& s) {
  json params = json::array();
  for (const Parameter& p : s.parameters) {
    json values = json::array();
    for (double v : p.values) values.push_back(number(v));
    params.push_back({p.name, p.pointer, p.integer, p.has_bounds, number(p.min), number(p.max), values});
  }
  json start = json::array(), step = json::array();
  for (double v : s.optimise.start) start.push_back(number(v));
  for (double v : s.optimise.initial_step) step.push_back(number(v));
  const json j = {{"name", s.name},
                  {"objective", s.objective},
                  {"backend", s.backend},
                  {"cache_dir", s.cache_dir},
                  {"base_scene", s.base_scene},
                  {"parameters", params},
                  {"replicates", s.replicates},
                  {"base_seed", s.base_seed},
                  {"driver", to_string(s.driver)},
                  {"optimise",
                   {s.optimise.algorithm, s.optimise.maxeval, step, number(s.optimise.ftol_abs),
                    number(s.optimise.xtol_abs), start}},
                  {"sample", {s.sample.method, s.sample.points, s.sample.seed}}};
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016" PRIx64, fnv1a_64(j.dump()));
  return hex;
}

}  // namespace study
