// The report's axial columns (study/report.hpp): the last three columns hold D_A, D_B and
// the convective share; a point cached before the axial diagnostics existed (and a point
// not evaluated) shows empty cells there rather than zeros or "nan".
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "csv_rows.hpp"
#include "study/report.hpp"
#include "temp_dir.hpp"

namespace {

namespace fs = std::filesystem;

using tumbler_test::csv_fields;

}  // namespace

TEST(Report, AxialColumnsComeLastAndAreEmptyForOldRecords) {
  const fs::path dir = fs::temp_directory_path() /
                       ("tumbler_report_test_" + std::to_string(::getpid()) + "_" +
                        std::to_string(std::random_device{}()));
  study::Study s;
  s.name = "report_test";
  std::vector<study::Evaluation> ev(3);
  for (auto& e : ev) e.evaluated = true;
  // 0: a result with the diagnostics; 1: one read from a version-1 record; 2: not evaluated.
  ev[0].result.axial.present = true;
  ev[0].result.axial.dispersion[0].D = 1.5e-5;
  ev[0].result.axial.dispersion[1].D = 2.5e-5;
  ev[0].result.axial.convective_share = 0.75;
  ev[1].result.axial.present = false;
  ev[0].result.timings.settle_at_rest = 1;
  ev[1].result.timings.settle_at_rest = 0;
  ev[2].evaluated = false;
  study::write_report(s, ev, {-1, -1, -1}, dir.string());

  std::ifstream csv(dir / "evaluations.csv");
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  const auto header = csv_fields(line);
  ASSERT_GE(header.size(), 3u);
  const std::size_t n = header.size();
  EXPECT_EQ(header[n - 3], "D_A_m2_per_s");
  EXPECT_EQ(header[n - 2], "D_B_m2_per_s");
  EXPECT_EQ(header[n - 1], "convective_share");
  std::vector<std::vector<std::string>> rows;
  while (std::getline(csv, line)) rows.push_back(csv_fields(line));
  ASSERT_EQ(rows.size(), 3u);
  for (const auto& r : rows) ASSERT_EQ(r.size(), n);
  EXPECT_EQ(std::stod(rows[0][n - 3]), 1.5e-5);
  EXPECT_EQ(std::stod(rows[0][n - 2]), 2.5e-5);
  EXPECT_EQ(std::stod(rows[0][n - 1]), 0.75);
  for (int r : {1, 2})
    for (std::size_t c = n - 3; c < n; ++c) EXPECT_EQ(rows[r][c], "") << "row " << r << " " << header[c];
  // How settling ended, just before them: 1, 0, or empty where not known.
  EXPECT_EQ(header[n - 4], "settled_at_rest");
  EXPECT_EQ(rows[0][n - 4], "1");
  EXPECT_EQ(rows[1][n - 4], "0");
  EXPECT_EQ(rows[2][n - 4], "");
  std::error_code ec;
  fs::remove_all(dir, ec);
}

// The same evaluations give the same evaluations.h5, byte for byte, whenever the report is
// written: HDF5 stores no object times in it (it did, so every regeneration of a tracked
// report changed its file). Two reports 1.1 s apart, past the times' 1 s resolution.
TEST(Report, TheSameEvaluationsGiveTheSameBytes) {
  const TempDir tmp;
  const fs::path& dir = tmp.path;
  study::Study s;
  s.name = "report_bytes";
  std::vector<study::Evaluation> ev(2);
  for (auto& e : ev) e.evaluated = true;
  ev[0].result.axial.present = true;
  ev[0].result.axial.convective_share = 0.5;
  auto bytes = [](const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  };
  study::write_report(s, ev, {-1, -1}, (dir / "a").string());
  usleep(1100000);
  study::write_report(s, ev, {-1, -1}, (dir / "b").string());
  const std::string a = bytes(dir / "a" / "evaluations.h5"), b = bytes(dir / "b" / "evaluations.h5");
  ASSERT_FALSE(a.empty());
  EXPECT_TRUE(a == b);
}
