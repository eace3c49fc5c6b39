// The paper's study files (studies/paper/, issue 7): every table reads, and each campaign
// file (scripts/paper_campaign.py) holds exactly the points of its tables, as the same
// scenes: the cache keys of every table point and seed are the campaign's keys, so a
// campaign run leaves each table's own sweep nothing to simulate.
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "study/drivers.hpp"
#include "study/point_cache.hpp"
#include "study/study_file.hpp"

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

}  // namespace

TEST(PaperStudies, CampaignsHoldExactlyTheirTablesPoints) {
  expect_campaign_is_union("campaign_baffles",
                           {"arrangements", "baffle_length", "baffle_width", "baffle_count"});
  expect_campaign_is_union("campaign_systems", {"fill", "speed", "diameter", "drum_size"});
}

TEST(PaperStudies, OptimumReadsWithItsSevenBaffleCounts) {
  const study::Study s = study::read_study_file(kPaper + "optimum.json");
  EXPECT_EQ(s.driver, study::Driver::Optimise);
  EXPECT_EQ(study::optimise_levels(s).size(), 7u);
}
