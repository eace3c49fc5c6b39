#include "study/result_record.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <string_view>

#include "engine/errors.hpp"
#include "engine/scene.hpp"
#include "engine/scene_file.hpp"
#include "study/fnv1a.hpp"
#include "study/hdf5_file.hpp"

namespace study {
namespace {

using objectives::MixingTime;

// One table per struct so the writer and the reader can never disagree on a name.
struct MixingDouble {
  const char* name;
  double MixingTime::*member;
};
constexpr MixingDouble kMixingDoubles[] = {
    {"target", &MixingTime::target},
    {"t_raw", &MixingTime::t_raw},
    {"t_fit", &MixingTime::t_fit},
    {"k", &MixingTime::k},
    {"m0", &MixingTime::m0},
    {"t0", &MixingTime::t0},
    {"fit_rms", &MixingTime::fit_rms},
    {"t_raw_revolutions", &MixingTime::t_raw_revolutions},
    {"t_fit_revolutions", &MixingTime::t_fit_revolutions},
};
struct MixingBool {
  const char* name;
  bool MixingTime::*member;
};
constexpr MixingBool kMixingBools[] = {
    {"reached", &MixingTime::reached},
    {"fit_ok", &MixingTime::fit_ok},
    {"censored", &MixingTime::censored},
};
struct TimingDouble {
  const char* name;
  double Timings::*member;
};
constexpr TimingDouble kTimingDoubles[] = {
    {"settle_simulated", &Timings::settle_simulated},
    {"settle_wall", &Timings::settle_wall},
    {"mixing_simulated", &Timings::mixing_simulated},
    {"mixing_wall", &Timings::mixing_wall},
    {"total_wall", &Timings::total_wall},
    {"particle_steps_per_second", &Timings::particle_steps_per_second},
};
struct TimingCount {
  const char* name;
  long long Timings::*member;
};
constexpr TimingCount kTimingCounts[] = {
    {"settle_steps", &Timings::settle_steps},
    {"mixing_steps", &Timings::mixing_steps},
};
struct ProvenanceString {
  const char* name;
  std::string Provenance::*member;
};
constexpr ProvenanceString kProvenanceStrings[] = {
    {"tumbler_version", &Provenance::tumbler_version},
    {"git_commit", &Provenance::git_commit},
    {"backend", &Provenance::backend},
    {"device", &Provenance::device},
    {"host", &Provenance::host},
    {"started_utc", &Provenance::started_utc},
    {"finished_utc", &Provenance::finished_utc},
};

template <class Sink>
void write_mixing(Sink g, const MixingTime& m) {
  for (const auto& f : kMixingDoubles) g.write_double_attribute(f.name, m.*f.member);
  for (const auto& f : kMixingBools) g.write_int64_attribute(f.name, m.*f.member ? 1 : 0);
}

MixingTime read_mixing(const h5::Group& g) {
  MixingTime m;
  for (const auto& f : kMixingDoubles) m.*f.member = g.read_double_attribute(f.name);
  for (const auto& f : kMixingBools) m.*f.member = g.read_int64_attribute(f.name) != 0;
  return m;
}

// /axial (schema version 2). Species suffixes _A and _B; the totals crossings_up/_down are
// written for readers that want the bed as a whole.
constexpr const char* kSpeciesSuffix[2] = {"_A", "_B"};

std::vector<std::int64_t> sum(const std::vector<std::int64_t>& a, const std::vector<std::int64_t>& b) {
  std::vector<std::int64_t> out(a.size());
  for (std::size_t k = 0; k < a.size(); ++k) out[k] = a[k] + (k < b.size() ? b[k] : 0);
  return out;
}

void check_axial(const AxialDiagnostics& a) {
  if (!a.present) return;
  const auto& s = a.series;
  const std::size_t n = s.time.size();
  for (int sp = 0; sp < 2; ++sp)
    for (const std::size_t m : {s.up[sp].size(), s.down[sp].size(), s.mean_z[sp].size(),
                                s.var_z[sp].size(), s.disp_var[sp].size()})
      if (m != n)
        throw std::invalid_argument("axial series lengths differ: time " + std::to_string(n) +
                                    ", a series of species " + std::to_string(sp) + " " +
                                    std::to_string(m));
}

template <class Sink>
void write_axial(Sink g, const AxialDiagnostics& a) {
  const auto& s = a.series;
  g.write_double_attribute("drum_length", s.drum_length);
  g.write_double_attribute("convective_share", a.convective_share);
  g.write_double_attribute("convective_share_until", a.share_until);
  g.write_doubles("time", s.time);
  g.write_int64s("crossings_up", sum(s.up[0], s.up[1]));
  g.write_int64s("crossings_down", sum(s.down[0], s.down[1]));
  for (int sp = 0; sp < 2; ++sp) {
    const std::string x = kSpeciesSuffix[sp];
    g.write_int64_attribute("count" + x, s.count[sp]);
    g.write_int64_attribute("interior" + x, s.interior[sp]);
    g.write_int64s("crossings_up" + x, s.up[sp]);
    g.write_int64s("crossings_down" + x, s.down[sp]);
    g.write_doubles("mean_z" + x, s.mean_z[sp]);
    g.write_doubles("var_z" + x, s.var_z[sp]);
    g.write_doubles("disp_var" + x, s.disp_var[sp]);
    const objectives::DispersionFit& f = a.dispersion[sp];
    g.write_double_attribute("D" + x, f.D);
    g.write_double_attribute("D" + x + "_se", f.D_se);
    g.write_double_attribute("D" + x + "_sigma0_2", f.sigma0_2);
    g.write_double_attribute("D" + x + "_t_end", f.t_end);
    g.write_int64_attribute("D" + x + "_points", f.points);
    g.write_int64_attribute("D" + x + "_ok", f.ok ? 1 : 0);
    g.write_string_attribute("D" + x + "_note", f.note);
  }
}

AxialDiagnostics read_axial(const h5::Group& g) {
  AxialDiagnostics a;
  a.present = true;
  auto& s = a.series;
  s.drum_length = g.read_double_attribute("drum_length");
  a.convective_share = g.read_double_attribute("convective_share");
  a.share_until = g.read_double_attribute("convective_share_until");
  s.time = g.read_doubles("time");
  for (int sp = 0; sp < 2; ++sp) {
    const std::string x = kSpeciesSuffix[sp];
    s.count[sp] = g.read_int64_attribute("count" + x);
    s.interior[sp] = g.read_int64_attribute("interior" + x);
    s.up[sp] = g.read_int64s("crossings_up" + x);
    s.down[sp] = g.read_int64s("crossings_down" + x);
    s.mean_z[sp] = g.read_doubles("mean_z" + x);
    s.var_z[sp] = g.read_doubles("var_z" + x);
    s.disp_var[sp] = g.read_doubles("disp_var" + x);
    objectives::DispersionFit& f = a.dispersion[sp];
    f.D = g.read_double_attribute("D" + x);
    f.D_se = g.read_double_attribute("D" + x + "_se");
    f.sigma0_2 = g.read_double_attribute("D" + x + "_sigma0_2");
    f.t_end = g.read_double_attribute("D" + x + "_t_end");
    f.points = static_cast<int>(g.read_int64_attribute("D" + x + "_points"));
    f.ok = g.read_int64_attribute("D" + x + "_ok") != 0;
    f.note = g.read_string_attribute("D" + x + "_note");
  }
  return a;
}

// What a record without /axial (schema version 1) reads as.
AxialDiagnostics absent_axial() {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  AxialDiagnostics a;
  a.convective_share = a.share_until = nan;
  for (auto& f : a.dispersion) {
    f.D = f.D_se = f.sigma0_2 = f.t_end = nan;
    f.note = "not recorded (result written before the axial diagnostics)";
  }
  return a;
}

void check_curve(const objectives::MixingCurve& c) {
  if (c.index.size() != c.time.size() ||
      (!c.axial_index.empty() && c.axial_index.size() != c.time.size()))
    throw std::invalid_argument("mixing curve lengths differ: time " +
                                std::to_string(c.time.size()) + ", index " +
                                std::to_string(c.index.size()) + ", axial_index " +
                                std::to_string(c.axial_index.size()));
}

// Sink: an h5::File (writing the record) or a DigestSink (taking its digest): the one list
// of what a record holds serves both, so the digest cannot leave a field out.
// `version` is what the record says it is: this writer's (kResultSchemaVersion) for every
// record written, an older one only for the digest of a record read back (version 2 is
// version 3 without settle_at_rest, which such a record never has).
template <class Sink>
void write_all(Sink& f, const RunResult& r, std::int64_t version = kResultSchemaVersion) {
  f.write_string_attribute("schema", kResultSchema);
  f.write_int64_attribute("schema_version", version);
  f.write_string_attribute("scene_json", r.scene_json);
  f.write_int64_attribute("particle_count", r.particle_count);
  f.write_string_attribute("status", to_string(r.status));
  f.write_string_attribute("message", r.message);
  f.write_int64_attribute("neighbour_rebuilds", r.neighbour_rebuilds);
  f.write_double_attribute("final_kinetic_energy", r.final_kinetic_energy);
  for (const auto& p : kProvenanceStrings) f.write_string_attribute(p.name, r.provenance.*p.member);
  f.write_int64_attribute("physics_version", r.provenance.physics_version);

  auto curve = f.create_group("curve");
  curve.write_double_attribute("cell_size", r.curve.cell_size);
  curve.write_int64_attribute("axial_slices", r.curve.axial_slices);
  curve.write_doubles("time", r.curve.time);
  curve.write_doubles("index", r.curve.index);
  curve.write_doubles("axial_index", r.curve.axial_index);

  auto obj = f.create_group("objectives");
  write_mixing(obj.create_group("target"), r.mixing);
  write_mixing(obj.create_group("t95"), r.mixing95);

  auto t = f.create_group("timings");
  for (const auto& d : kTimingDoubles) t.write_double_attribute(d.name, r.timings.*d.member);
  for (const auto& c : kTimingCounts) t.write_int64_attribute(c.name, r.timings.*c.member);
  // Version 3 on, and only when known.
  if (version >= 3 && r.timings.settle_at_rest >= 0)
    t.write_int64_attribute("settle_at_rest", r.timings.settle_at_rest);

  if (r.axial.present) write_axial(f.create_group("axial"), r.axial);
}

// The record's digest: write_all's calls, each hashed in order as its kind, its group
// path and name, and its value's bytes (native byte order; every platform tumbler builds
// on is little-endian), each length-prefixed so that no two different records give the
// same byte stream. Written as the root attribute "digest" (16 hex digits) beside the
// values; a reader recomputes it from the values it read, so a value damaged after it
// was written (a flipped bit, an edited number) makes the file corrupt instead of trusted.
class DigestSink {
 public:
  DigestSink(std::uint64_t* h, std::string path) : h_(h), path_(std::move(path)) {}
  DigestSink create_group(const std::string& name) { return DigestSink(h_, path_ + name + "/"); }
  void write_string_attribute(const std::string& name, const std::string& v) { item('s', name, v); }
  void write_double_attribute(const std::string& name, double v) { item('d', name, bytes_of(&v, 1)); }
  void write_int64_attribute(const std::string& name, std::int64_t v) { item('i', name, bytes_of(&v, 1)); }
  void write_doubles(const std::string& name, const std::vector<double>& v) {
    item('D', name, bytes_of(v.data(), v.size()));
  }
  void write_int64s(const std::string& name, const std::vector<std::int64_t>& v) {
    item('I', name, bytes_of(v.data(), v.size()));
  }

 private:
  template <class T>
  static std::string_view bytes_of(const T* p, std::size_t n) {
    return {reinterpret_cast<const char*>(p), n * sizeof(T)};
  }
  void piece(std::string_view b) {
    const std::uint64_t size = b.size();
    *h_ = fnv1a_64(bytes_of(&size, 1), *h_);
    *h_ = fnv1a_64(b, *h_);
  }
  void item(char kind, const std::string& name, std::string_view value) {
    piece(std::string_view(&kind, 1));
    piece(path_ + name);
    piece(value);
  }
  std::uint64_t* h_;
  std::string path_;
};

}  // namespace

std::string result_digest(const RunResult& r, std::int64_t schema_version) {
  std::uint64_t h = kFnv1aBasis;
  DigestSink sink(&h, "/");
  write_all(sink, r, schema_version);
  return hex16(h);
}

namespace {

// Every record writer goes through this: the values, then their digest.
void write_all_with_digest(h5::File& f, const RunResult& r) {
  write_all(f, r);
  f.write_string_attribute("digest", result_digest(r, kResultSchemaVersion));
}

RunResult read_all(const h5::File& f, const std::string& path) {
  auto corrupt = [&](const std::string& what) {
    return CorruptResult("result file '" + path + "': " + what);
  };
  // The schema first: a foreign HDF5 file is named as such, not as "missing curve".
  if (!f.has_attribute("schema")) throw corrupt("no 'schema' attribute (not a tumbler result)");
  const std::string schema = f.read_string_attribute("schema");
  if (schema != kResultSchema)
    throw corrupt("schema is '" + schema + "', expected '" + kResultSchema + "'");
  if (!f.has_attribute("schema_version")) throw corrupt("no 'schema_version' attribute");
  const std::int64_t version = f.read_int64_attribute("schema_version");
  if (version < 1 || version > kResultSchemaVersion)
    throw corrupt("schema_version " + std::to_string(version) + " is not supported (expected 1 to " +
                  std::to_string(kResultSchemaVersion) + ")");

  RunResult r;
  r.scene_json = f.read_string_attribute("scene_json");
  r.particle_count = f.read_int64_attribute("particle_count");
  if (r.particle_count < 0) throw corrupt("negative particle_count");
  const std::string status = f.read_string_attribute("status");
  try {
    r.status = run_status_from_string(status);
  } catch (const std::invalid_argument&) {
    throw corrupt("unknown status '" + status + "'");
  }
  r.message = f.read_string_attribute("message");
  r.neighbour_rebuilds = f.read_int64_attribute("neighbour_rebuilds");
  r.final_kinetic_energy = f.read_double_attribute("final_kinetic_energy");
  for (const auto& p : kProvenanceStrings) r.provenance.*p.member = f.read_string_attribute(p.name);
  r.provenance.physics_version = static_cast<int>(f.read_int64_attribute("physics_version"));

  const h5::Group curve = f.open_group("curve");
  r.curve.cell_size = curve.read_double_attribute("cell_size");
  r.curve.axial_slices = static_cast<int>(curve.read_int64_attribute("axial_slices"));
  r.curve.time = curve.read_doubles("time");
  r.curve.index = curve.read_doubles("index");
  r.curve.axial_index = curve.read_doubles("axial_index");
  try {
    check_curve(r.curve);
  } catch (const std::invalid_argument& e) {
    throw corrupt(e.what());
  }

  const h5::Group obj = f.open_group("objectives");
  r.mixing = read_mixing(obj.open_group("target"));
  r.mixing95 = read_mixing(obj.open_group("t95"));

  const h5::Group t = f.open_group("timings");
  for (const auto& d : kTimingDoubles) r.timings.*d.member = t.read_double_attribute(d.name);
  for (const auto& c : kTimingCounts) r.timings.*c.member = t.read_int64_attribute(c.name);
  // Version 3 on, and optional there: absent when not known.
  if (version >= 3 && t.has_attribute("settle_at_rest")) {
    const std::int64_t v = t.read_int64_attribute("settle_at_rest");
    if (v < 0 || v > 1) {
      throw corrupt("/timings settle_at_rest is " + std::to_string(v) + ", expected 1 or 0");
    }
    r.timings.settle_at_rest = static_cast<int>(v);
  }

  // Version 1 predates the axial diagnostics; from version 2 on /axial is optional only
  // for results that have none (a hand-made RunResult), so a missing group is not corrupt.
  if (version >= 2 && f.exists("axial")) {
    const h5::Group axial = f.open_group("axial");
    r.axial = read_axial(axial);
    try {
      check_axial(r.axial);
    } catch (const std::invalid_argument& e) {
      throw corrupt(e.what());
    }
    // The totals are written for other readers and not read back into the RunResult, so
    // the digest (recomputed from what was read) does not see them: checked here instead.
    const auto& series = r.axial.series;
    if (axial.read_int64s("crossings_up") != sum(series.up[0], series.up[1]) ||
        axial.read_int64s("crossings_down") != sum(series.down[0], series.down[1]))
      throw corrupt("/axial/crossings_up or crossings_down is not the sum of the species' crossings");
  } else {
    r.axial = absent_axial();
  }
  // Records written before the digest existed have none and are trusted as before (the
  // cache keeps them). A digest is recomputed by the writer as of the record's version
  // (write_all's `version`): version 2 and 3 records are checked; version 1 predates it.
  if (version >= 2 && f.has_attribute("digest")) {
    const std::string stored = f.read_string_attribute("digest"), actual = result_digest(r, version);
    if (stored != actual)
      throw corrupt("its values do not match the digest written with them (digest " + stored +
                    ", the values give " + actual +
                    "): the file was changed or damaged after it was written");
  }
  return r;
}

// JSON has no NaN: a time that does not exist is null.
nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

}  // namespace

const char* to_string(RunStatus s) {
  switch (s) {
    case RunStatus::Ok: return "ok";
    case RunStatus::Censored: return "censored";
    case RunStatus::Unstable: return "unstable";
    case RunStatus::Failed: return "failed";
  }
  return "failed";  // unreachable for valid enumerators
}

RunStatus run_status_from_string(const std::string& s) {
  for (RunStatus v : {RunStatus::Ok, RunStatus::Censored, RunStatus::Unstable, RunStatus::Failed})
    if (s == to_string(v)) return v;
  throw std::invalid_argument("unknown run status '" + s + "'");
}

void write_result_into(h5::File& f, const RunResult& r) {
  check_curve(r.curve);
  check_axial(r.axial);
  write_all_with_digest(f, r);
}

RunResult read_result_from(const h5::File& f, const std::string& path) {
  try {
    return read_all(f, path);
  } catch (const CorruptResult&) {
    throw;
  } catch (const std::exception& e) {
    throw CorruptResult("result file '" + path + "': " + e.what());
  }
}

bool write_result(const std::string& path, const RunResult& r, bool replace) {
  check_curve(r.curve);
  check_axial(r.axial);
  auto held = h5::lock();
  h5::File f = h5::File::create_in_memory(path);
  write_all_with_digest(f, r);
  return f.write_atomically(path, replace);
}

RunResult read_result(const std::string& path) {
  auto held = h5::lock();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    const bool exists = std::filesystem::exists(path, ec);
    throw CorruptResult("result file '" + path + "': " +
                        (exists ? "not a regular file" : "no such file"));
  }
  // A record this process may not read (another user's, in a shared cache) is not
  // corrupt: it must not be quarantined or evaluated over, so it stops the command.
  const std::string unreadable = h5::unreadable_reason(path);
  if (!unreadable.empty()) {
    throw engine::InputError(path, "",
                             "expected a cache record this user can read, but opening it failed (" +
                                 unreadable +
                                 "); it was not judged corrupt and was left as it is: give this "
                                 "user read access to it (or use another --cache)");
  }
  if (!h5::is_hdf5(path)) throw CorruptResult("result file '" + path + "': not an HDF5 file");
  try {
    h5::File f = h5::File::open_sealed_read_only(path);
    RunResult r = read_all(f, path);
    f.close();
    return r;
  } catch (const CorruptResult&) {
    throw;
  } catch (const std::exception& e) {
    // Hdf5Error (truncated, missing dataset or attribute, wrong type), or bad_alloc from a
    // damaged extent: all mean the file cannot be trusted.
    throw CorruptResult("result file '" + path + "': " + e.what());
  }
}

nlohmann::json summary_json(const RunResult& r) {
  using nlohmann::json;
  // t90 is the objective at the scene's target (0.9 unless the scene says otherwise; the
  // "target" key tells which); the t95 block is the 0.95 objective.
  const MixingTime& m = r.mixing;
  const MixingTime& m95 = r.mixing95;
  json objectives = {
      {"target", m.target},
      {"t90_raw_s", number(m.t_raw)},
      {"t90_raw_revolutions", number(m.t_raw_revolutions)},
      {"t90_fit_s", number(m.t_fit)},
      {"t90_fit_revolutions", number(m.t_fit_revolutions)},
      {"reached", m.reached},
      {"fit_ok", m.fit_ok},
      // The fit's parameters only where it succeeded: a k of 0 would read as no mixing.
      {"k", m.fit_ok ? number(m.k) : json(nullptr)},
      {"m0", m.fit_ok ? number(m.m0) : json(nullptr)},
      {"t0", m.fit_ok ? number(m.t0) : json(nullptr)},
      {"fit_rms", m.fit_ok ? number(m.fit_rms) : json(nullptr)},
      {"censored", m.censored},
      {"t95_target", m95.target},
      {"t95_raw_s", number(m95.t_raw)},
      {"t95_raw_revolutions", number(m95.t_raw_revolutions)},
      {"t95_fit_s", number(m95.t_fit)},
      {"t95_fit_revolutions", number(m95.t_fit_revolutions)},
      {"t95_reached", m95.reached},
      {"t95_fit_ok", m95.fit_ok},
      {"t95_censored", m95.censored},
  };
  // The axial diagnostics (null for a record written before them).
  json axial;
  if (r.axial.present) {
    axial = json::object();
    const auto& s = r.axial.series;
    axial["convective_share"] = number(r.axial.convective_share);
    axial["convective_share_until_s"] = number(r.axial.share_until);
    for (int sp = 0; sp < 2; ++sp) {
      const std::string x = kSpeciesSuffix[sp];
      std::int64_t up = 0, down = 0;
      for (std::size_t k = 0; k < s.time.size(); ++k) {
        up += s.up[sp][k];
        down += s.down[sp][k];
      }
      axial["D" + x + "_m2_per_s"] = number(r.axial.dispersion[sp].D);
      axial["D" + x + "_se_m2_per_s"] = number(r.axial.dispersion[sp].D_se);
      axial["crossings_up" + x] = up;
      axial["crossings_down" + x] = down;
    }
  }
  // SPEC §4: both time-step criteria of the scene, beside its step (null where the stored
  // scene does not read as one of this version's).
  json time_step;
  try {
    const engine::Scene scene = engine::scene_from_json(json::parse(r.scene_json), "result");
    const engine::TimeStepCriteria c = engine::time_step_criteria(scene);
    time_step = {{"dt_s", scene.time.dt}, {"dt_rayleigh_s", c.rayleigh}, {"dt_hertz_s", c.hertz}};
  } catch (const std::exception&) {
  }
  const Timings& t = r.timings;
  const Provenance& p = r.provenance;
  return json{
      {"status", to_string(r.status)},
      {"message", r.message},
      {"objectives", objectives},
      {"time_step", time_step},
      {"particle_count", r.particle_count},
      {"curve_points", r.curve.time.size()},
      {"steps", {{"settle", t.settle_steps},
                 {"mixing", t.mixing_steps},
                 {"total", t.settle_steps + t.mixing_steps}}},
      {"simulated_seconds", {{"settle", number(t.settle_simulated)},
                             {"mixing", number(t.mixing_simulated)}}},
      {"wall_seconds", {{"settle", number(t.settle_wall)},
                        {"mixing", number(t.mixing_wall)},
                        {"total", number(t.total_wall)}}},
      {"particle_steps_per_second", number(t.particle_steps_per_second)},
      {"settled_at_rest", t.settle_at_rest < 0 ? json(nullptr) : json(t.settle_at_rest == 1)},
      {"neighbour_rebuilds", r.neighbour_rebuilds},
      {"final_kinetic_energy", number(r.final_kinetic_energy)},
      {"axial", axial},
      {"provenance", {{"tumbler_version", p.tumbler_version},
                      {"git_commit", p.git_commit},
                      {"physics_version", p.physics_version},
                      {"backend", p.backend},
                      {"device", p.device},
                      {"host", p.host},
                      {"started_utc", p.started_utc},
                      {"finished_utc", p.finished_utc}}},
  };
}

}  // namespace study
