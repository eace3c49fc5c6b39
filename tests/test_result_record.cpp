// Result files (study/result_record.hpp): exact round trip, and every way a file can be
// untrustworthy ends in CorruptResult naming the file.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "study/hdf5_file.hpp"
#include "study/result_record.hpp"
#include "temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
using study::CorruptResult;
using study::RunResult;
using study::RunStatus;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

objectives::MixingTime mixing(double target, double base) {
  objectives::MixingTime m;
  m.target = target;
  m.t_raw = base + 0.125;
  m.reached = true;
  m.t_fit = base + 0.25;
  m.k = 1.0 / 3.0;
  m.m0 = 0.0123;
  m.t0 = 0.05;
  m.fit_rms = 1e-3;
  m.fit_ok = true;
  m.censored = false;
  m.t_raw_revolutions = base * 0.5;
  m.t_fit_revolutions = base * 0.75;
  return m;
}

RunResult filled() {
  RunResult r;
  r.scene_json = R"({"drum":{"radius":0.05},"name":"unicode \u00e9 ok"})";
  r.particle_count = 12345;
  r.status = RunStatus::Censored;
  r.message = "ran out of time";
  r.curve.cell_size = 0.0075;
  r.curve.axial_slices = 8;
  for (int i = 0; i < 100; ++i) {
    r.curve.time.push_back(0.01 * i);
    r.curve.index.push_back(1.0 - std::exp(-0.1 * i));
    r.curve.axial_index.push_back(i == 50 ? kNaN : 0.5 + 0.001 * i);
  }
  r.mixing = mixing(0.9, 4.0);
  r.mixing95 = mixing(0.95, 6.0);
  // A run that never reached 0.95 and whose fit failed: NaN must survive.
  r.mixing95.t_raw = kNaN;
  r.mixing95.reached = false;
  r.mixing95.t_fit = kNaN;
  r.mixing95.t_fit_revolutions = kNaN;
  r.mixing95.fit_ok = false;
  r.mixing95.censored = true;
  r.neighbour_rebuilds = 987654321012LL;
  r.final_kinetic_energy = 2.5e-7;
  r.timings = {1.5, 10.25, 150000, 8.0, 60.5, 800000, 71.0, 1.234e8, 0};
  r.provenance = {"0.1.0", "abcdef123456", 3, "cuda", "NVIDIA H100", "node17",
                  "2024-01-02T03:04:05Z", "2024-01-02T03:05:16Z"};
  r.axial.present = true;
  auto& s = r.axial.series;
  s.drum_length = 0.12;
  s.count = {{600, 612}};
  s.interior = {{420, 431}};
  for (int i = 0; i < 7; ++i) {
    s.time.push_back(0.05 * i);
    for (int sp = 0; sp < 2; ++sp) {
      s.up[sp].push_back(i == 0 ? 0 : 3 * i + sp);
      s.down[sp].push_back(i == 0 ? 0 : i + 5 * sp);
      s.mean_z[sp].push_back(0.03 + 0.06 * sp + 1e-4 * i);
      s.var_z[sp].push_back(3e-4 + 1e-6 * i);
      s.disp_var[sp].push_back(i == 3 && sp == 1 ? kNaN : 2e-6 * i);
    }
  }
  r.axial.dispersion[0] = {1.5e-5, 2e-7, 1e-9, 7, 0.3, true, ""};
  r.axial.dispersion[1] = {kNaN, kNaN, kNaN, 2, 0.0, false, "fewer than 3 samples"};
  r.axial.convective_share = 0.625;
  r.axial.share_until = 0.25;
  return r;
}

// Exact equality, NaN equal to NaN.
void expect_same(double a, double b, const char* what) {
  if (std::isnan(a) || std::isnan(b)) {
    EXPECT_TRUE(std::isnan(a) && std::isnan(b)) << what << ": " << a << " vs " << b;
  } else {
    EXPECT_EQ(a, b) << what;
  }
}

void expect_same(const objectives::MixingTime& a, const objectives::MixingTime& b) {
  expect_same(a.target, b.target, "target");
  expect_same(a.t_raw, b.t_raw, "t_raw");
  EXPECT_EQ(a.reached, b.reached);
  expect_same(a.t_fit, b.t_fit, "t_fit");
  expect_same(a.k, b.k, "k");
  expect_same(a.m0, b.m0, "m0");
  expect_same(a.t0, b.t0, "t0");
  expect_same(a.fit_rms, b.fit_rms, "fit_rms");
  EXPECT_EQ(a.fit_ok, b.fit_ok);
  EXPECT_EQ(a.censored, b.censored);
  expect_same(a.t_raw_revolutions, b.t_raw_revolutions, "t_raw_revolutions");
  expect_same(a.t_fit_revolutions, b.t_fit_revolutions, "t_fit_revolutions");
}

void expect_same(const std::vector<double>& a, const std::vector<double>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t i = 0; i < a.size(); ++i) expect_same(a[i], b[i], what);
}

void expect_same(const study::AxialDiagnostics& a, const study::AxialDiagnostics& b);

void expect_same(const RunResult& a, const RunResult& b) {
  EXPECT_EQ(a.scene_json, b.scene_json);
  EXPECT_EQ(a.particle_count, b.particle_count);
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.message, b.message);
  expect_same(a.curve.cell_size, b.curve.cell_size, "cell_size");
  EXPECT_EQ(a.curve.axial_slices, b.curve.axial_slices);
  expect_same(a.curve.time, b.curve.time, "time");
  expect_same(a.curve.index, b.curve.index, "index");
  expect_same(a.curve.axial_index, b.curve.axial_index, "axial_index");
  expect_same(a.mixing, b.mixing);
  expect_same(a.mixing95, b.mixing95);
  EXPECT_EQ(a.neighbour_rebuilds, b.neighbour_rebuilds);
  expect_same(a.final_kinetic_energy, b.final_kinetic_energy, "final_kinetic_energy");
  expect_same(a.timings.settle_simulated, b.timings.settle_simulated, "settle_simulated");
  expect_same(a.timings.settle_wall, b.timings.settle_wall, "settle_wall");
  EXPECT_EQ(a.timings.settle_steps, b.timings.settle_steps);
  expect_same(a.timings.mixing_simulated, b.timings.mixing_simulated, "mixing_simulated");
  expect_same(a.timings.mixing_wall, b.timings.mixing_wall, "mixing_wall");
  EXPECT_EQ(a.timings.mixing_steps, b.timings.mixing_steps);
  expect_same(a.timings.total_wall, b.timings.total_wall, "total_wall");
  expect_same(a.timings.particle_steps_per_second, b.timings.particle_steps_per_second, "psps");
  EXPECT_EQ(a.timings.settle_at_rest, b.timings.settle_at_rest);
  EXPECT_EQ(a.provenance.tumbler_version, b.provenance.tumbler_version);
  EXPECT_EQ(a.provenance.git_commit, b.provenance.git_commit);
  EXPECT_EQ(a.provenance.physics_version, b.provenance.physics_version);
  EXPECT_EQ(a.provenance.backend, b.provenance.backend);
  EXPECT_EQ(a.provenance.device, b.provenance.device);
  EXPECT_EQ(a.provenance.host, b.provenance.host);
  EXPECT_EQ(a.provenance.started_utc, b.provenance.started_utc);
  EXPECT_EQ(a.provenance.finished_utc, b.provenance.finished_utc);
  if (a.axial.present || b.axial.present) expect_same(a.axial, b.axial);
}

void expect_same(const std::vector<std::int64_t>& a, const std::vector<std::int64_t>& b,
                 const char* what) {
  EXPECT_EQ(a, b) << what;
}

void expect_same(const study::AxialDiagnostics& a, const study::AxialDiagnostics& b) {
  EXPECT_EQ(a.present, b.present);
  expect_same(a.convective_share, b.convective_share, "convective_share");
  expect_same(a.share_until, b.share_until, "share_until");
  expect_same(a.series.drum_length, b.series.drum_length, "drum_length");
  expect_same(a.series.time, b.series.time, "axial time");
  for (int sp = 0; sp < 2; ++sp) {
    EXPECT_EQ(a.series.count[sp], b.series.count[sp]);
    EXPECT_EQ(a.series.interior[sp], b.series.interior[sp]);
    expect_same(a.series.up[sp], b.series.up[sp], "up");
    expect_same(a.series.down[sp], b.series.down[sp], "down");
    expect_same(a.series.mean_z[sp], b.series.mean_z[sp], "mean_z");
    expect_same(a.series.var_z[sp], b.series.var_z[sp], "var_z");
    expect_same(a.series.disp_var[sp], b.series.disp_var[sp], "disp_var");
    const auto &fa = a.dispersion[sp], &fb = b.dispersion[sp];
    expect_same(fa.D, fb.D, "D");
    expect_same(fa.D_se, fb.D_se, "D_se");
    expect_same(fa.sigma0_2, fb.sigma0_2, "sigma0_2");
    expect_same(fa.t_end, fb.t_end, "t_end");
    EXPECT_EQ(fa.points, fb.points);
    EXPECT_EQ(fa.ok, fb.ok);
    EXPECT_EQ(fa.note, fb.note);
  }
}

// read_result must throw CorruptResult, and its message must name the file.
void expect_corrupt(const std::string& path, const std::string& also = "") {
  try {
    study::read_result(path);
    ADD_FAILURE() << "read_result accepted " << path;
  } catch (const CorruptResult& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    if (!also.empty()) {
      EXPECT_NE(msg.find(also), std::string::npos) << msg;
    }
  }
}

std::vector<char> bytes_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Rewrites the seal (h5::seal_image) of a record changed in place, as a deliberate edit
// would: the checks behind the seal (the digest, the schema, the values) are what the
// tests that call this are about; SealedRecord* below test the seal itself.
void reseal(const std::string& path) {
  const std::vector<char> b = bytes_of(path);
  std::vector<unsigned char> image(b.begin(), b.end());
  study::h5::seal_image(image);
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(image.data()), static_cast<std::streamsize>(image.size()));
}

// XORs `mask` into byte `offset` of the one place in the file holding the n bytes at
// `pattern`, as damage on disk would; false unless the pattern occurs exactly once.
bool damage_in_file(const std::string& path, const void* pattern, std::size_t n, std::size_t offset, char mask) {
  std::vector<char> bytes = bytes_of(path);
  const char* p = static_cast<const char*>(pattern);
  const auto at = std::search(bytes.begin(), bytes.end(), p, p + n);
  if (at == bytes.end() || std::search(at + 1, bytes.end(), p, p + n) != bytes.end()) return false;
  *(at + static_cast<std::ptrdiff_t>(offset)) ^= mask;
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return true;
}

TEST(ResultRecord, RoundTripsEveryField) {
  TempDir dir;
  const RunResult r = filled();
  study::write_result(dir.file("result.h5"), r);
  expect_same(study::read_result(dir.file("result.h5")), r);
}

TEST(ResultRecord, AxialTotalsAreTheSumOfTheSpecies) {
  TempDir dir;
  const RunResult r = filled();
  study::write_result(dir.file("result.h5"), r);
  auto held = study::h5::lock();
  const study::h5::File f = study::h5::File::open_read_only(dir.file("result.h5"));
  EXPECT_EQ(f.read_int64_attribute("schema_version"), 3);
  const study::h5::Group g = f.open_group("axial");
  // up: 3 i + sp per species -> 6 i + 1 for i > 0; down: i + 5 sp -> 2 i + 5.
  EXPECT_EQ(g.read_int64s("crossings_up"), (std::vector<std::int64_t>{0, 7, 13, 19, 25, 31, 37}));
  EXPECT_EQ(g.read_int64s("crossings_down"), (std::vector<std::int64_t>{0, 7, 9, 11, 13, 15, 17}));
  EXPECT_EQ(g.read_double_attribute("D_A"), 1.5e-5);
  EXPECT_TRUE(std::isnan(g.read_double_attribute("D_B")));
}

TEST(ResultRecord, Version1RecordWithoutAxialStillReads) {
  // A cached point written before the axial diagnostics: schema version 1, no /axial.
  TempDir dir;
  RunResult r = filled();
  r.axial = study::AxialDiagnostics{};
  r.timings.settle_at_rest = -1;  // version 3 on
  const std::string path = dir.file("v1.h5");
  study::write_result(path, r);
  {
    auto held = study::h5::lock();
    study::h5::File f = study::h5::File::open_read_write(path);
    EXPECT_FALSE(f.exists("axial"));
    f.write_int64_attribute("schema_version", 1);
    f.close();
    reseal(path);
  }
  const RunResult back = study::read_result(path);
  expect_same(back, r);
  EXPECT_FALSE(back.axial.present);
  EXPECT_TRUE(std::isnan(back.axial.convective_share));
  EXPECT_TRUE(std::isnan(back.axial.dispersion[0].D));
  EXPECT_TRUE(std::isnan(back.axial.dispersion[1].D_se));
  // Its summary says the diagnostics are missing rather than inventing numbers.
  const auto j = study::summary_json(back);
  EXPECT_TRUE(j.at("axial").is_null());
}

// A value changed after the record was written (here: the objective a study ranks by,
// edited to 0.001, as by hand or a flipped bit) no longer matches the digest written with
// the values: the record is corrupt, never trusted.
TEST(ResultRecord, ChangedValueDoesNotMatchTheDigest) {
  TempDir dir;
  const std::string path = dir.file("edited.h5");
  study::write_result(path, filled());
  {
    auto held = study::h5::lock();
    study::h5::File f = study::h5::File::open_read_write(path);
    f.open_group("objectives").open_group("target").write_double_attribute("t_fit", 0.001);
    f.close();
    reseal(path);
  }
  expect_corrupt(path, "digest");
}

TEST(ResultRecord, FlippedBitInADatasetDoesNotMatchTheDigest) {
  TempDir dir;
  const std::string path = dir.file("flipped.h5");
  const RunResult r = filled();
  study::write_result(path, r);
  // The bytes of one curve value, found in the file and one bit of its mantissa flipped.
  const double v = r.curve.index[37];
  ASSERT_TRUE(damage_in_file(path, &v, sizeof v, 0, 0x01));
  expect_corrupt(path, "do not match the checksum in its seal");  // the seal sees it first
  reseal(path);  // and behind it the digest
  expect_corrupt(path, "digest");
}

// The seal (h5::seal_image): one flipped byte anywhere in a record, in HDF5's metadata as
// in the values, is refused as damaged before HDF5 parses the file (unsealed, 9 of 2,070
// such flips crashed libhdf5 inside a read and one never returned: a review, session 34).
// Every 7th byte of the record is flipped in turn, each time from the whole record.
TEST(ResultRecord, SealedRecordRefusesAnyFlippedByte) {
  TempDir dir;
  const std::string path = dir.file("sealed.h5");
  study::write_result(path, filled());
  const std::vector<char> good = bytes_of(path);
  ASSERT_GT(good.size(), 2 * study::h5::kSealBytes);
  ASSERT_EQ(std::string(good.data(), 19), "tumbler-hdf5-seal 1");
  int flips = 0;
  for (std::size_t at = 0; at < good.size(); at += 7) {
    std::vector<char> bad = good;
    bad[at] ^= static_cast<char>(0x5a);
    std::ofstream(path, std::ios::binary | std::ios::trunc).write(bad.data(), static_cast<std::streamsize>(bad.size()));
    try {
      study::read_result(path);
      ADD_FAILURE() << "a flip at byte " << at << " was accepted";
    } catch (const CorruptResult& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      ++flips;
    }
  }
  EXPECT_EQ(flips, static_cast<int>((good.size() + 6) / 7));
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(good.data(), static_cast<std::streamsize>(good.size()));
  EXPECT_NO_THROW(study::read_result(path));
}

// The seal's own damage and a file cut short each say what is wrong. A record without a
// seal (its HDF5 signature at byte 0: the block taken off, as one written before the seal)
// is refused unparsed; scripts/seal_legacy_records.py puts the block back (the same bytes
// as seal_image), and it reads as written.
TEST(ResultRecord, SealedRecordNamesWhatDoesNotMatchAndUnsealedOnesAreRefusedUntilSealed) {
  TempDir dir;
  const RunResult r = filled();
  const std::string path = dir.file("sealed.h5");
  study::write_result(path, r);
  const std::vector<char> good = bytes_of(path);
  auto write = [&](const std::string& file, const std::vector<char>& b) {
    std::ofstream(file, std::ios::binary | std::ios::trunc).write(b.data(), static_cast<std::streamsize>(b.size()));
  };
  std::vector<char> cut(good.begin(), good.end() - 100);
  write(path, cut);
  expect_corrupt(path, "its seal says " + std::to_string(good.size()) + " bytes, the file has " +
                           std::to_string(cut.size()));
  std::vector<char> magic = good;
  magic[3] = 'X';
  write(path, magic);
  expect_corrupt(path, "are not the seal this program writes");
  std::vector<char> unreadable = good;
  unreadable[std::string("tumbler-hdf5-seal 1\nbytes ").size()] = 'x';
  write(path, unreadable);
  expect_corrupt(path, "its seal is not readable");
  std::vector<char> padding = good;
  padding[study::h5::kSealBytes - 1] = 1;  // the block past the seal's text is zeros
  write(path, padding);
  expect_corrupt(path, "its seal is not readable");
  const std::string old = dir.file("0123456789abcdef.h5");
  write(old, std::vector<char>(good.begin() + study::h5::kSealBytes, good.end()));
  EXPECT_EQ(study::h5::seal_mismatch(old), "");
  expect_corrupt(old, "has no seal");
  const std::string python = std::system("/usr/bin/python3 -c 1 > /dev/null 2>&1") == 0 ? "/usr/bin/python3" : "python3";
  ASSERT_EQ(std::system((python + " " TUMBLER_SOURCE_DIR "/scripts/seal_legacy_records.py '" + dir.path.string() +
                         "' > /dev/null").c_str()),
            0);
  EXPECT_EQ(bytes_of(old), good);  // the very seal this program writes
  expect_same(study::read_result(old), r);
  // A damaged one (40 bytes of HDF5's metadata overwritten) is read by h5dump first, not
  // sealed, and named; the script exits 1.
  if (std::system("command -v h5dump > /dev/null 2>&1") != 0) GTEST_SKIP() << "no h5dump here (hdf5-tools)";
  TempDir other;
  const std::string damaged = other.file("fedcba9876543210.h5");
  std::vector<char> bad(good.begin() + study::h5::kSealBytes, good.end());
  std::fill(bad.begin() + 100, bad.begin() + 140, static_cast<char>(0xff));
  write(damaged, bad);
  const int status = std::system((python + " " TUMBLER_SOURCE_DIR "/scripts/seal_legacy_records.py '" +
                                  other.path.string() + "' > /dev/null 2>&1").c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
  EXPECT_EQ(bytes_of(damaged), bad);
}

// The totals are stored for other readers and not read back, so the digest does not see
// them; a reader checks them against the species' crossings instead.
TEST(ResultRecord, ChangedCrossingTotalsAreCorrupt) {
  TempDir dir;
  const std::string path = dir.file("totals.h5");
  study::write_result(path, filled());
  const std::vector<std::int64_t> totals = {0, 7, 13, 19, 25, 31, 37};  // as checked above
  // The low byte of the second total: 7 -> 107 (7 ^ 108).
  ASSERT_TRUE(damage_in_file(path, totals.data(), totals.size() * sizeof(std::int64_t), 8, 108));
  reseal(path);  // past the seal, to the check of the totals
  expect_corrupt(path, "crossings");
}

// Records cached before the digest existed have none: they read as before (nothing in
// the cache is lost by the change), with every value intact.
TEST(ResultRecord, RecordWithoutDigestStillReads) {
  TempDir dir;
  const std::string path = dir.file("before_digest.h5");
  const RunResult r = filled();
  study::write_result(path, r);
  {
    auto held = study::h5::lock();
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    EXPECT_GT(H5Aexists(f, "digest"), 0);
    EXPECT_GE(H5Adelete(f, "digest"), 0);
    H5Fclose(f);
    reseal(path);
  }
  expect_same(study::read_result(path), r);
}

// How settling ended (version 3) is stored when known, and a value other than 0 or 1 is
// corrupt, named. A version 2 record (written before the field existed) reads back as not
// known, and its digest is still checked as version 2 computed it: it reads while its
// values match, and one changed value makes it corrupt.
TEST(ResultRecord, HowSettlingEndedIsOptional) {
  TempDir dir;
  for (const int known : {1, 0}) {
    RunResult r = filled();
    r.timings.settle_at_rest = known;
    const std::string path = dir.file("known.h5");
    study::write_result(path, r);
    EXPECT_EQ(study::read_result(path).timings.settle_at_rest, known);
  }
  RunResult old = filled();
  old.timings.settle_at_rest = -1;
  const std::string path = dir.file("version2.h5");
  study::write_result(path, old);
  {
    auto held = study::h5::lock();
    study::h5::File f = study::h5::File::open_read_write(path);
    EXPECT_FALSE(f.open_group("timings").has_attribute("settle_at_rest"));
    f.write_int64_attribute("schema_version", 2);
    f.write_string_attribute("digest", study::result_digest(old, 2));
    f.close();
    reseal(path);
  }
  EXPECT_NE(study::result_digest(old, 2), study::result_digest(old, 3));
  expect_same(study::read_result(path), old);
  EXPECT_TRUE(study::summary_json(old).at("settled_at_rest").is_null());
  {
    auto held = study::h5::lock();
    study::h5::File f = study::h5::File::open_read_write(path);
    f.write_int64_attribute("neighbour_rebuilds", old.neighbour_rebuilds + 1);
    f.close();
    reseal(path);
  }
  expect_corrupt(path, "do not match the digest");

  const std::string bad = dir.file("bad_value.h5");
  study::write_result(bad, filled());
  {
    auto held = study::h5::lock();
    study::h5::File f = study::h5::File::open_read_write(bad);
    f.open_group("timings").write_int64_attribute("settle_at_rest", 7);
    f.close();
    reseal(bad);
  }
  expect_corrupt(bad, "settle_at_rest is 7, expected 1 or 0");
}

TEST(ResultRecord, RoundTripsAnEmptyFailedRun) {
  TempDir dir;
  RunResult r;
  r.status = RunStatus::Failed;
  r.message = "out of memory";
  study::write_result(dir.file("failed.h5"), r);
  expect_same(study::read_result(dir.file("failed.h5")), r);
}

TEST(ResultRecord, TruncatedFileIsCorrupt) {
  TempDir dir;
  const std::string path = dir.file("result.h5");
  study::write_result(path, filled());
  fs::resize_file(path, fs::file_size(path) / 2);
  expect_corrupt(path);
}

TEST(ResultRecord, RandomBytesAreCorrupt) {
  TempDir dir;
  const std::string path = dir.file("random.h5");
  std::mt19937 rng(42);
  std::ofstream out(path, std::ios::binary);
  for (int i = 0; i < 8192; ++i) out.put(static_cast<char>(rng() & 0xff));
  out.close();
  expect_corrupt(path, "not an HDF5 file");
}

TEST(ResultRecord, ForeignHdf5FileIsCorrupt) {
  TempDir dir;
  const std::string path = dir.file("foreign.h5");
  {
    study::h5::File f = study::h5::File::create(path);
    f.write_string_attribute("creator", "someone else");
    f.create_group("curve").write_doubles("time", {1.0, 2.0});
    f.close();
  }
  expect_corrupt(path, "has no seal");  // as another program writes it: not parsed
  reseal(path);                          // behind a seal, its content is judged
  expect_corrupt(path, "schema");
}

TEST(ResultRecord, WrongSchemaOrVersionIsCorrupt) {
  TempDir dir;
  const std::string other = dir.file("other.h5");
  {
    study::h5::File f = study::h5::File::create(other);
    f.write_string_attribute("schema", "tumbler-something-else");
    f.write_int64_attribute("schema_version", 1);
    f.close();
  }
  reseal(other);
  expect_corrupt(other, "tumbler-something-else");

  const std::string newer = dir.file("newer.h5");
  study::write_result(newer, filled());
  {
    study::h5::File f = study::h5::File::open_read_write(newer);
    f.write_int64_attribute("schema_version", study::kResultSchemaVersion + 1);
    f.close();
    reseal(newer);
  }
  expect_corrupt(newer, "schema_version " + std::to_string(study::kResultSchemaVersion + 1));
}

TEST(ResultRecord, MissingFieldsAreCorrupt) {
  TempDir dir;
  // The right schema but nothing else: a writer that died after the first attributes.
  const std::string path = dir.file("bare.h5");
  {
    study::h5::File f = study::h5::File::create(path);
    f.write_string_attribute("schema", study::kResultSchema);
    f.write_int64_attribute("schema_version", study::kResultSchemaVersion);
    f.close();
  }
  reseal(path);
  expect_corrupt(path, "scene_json");

  // Everything but a dataset.
  const std::string no_curve = dir.file("no_axial.h5");
  {
    study::h5::File f = study::h5::File::create(no_curve);
    f.write_string_attribute("schema", study::kResultSchema);
    f.write_int64_attribute("schema_version", study::kResultSchemaVersion);
    for (const char* s : {"scene_json", "message", "tumbler_version", "git_commit", "backend",
                          "device", "host", "started_utc", "finished_utc"})
      f.write_string_attribute(s, "x");
    f.write_string_attribute("status", "ok");
    for (const char* s : {"particle_count", "neighbour_rebuilds", "physics_version"})
      f.write_int64_attribute(s, 1);
    f.write_double_attribute("final_kinetic_energy", 0.0);
    {
      study::h5::Group c = f.create_group("curve");
      c.write_double_attribute("cell_size", 0.01);
      c.write_int64_attribute("axial_slices", 4);
      c.write_doubles("time", {0.0});
      c.write_doubles("index", {0.0});
    }
    f.close();
  }
  reseal(no_curve);
  expect_corrupt(no_curve, "axial_index");
}

TEST(ResultRecord, MissingFileIsCorrupt) {
  TempDir dir;
  expect_corrupt(dir.file("nothing_here.h5"), "no such file");
}

TEST(ResultRecord, LeavesNoTemporaryFiles) {
  TempDir dir;
  study::write_result(dir.file("a.h5"), filled());
  study::write_result(dir.file("b.h5"), RunResult{});
  std::vector<std::string> names = dir.entries();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"a.h5", "b.h5"}));
}

TEST(ResultRecord, FailedWriteLeavesNoTemporaryFiles) {
  TempDir dir;
  RunResult bad = filled();
  bad.curve.index.pop_back();  // inconsistent curve: refused before any file is made
  EXPECT_THROW(study::write_result(dir.file("bad.h5"), bad), std::invalid_argument);
  EXPECT_TRUE(dir.entries().empty());
}

TEST(ResultRecord, OverwriteReplacesAtomically) {
  TempDir dir;
  const std::string path = dir.file("result.h5");
  RunResult first = filled();
  study::write_result(path, first);
  const std::vector<char> old_bytes = bytes_of(path);
  struct stat before {};
  ASSERT_EQ(::stat(path.c_str(), &before), 0);
  std::ifstream old_reader(path, std::ios::binary);  // holds the old inode open

  RunResult second = filled();
  second.status = RunStatus::Ok;
  second.message.clear();
  second.curve.time.resize(10);
  second.curve.index.resize(10);
  second.curve.axial_index.resize(10);
  second.particle_count = 7;
  study::write_result(path, second);

  // rename(2) gave `path` a new inode; the old file was never written to in place.
  struct stat after {};
  ASSERT_EQ(::stat(path.c_str(), &after), 0);
  EXPECT_NE(before.st_ino, after.st_ino);
  const std::vector<char> still_old{std::istreambuf_iterator<char>(old_reader),
                                    std::istreambuf_iterator<char>()};
  EXPECT_EQ(still_old, old_bytes);
  expect_same(study::read_result(path), second);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"result.h5"});
}

TEST(ResultRecord, StatusStrings) {
  for (RunStatus s : {RunStatus::Ok, RunStatus::Censored, RunStatus::Unstable, RunStatus::Failed})
    EXPECT_EQ(study::run_status_from_string(study::to_string(s)), s);
  EXPECT_STREQ(study::to_string(RunStatus::Unstable), "unstable");
  EXPECT_THROW(study::run_status_from_string("OK"), std::invalid_argument);
}

TEST(ResultRecord, SummaryJson) {
  const RunResult r = filled();
  const nlohmann::json j = study::summary_json(r);
  EXPECT_EQ(j.at("status"), "censored");
  EXPECT_EQ(j.at("particle_count"), 12345);
  EXPECT_EQ(j.at("objectives").at("t90_raw_s"), r.mixing.t_raw);
  EXPECT_EQ(j.at("objectives").at("t90_fit_revolutions"), r.mixing.t_fit_revolutions);
  EXPECT_EQ(j.at("objectives").at("k"), r.mixing.k);
  EXPECT_TRUE(j.at("objectives").at("t95_raw_s").is_null());  // NaN: never reached
  EXPECT_TRUE(j.at("objectives").at("t95_censored").get<bool>());
  EXPECT_EQ(j.at("steps").at("total"), 950000);
  EXPECT_EQ(j.at("wall_seconds").at("total"), 71.0);
  EXPECT_EQ(j.at("particle_steps_per_second"), 1.234e8);
  EXPECT_FALSE(j.at("settled_at_rest").get<bool>());  // filled(): cut off at max_time
  EXPECT_EQ(j.at("provenance").at("backend"), "cuda");
  EXPECT_EQ(j.at("provenance").at("physics_version"), 3);
  // Valid JSON text (NaN would not be).
  EXPECT_EQ(nlohmann::json::parse(j.dump()), j);
}

// A failed fit has no parameters (null, not a k of 0 that reads as no mixing); a stored
// scene gives both time-step criteria of SPEC §4 beside its step: dt_R = pi R / (0.8766 +
// 0.163 nu) sqrt(rho / G), G = Y / (2 (1 + nu)), and dt_H = 0.1 sqrt(m / ((2/3) E 0.1 R)),
// E = Y / (1 - nu^2), for the default grains (d = 3 mm, rho = 2500, Y = 2e7 Pa, nu = 0.3).
TEST(ResultRecord, SummaryJsonOfAFailedFitAndTheTimeStepCriteria) {
  RunResult r = filled();
  r.mixing.fit_ok = false;
  r.scene_json = R"({"drum": {"radius": 0.05, "length": 0.1}, "particles": {"fill": 0.3}, "time": {"dt": 2e-6}})";
  const nlohmann::json j = study::summary_json(r);
  for (const char* key : {"k", "m0", "t0", "fit_rms"}) EXPECT_TRUE(j.at("objectives").at(key).is_null()) << key;
  const double pi = 3.141592653589793, radius = 1.5e-3, rho = 2500.0, y = 2e7, nu = 0.3;
  const double dt_r = pi * radius / (0.8766 + 0.163 * nu) * std::sqrt(rho / (y / (2.0 * (1.0 + nu))));
  const double mass = rho * 4.0 / 3.0 * pi * radius * radius * radius;
  const double dt_h = 0.1 * std::sqrt(mass / ((2.0 / 3.0) * (y / (1.0 - nu * nu)) * (0.1 * radius)));
  EXPECT_EQ(j.at("time_step").at("dt_s").get<double>(), 2e-6);
  EXPECT_NEAR(j.at("time_step").at("dt_rayleigh_s").get<double>(), dt_r, 1e-12 * dt_r);
  EXPECT_NEAR(j.at("time_step").at("dt_hertz_s").get<double>(), dt_h, 1e-12 * dt_h);
}

}  // namespace
