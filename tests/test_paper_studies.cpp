// The paper's study files (studies/paper/, issue 7): every table reads, and each campaign
// file (scripts/paper_campaign.py) holds exactly the points of its tables, as the same
// scenes: the cache keys of every table point and seed are the campaign's keys, so a
// campaign run leaves each table's own sweep nothing to simulate.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <iterator>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "study/drivers.hpp"
#include "study/evaluator.hpp"
#include "study/point_cache.hpp"
#include "study/study_file.hpp"
#include "csv_rows.hpp"
#include "temp_dir.hpp"

namespace {

const std::string kPaper = std::string(TUMBLER_SOURCE_DIR) + "/studies/paper/";

std::set<std::string> keys_of(const std::string& name) {
  const study::Study s = study::read_study_file(kPaper + name + ".json");
  std::set<std::string> keys;
  for (const study::PointRequest& p : study::sweep_points(s)) {
    keys.insert(study::cache_key(study::scene_for_point(s, p.values, p.seed)));
  }
  return keys;
}

void expect_campaign_is_union(const std::string& campaign, const std::vector<std::string>& tables) {
  SCOPED_TRACE(campaign);
  const std::set<std::string> have = keys_of(campaign);
  std::set<std::string> want;
  for (const std::string& t : tables) {
    const std::set<std::string> k = keys_of(t);
    EXPECT_FALSE(k.empty()) << t;
    for (const std::string& key : k) {
      EXPECT_TRUE(have.count(key)) << t << ": a point of the table is not in the campaign "
                                      "(run python3 scripts/paper_campaign.py)";
      want.insert(key);
    }
  }
  EXPECT_EQ(have, want) << "the campaign holds points of no table";
}

// Two optimise studies with the same search: algorithm, start, steps, tolerances and the
// bounds of L_b/L and W_b/R, so BOBYQA (deterministic given the objective values) asks for
// the same designs in both.
void expect_same_search(const study::Study& a, const study::Study& b) {
  EXPECT_EQ(a.optimise.algorithm, b.optimise.algorithm);
  EXPECT_EQ(a.optimise.initial_step, b.optimise.initial_step);
  EXPECT_EQ(a.optimise.start, b.optimise.start);
  EXPECT_EQ(a.optimise.xtol_abs, b.optimise.xtol_abs);
  EXPECT_EQ(a.optimise.ftol_abs, b.optimise.ftol_abs);
  ASSERT_EQ(a.parameters.size(), b.parameters.size());
  for (std::size_t i = 0; i < 2; ++i) {  // L_b/L and W_b/R
    EXPECT_EQ(a.parameters[i].pointer, b.parameters[i].pointer);
    EXPECT_EQ(a.parameters[i].min, b.parameters[i].min);
    EXPECT_EQ(a.parameters[i].max, b.parameters[i].max);
  }
}

// A half-scale CPU stand-in of a base-drum search is that search on the half-scale scene:
// the same counts, bounds, budget and search settings, the same fidelity and objective, so
// the two tables 7 differ only in the drum (and the backend it was run on).
void expect_half_scale_twin(const std::string& base_file, const std::string& half_file) {
  SCOPED_TRACE(half_file);
  const study::Study base = study::read_study_file(kPaper + base_file);
  const study::Study half = study::read_study_file(kPaper + half_file);
  EXPECT_EQ(half.driver, study::Driver::Optimise);
  EXPECT_EQ(half.fidelity, base.fidelity);
  EXPECT_EQ(half.objective, base.objective);
  EXPECT_EQ(half.base_seed, base.base_seed);
  EXPECT_EQ(half.replicates, base.replicates);
  EXPECT_EQ(study::optimise_levels(half), study::optimise_levels(base));
  EXPECT_EQ(half.optimise.maxeval, base.optimise.maxeval);
  EXPECT_EQ(half.backend, "cpu");  // the CPU stand-in, run where no GPU is
  expect_same_search(half, base);
  const engine::Scene scene = study::scene_for_point(half, {0.75, 5.0 / 6.0, 6.0}, half.base_seed);
  EXPECT_DOUBLE_EQ(scene.drum.radius, 0.025);
  EXPECT_DOUBLE_EQ(scene.drum.length, 0.05);
  EXPECT_EQ(scene.baffles.count, 6);
}

std::set<std::string> common(const std::set<std::string>& a, const std::set<std::string>& b) {
  std::set<std::string> out;
  std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::inserter(out, out.end()));
  return out;
}

}  // namespace

TEST(PaperStudies, CampaignsHoldExactlyTheirTablesPoints) {
  expect_campaign_is_union("campaign_baffles",
                           {"arrangements", "baffle_length", "baffle_width", "baffle_count"});
  expect_campaign_is_union("campaign_systems", {"fill", "speed", "diameter", "drum_size"});
}

// Tables 5-6 in one-seed parts (scripts/paper_campaign.py): together the two parts are
// exactly the first seed of every point of campaign_systems, each point in one part only,
// so running them and then the 3-seed campaign simulates every run once.
TEST(PaperStudies, OneSeedSystemsPartsAreTheCampaignsFirstSeed) {
  const study::Study campaign = study::read_study_file(kPaper + "campaign_systems.json");
  std::set<std::string> first_seed;
  for (const study::PointRequest& p : study::sweep_points(campaign)) {
    if (p.seed == campaign.base_seed)
      first_seed.insert(study::cache_key(study::scene_for_point(campaign, p.values, p.seed)));
  }
  ASSERT_EQ(first_seed.size(), campaign.sweep.points.size());
  const std::set<std::string> large = keys_of("campaign_systems_seed1_large");
  const std::set<std::string> small = keys_of("campaign_systems_seed1_small");
  EXPECT_FALSE(large.empty());
  EXPECT_TRUE(common(large, small).empty());
  std::set<std::string> both = large;
  both.insert(small.begin(), small.end());
  EXPECT_EQ(both, first_seed);
}

TEST(PaperStudies, OptimumReadsWithItsSevenBaffleCounts) {
  const study::Study s = study::read_study_file(kPaper + "optimum.json");
  EXPECT_EQ(s.driver, study::Driver::Optimise);
  EXPECT_EQ(study::optimise_levels(s).size(), 7u);
}

// The first pass is the full search restricted to three counts and fewer evaluations:
// the same scene and continuous parameters, so the points it evaluates are points of the
// full search's design space with the same cache keys.
TEST(PaperStudies, OptimumFirstPassIsTheFullSearchOnThreeCounts) {
  const study::Study full = study::read_study_file(kPaper + "optimum.json");
  const study::Study first = study::read_study_file(kPaper + "optimum_first_pass.json");
  EXPECT_EQ(first.driver, study::Driver::Optimise);
  EXPECT_EQ(study::optimise_levels(first).size(), 3u);
  EXPECT_LT(first.optimise.maxeval, full.optimise.maxeval);
  // The same search settings, so the first pass asks for the points the full search asks
  // for first.
  expect_same_search(first, full);
  const std::vector<double> x = {0.5, 5.0 / 6.0, 3.0};
  EXPECT_EQ(study::cache_key(study::scene_for_point(first, x, first.base_seed)),
            study::cache_key(study::scene_for_point(full, x, full.base_seed)));
}

// Both searches start from the base case (issue 7: "from the base case"): L_b/L = 0.75,
// W_b/R = 5/6. The first design NLopt evaluates per count must then be table 4's point of
// that count at seed 1, the same cache entry, so a search spends no run on it when table 4
// is cached. (BOBYQA moves a start closer to a bound than its initial step inwards, so this
// checks the evaluated scene, not the file's start.) A stub stands in for the engine.
// The half-scale searches (optimum_first_pass_half_scale_cpu.json and the full
// optimum_half_scale_cpu.json, CPU stand-ins like the half-scale tables 1-6) must likewise
// start at their own drum's table 4, and that table's seed-1 runs are in the committed
// half-scale cache.
TEST(PaperStudies, OptimumSearchesFirstEvaluateTableFourPoints) {
  const std::vector<std::pair<std::string, std::string>> searches = {
      {"optimum.json", "baffle_count.json"},
      {"optimum_first_pass.json", "baffle_count.json"},
      {"optimum_first_pass_half_scale_cpu.json", "baffle_count_half_scale_cpu.json"},
      {"optimum_half_scale_cpu.json", "baffle_count_half_scale_cpu.json"}};
  for (const auto& [file, table_file] : searches) {
    SCOPED_TRACE(file);
    const study::Study table4 = study::read_study_file(kPaper + table_file);
    TempDir tmp;
    study::Study opt = study::read_study_file(kPaper + file);
    opt.cache_dir = (tmp.path / "cache").string();
    opt.optimise.maxeval = 1;
    std::vector<std::string> first;
    study::Evaluator ev(opt, [&](const engine::Scene& scene) {
      first.push_back(study::cache_key(scene));
      study::RunResult r;
      r.status = study::RunStatus::Ok;
      r.particle_count = scene.particles.count;
      r.mixing.fit_ok = r.mixing.reached = true;
      r.mixing.t_fit = r.mixing.t_raw = 1.0;
      r.mixing95 = r.mixing;
      r.curve.time = {0.0, 1.0};
      r.curve.index = r.curve.axial_index = {0.0, 0.9};
      return r;
    });
    ev.set_quiet(true);
    study::run_optimise(opt, ev, {});
    const std::vector<std::vector<double>> levels = study::optimise_levels(opt);
    ASSERT_EQ(first.size(), levels.size());
    for (std::size_t k = 0; k < levels.size(); ++k) {
      EXPECT_EQ(first[k], study::cache_key(study::scene_for_point(table4, levels[k], table4.base_seed)))
          << "N_b = " << levels[k][0];
    }
  }
  const std::string half_cache = std::string(TUMBLER_SOURCE_DIR) + "/results/paper/half_scale_cpu/cache/";
  const study::Study half4 = study::read_study_file(kPaper + "baffle_count_half_scale_cpu.json");
  for (const double nb : {2.0, 3.0, 4.0, 6.0, 8.0}) {  // table 4's counts
    const std::string key = study::cache_key(study::scene_for_point(half4, {nb}, half4.base_seed));
    EXPECT_TRUE(std::filesystem::exists(half_cache + key + ".h5")) << "N_b = " << nb;
  }
}

TEST(PaperStudies, HalfScaleFirstPassIsTheFirstPassOnTheHalfScaleDrum) {
  expect_half_scale_twin("optimum_first_pass.json", "optimum_first_pass_half_scale_cpu.json");
}

// The half-scale full search (N_b = 2..8, 20 evaluations) is optimum.json on the half-scale
// drum, and a design of a count both searches have is the same scene (cache entry) in the
// half-scale first pass, so the full search finds the first pass's runs in the cache.
TEST(PaperStudies, HalfScaleFullSearchIsTheFullSearchOnTheHalfScaleDrum) {
  expect_half_scale_twin("optimum.json", "optimum_half_scale_cpu.json");
  const study::Study full = study::read_study_file(kPaper + "optimum_half_scale_cpu.json");
  const study::Study first = study::read_study_file(kPaper + "optimum_first_pass_half_scale_cpu.json");
  for (const double nb : {3.0, 4.0, 6.0}) {
    const std::vector<double> x = {0.6514, 0.9325, nb};
    EXPECT_EQ(study::cache_key(study::scene_for_point(full, x, full.base_seed)),
              study::cache_key(study::scene_for_point(first, x, first.base_seed)))
        << "N_b = " << nb;
  }
}

// A sweep of a search's best designs with more seeds (optimum_first_pass_best.json,
// optimum_best.json, the values copied from the search's evaluations): the same level,
// objective and base seed as the search, and each design's seed-1 point the scene the
// search evaluated, so the sweep runs seeds 2-3 only. The committed cache
// (results/paper/cache, the search's runs) must hold each seed-1 scene: a value rounded on
// the way (0.57066 for 0.5706579724568086) would miss its entry and simulate seed 1 again.
// Returns N_b -> the seed-1 cache key; *points is the sweep's point count.
namespace {

std::map<int, std::string> best_designs_seed1_keys(const std::string& search_file, const std::string& best_file,
                                                   std::size_t* points, const std::string& cache = "results/paper/cache") {
  const study::Study search = study::read_study_file(kPaper + search_file);
  const study::Study best = study::read_study_file(kPaper + best_file);
  EXPECT_EQ(best.driver, study::Driver::Sweep);
  EXPECT_EQ(best.fidelity, search.fidelity);
  EXPECT_EQ(best.objective, search.objective);
  EXPECT_EQ(best.base_seed, search.base_seed);
  const std::vector<study::PointRequest> requests = study::sweep_points(best);
  *points = requests.size();
  std::map<int, std::string> keys;
  for (const study::PointRequest& p : requests) {
    if (p.values.size() != 3u) {
      ADD_FAILURE() << best_file << ": a point without its three values";
      continue;
    }
    const int n = static_cast<int>(p.values[2]);
    if (p.seed != best.base_seed) {
      keys.emplace(n, "");  // the count is there; its key comes with seed 1
      continue;
    }
    const std::string key = study::cache_key(study::scene_for_point(best, p.values, p.seed));
    EXPECT_EQ(key, study::cache_key(study::scene_for_point(search, p.values, search.base_seed)));
    EXPECT_TRUE(std::filesystem::exists(std::string(TUMBLER_SOURCE_DIR) + "/" + cache + "/" + key + ".h5"))
        << "N_b = " << n << ": seed 1 (" << key << ") is not in the committed cache";
    keys[n] = key;
  }
  return keys;
}

// Each count's lowest objective in a search's report (evaluations.csv under the source
// tree), read apart from the study files: N_b -> (objective, cache key).
std::map<int, std::pair<double, std::string>> lowest_per_count(const std::string& report) {
  std::map<int, std::pair<double, std::string>> lowest;
  for (const auto& row : tumbler_test::read_csv_rows(std::string(TUMBLER_SOURCE_DIR) + "/" + report)) {
    if (row.at("objective").empty()) continue;  // no objective: never the best
    const int n = static_cast<int>(std::stod(row.at("N_b")));
    const double objective = std::stod(row.at("objective"));
    auto it = lowest.find(n);
    if (it == lowest.end() || objective < it->second.first) lowest[n] = {objective, row.at("cache_key")};
  }
  return lowest;
}

// A best-designs sweep holds each count's best design of its search, 3 seeds each: a
// design copied wrongly, rounded or taken from a stale report would differ from the
// report's lowest.
void expect_best_designs_of_search(const std::string& search_file, const std::string& best_file,
                                   const std::string& report, const std::string& cache) {
  const std::map<int, std::pair<double, std::string>> lowest = lowest_per_count(report);
  ASSERT_EQ(lowest.size(), 7u) << report;
  std::size_t points = 0;
  const std::map<int, std::string> keys = best_designs_seed1_keys(search_file, best_file, &points, cache);
  EXPECT_EQ(points, 21u);  // 7 designs x 3 seeds
  ASSERT_EQ(keys.size(), lowest.size());
  for (const auto& [n, key] : keys) {
    ASSERT_TRUE(lowest.count(n)) << "N_b = " << n;
    EXPECT_EQ(key, lowest.at(n).second) << best_file << ", N_b = " << n << ": not the search's best design";
  }
}

}  // namespace

TEST(PaperStudies, FirstPassBestDesignsAreTheSearchsScenes) {
  std::size_t points = 0;
  const std::map<int, std::string> keys =
      best_designs_seed1_keys("optimum_first_pass.json", "optimum_first_pass_best.json", &points);
  EXPECT_EQ(points, 9u);  // 3 designs x 3 seeds
  std::set<int> counts;
  for (const auto& [n, key] : keys) counts.insert(n);
  EXPECT_EQ(counts, (std::set<int>{3, 4, 6}));
}

// The full search's best design per count (docs/reproduction.md, table 7).
TEST(PaperStudies, FullSearchBestDesignsAreTheSearchsBestScenes) {
  expect_best_designs_of_search("optimum.json", "optimum_best.json", "results/paper/optimum/evaluations.csv",
                                "results/paper/cache");
}

// The same on the half-scale drum (its CPU search and its own cache).
TEST(PaperStudies, HalfScaleBestDesignsAreTheSearchsBestScenes) {
  expect_best_designs_of_search("optimum_half_scale_cpu.json", "optimum_best_half_scale_cpu.json",
                                "results/paper/half_scale_cpu/optimum/evaluations.csv",
                                "results/paper/half_scale_cpu/cache");
}

// The half-scale CPU stand-in (docs/reproduction.md): four tables on one drum. Each table
// varies one thing from the same alternate base point (N_b = 4, L_b/L = 0.75, W_b/R = 5/6),
// so each pair of tables shares exactly that point's 3 seeds and nothing else; a table
// whose values missed the base (a rounded 5/6, say) would simulate it again, and one that
// drifted from its scene would share nothing.
TEST(PaperStudies, HalfScaleTablesShareOnlyTheirBasePoint) {
  const std::vector<std::string> tables = {
      "arrangements_half_scale_cpu", "baffle_length_half_scale_cpu",
      "baffle_width_half_scale_cpu", "baffle_count_half_scale_cpu"};
  std::vector<std::set<std::string>> keys;
  for (const std::string& t : tables) keys.push_back(keys_of(t));
  EXPECT_EQ(keys[0].size(), 3u * 3u);
  EXPECT_EQ(keys[1].size(), 6u * 3u);
  EXPECT_EQ(keys[2].size(), 5u * 3u);
  EXPECT_EQ(keys[3].size(), 5u * 3u);
  const std::set<std::string> base = common(keys[0], keys[3]);
  EXPECT_EQ(base.size(), 3u);
  for (std::size_t i = 0; i < tables.size(); ++i) {
    for (std::size_t j = i + 1; j < tables.size(); ++j) {
      EXPECT_EQ(common(keys[i], keys[j]), base) << tables[i] << " and " << tables[j];
    }
  }
  // The scene is the base case halved: the same aspect L/R = 2, R = 25 mm.
  const study::Study s = study::read_study_file(kPaper + "baffle_count_half_scale_cpu.json");
  const engine::Scene scene = study::scene_for_point(s, {4.0}, 1);
  EXPECT_DOUBLE_EQ(scene.drum.radius, 0.025);
  EXPECT_DOUBLE_EQ(scene.drum.length / scene.drum.radius, 2.0);
  EXPECT_EQ(scene.baffles.count, 4);
}

// Table 5 on the same drum: fill, speed and diameter, each none against alternate. Each
// holds the base scene's two arrangements (fill 0.4, 30 rpm, d = 3 mm), the very points of
// table 1's none and alternate rows (for as many seeds as the table has: the diameter
// table's 2 mm runs took 7x a base point, so it may hold fewer), so any two of these
// tables share only those keys, and with the baffle tables only the alternate base point.
TEST(PaperStudies, HalfScaleSystemsTablesShareOnlyTheBaseArrangements) {
  const std::set<std::string> arrangements = keys_of("arrangements_half_scale_cpu");
  const std::set<std::string> count = keys_of("baffle_count_half_scale_cpu");
  const std::set<std::string> base_alternate = common(arrangements, count);
  ASSERT_EQ(base_alternate.size(), 3u);
  const std::vector<std::pair<std::string, std::size_t>> tables = {
      {"fill_half_scale_cpu", 4}, {"speed_half_scale_cpu", 4}, {"diameter_half_scale_cpu", 3}};
  std::vector<std::set<std::string>> keys;
  std::vector<std::size_t> seeds_of;
  for (const auto& [name, values] : tables) {
    SCOPED_TRACE(name);
    const int replicates = study::read_study_file(kPaper + name + ".json").replicates;
    ASSERT_GE(replicates, 1);
    ASSERT_LE(replicates, 3);
    const auto seeds = static_cast<std::size_t>(replicates);
    seeds_of.push_back(seeds);
    keys.push_back(keys_of(name));
    EXPECT_EQ(keys.back().size(), values * 2u * seeds);
    EXPECT_EQ(common(keys.back(), arrangements).size(), 2u * seeds)
        << "none and alternate of the base scene";
    const std::set<std::string> alternate = common(keys.back(), count);
    EXPECT_EQ(alternate.size(), seeds);
    EXPECT_EQ(common(alternate, base_alternate), alternate);
  }
  for (std::size_t i = 0; i < keys.size(); ++i) {
    for (std::size_t j = i + 1; j < keys.size(); ++j) {
      const std::set<std::string> shared = common(keys[i], keys[j]);
      EXPECT_EQ(common(shared, arrangements), shared)
          << tables[i].first << " and " << tables[j].first;
      // Both base arrangements for every seed the two tables have in common (seeds from 1).
      EXPECT_EQ(shared.size(), 2u * std::min(seeds_of[i], seeds_of[j]))
          << tables[i].first << " and " << tables[j].first;
    }
  }
}

// Table 6 on the same drum family: R = 25 mm (the base scene itself, so its two points are
// table 1's none and alternate of the same seeds, cache hits) and R = 37.5 mm at the same L/R = 2,
// whose count follows SPEC 3's N = f pi R^2 L phi / (pi d^3 / 6), 1.5^3 times the base's.
TEST(PaperStudies, HalfScaleDrumSizeTableScalesTheBaseDrum) {
  const std::set<std::string> arrangements = keys_of("arrangements_half_scale_cpu");
  const std::set<std::string> sizes = keys_of("drum_size_half_scale_cpu");
  const study::Study s = study::read_study_file(kPaper + "drum_size_half_scale_cpu.json");
  ASSERT_GE(s.replicates, 1);
  ASSERT_LE(s.replicates, 3);  // table 1 has seeds 1-3
  const auto seeds = static_cast<std::size_t>(s.replicates);
  EXPECT_EQ(sizes.size(), 4u * seeds);
  EXPECT_EQ(common(sizes, arrangements).size(), 2u * seeds) << "the R = 25 mm points are the base's";
  std::set<double> radii;
  for (const study::PointRequest& p : study::sweep_points(s)) {
    const engine::Scene scene = study::scene_for_point(s, p.values, p.seed);
    const double radius = scene.drum.radius;
    radii.insert(radius);
    EXPECT_DOUBLE_EQ(scene.drum.length, 2.0 * radius);
    const double d = scene.particles.diameter;
    const double n = scene.particles.fill * radius * radius * 2.0 * radius *
                     scene.particles.packing_fraction / (d * d * d / 6.0);
    EXPECT_NEAR(static_cast<double>(scene.particles.count), n, 1.0) << "R = " << radius;
    for (const engine::Plate& plate : scene.baffles.plates) {
      EXPECT_NEAR(plate.r_outer - plate.r_inner, radius * 5.0 / 6.0, 1e-12) << "W_b/R = 5/6";
    }
  }
  EXPECT_EQ(radii, (std::set<double>{0.025, 0.0375}));
}
