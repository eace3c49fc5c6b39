#include "study/report.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <system_error>
#include <utility>
#include <vector>

#include "engine/scene_file.hpp"
#include "study/hdf5_file.hpp"
#include "study/result_record.hpp"

namespace study {

// A value that does not exist (the objective of an unstable point, a mixing time never
// reached) is an empty cell.
std::string csv_number(double v) {
  if (!std::isfinite(v)) return std::isnan(v) ? "" : (v > 0 ? "inf" : "-inf");
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

namespace {

std::string csv_quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += (c == '\n' || c == '\r') ? ' ' : c;
  }
  return out + "\"";
}

// A table built column by column: numeric columns also go to HDF5 as datasets, text
// columns as one JSON attribute each.
struct Table {
  std::vector<std::string> names;
  std::vector<bool> numeric;
  std::vector<std::vector<double>> numbers;
  std::vector<std::vector<std::string>> texts;
  int column(const std::string& name, bool is_numeric) {
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] == name) return static_cast<int>(i);
    }
    names.push_back(name);
    numeric.push_back(is_numeric);
    numbers.emplace_back();
    texts.emplace_back();
    return static_cast<int>(names.size()) - 1;
  }
  void put(const std::string& name, double v) { numbers[column(name, true)].push_back(v); }
  void put(const std::string& name, const std::string& v) { texts[column(name, false)].push_back(v); }
};

double scene_number(const nlohmann::json& scene, const char* pointer) {
  const nlohmann::json::json_pointer p(pointer);
  return scene.contains(p) && scene.at(p).is_number() ? scene.at(p).get<double>() : NAN;
}

}  // namespace

ReportFiles write_report(const Study& s, const std::vector<Evaluation>& evaluations,
                         const std::vector<int>& search, const std::string& dir) {
  std::filesystem::create_directories(dir);
  Table t;
  std::ostringstream curves;
  curves << "index,seed,time_s,lacey,lacey_axial\n";
  for (std::size_t i = 0; i < evaluations.size(); ++i) {
    const Evaluation& e = evaluations[i];
    const RunResult& r = e.result;
    const nlohmann::json scene = r.scene_json.empty() ? nlohmann::json::object()
                                                      : nlohmann::json::parse(r.scene_json, nullptr, false);
    t.put("index", static_cast<double>(i));
    t.put("search", i < search.size() ? static_cast<double>(search[i]) : -1.0);
    for (std::size_t p = 0; p < s.parameters.size(); ++p) {
      if (s.parameters[p].labels.empty()) {
        t.put(s.parameters[p].name, e.request.values[p]);
      } else {
        t.put(s.parameters[p].name, value_text(s.parameters[p], e.request.values[p]));
      }
    }
    t.put("seed", static_cast<double>(e.request.seed));
    t.put("status", e.evaluated ? to_string(r.status) : "not_evaluated");
    t.put("objective_name", s.objective);
    t.put("objective", e.objective);
    // A point not evaluated yet has no results: every result column is an empty cell, not
    // the zeros of a default RunResult (a mixing time of 0 s would read as instant mixing).
    const auto result = [&e](double v) { return e.evaluated ? v : NAN; };
    t.put("t90_raw_s", result(r.mixing.t_raw));
    t.put("t90_fit_s", result(r.mixing.t_fit));
    // SPEC §6: the mixing times in seconds and in revolutions of the drum.
    t.put("t90_raw_revolutions", result(r.mixing.t_raw_revolutions));
    t.put("t90_fit_revolutions", result(r.mixing.t_fit_revolutions));
    t.put("t95_raw_s", result(r.mixing95.t_raw));
    t.put("t95_fit_s", result(r.mixing95.t_fit));
    t.put("t95_raw_revolutions", result(r.mixing95.t_raw_revolutions));
    t.put("t95_fit_revolutions", result(r.mixing95.t_fit_revolutions));
    t.put("k_per_s", result(r.mixing.k));
    t.put("m0", result(r.mixing.m0));
    t.put("fit_rms", result(r.mixing.fit_rms));
    t.put("censored", result(r.mixing.censored ? 1.0 : 0.0));
    t.put("particle_count", result(static_cast<double>(r.particle_count)));
    t.put("dt_s", scene_number(scene, "/time/dt"));
  // The study's fidelity level (study/fidelity_levels.hpp); empty: the scene's own settings.
  t.put("fidelity", s.fidelity);
    // SPEC §4: both time-step criteria of every scene evaluated.
    double dt_hertz = NAN, dt_rayleigh = NAN;
    if (scene.is_object() && !scene.empty()) {
      try {
        const engine::TimeStepCriteria c = engine::time_step_criteria(engine::scene_from_json(scene, "cache"));
        dt_hertz = c.hertz;
        dt_rayleigh = c.rayleigh;
      } catch (const std::exception&) {
        // a scene from another schema: leave the criteria unknown
      }
    }
    t.put("dt_rayleigh_s", dt_rayleigh);
    t.put("dt_hertz_s", dt_hertz);
    t.put("dt_over_dt_hertz", scene_number(scene, "/time/dt") / dt_hertz);
    t.put("youngs_modulus_pa", scene_number(scene, "/particles/youngs_modulus"));
    t.put("cell_size_m", result(r.curve.cell_size));
    t.put("mixing_simulated_s", result(r.timings.mixing_simulated));
    t.put("settle_wall_s", result(r.timings.settle_wall));
    t.put("mixing_wall_s", result(r.timings.mixing_wall));
    t.put("total_wall_s", result(r.timings.total_wall));
    t.put("particle_steps_per_s", result(r.timings.particle_steps_per_second));
    t.put("cache_hit", e.cache_hit ? 1.0 : 0.0);
    t.put("cache_key", e.cache_key);
    t.put("backend", r.provenance.backend);
    t.put("device", r.provenance.device);
    t.put("host", r.provenance.host);
    t.put("git_commit", r.provenance.git_commit);
    t.put("tumbler_version", r.provenance.tumbler_version);
    t.put("physics_version", result(static_cast<double>(r.provenance.physics_version)));
    t.put("finished_utc", r.provenance.finished_utc);
    t.put("message", r.message);
    // "unstable: CAUSE at step ..." -> CAUSE, for the stability map.
    std::string cause;
    if (r.status == RunStatus::Unstable && r.message.rfind("unstable: ", 0) == 0) {
      cause = r.message.substr(10, r.message.find(" at step") - 10);
    }
    t.put("instability_cause", cause);
    // How settling ended: 1 at rest, 0 cut off at settling.max_time, empty where the record
    // does not say (schema version 2 and older).
    t.put("settled_at_rest", r.timings.settle_at_rest < 0 ? NAN : static_cast<double>(r.timings.settle_at_rest));
    // Axial diagnostics, last so that the earlier columns keep their places; NaN (an empty
    // cell) for points cached before the diagnostics existed and for unstable runs.
    const bool axial = r.axial.present;
    t.put("D_A_m2_per_s", axial ? r.axial.dispersion[0].D : NAN);
    t.put("D_B_m2_per_s", axial ? r.axial.dispersion[1].D : NAN);
    t.put("convective_share", axial ? r.axial.convective_share : NAN);
    for (std::size_t k = 0; k < r.curve.time.size(); ++k) {
      curves << i << "," << e.request.seed << "," << csv_number(r.curve.time[k]) << ","
             << csv_number(r.curve.index[k]) << ","
             << csv_number(k < r.curve.axial_index.size() ? r.curve.axial_index[k] : NAN) << "\n";
    }
  }

  std::ostringstream csv;
  for (std::size_t c = 0; c < t.names.size(); ++c) csv << (c ? "," : "") << csv_quoted(t.names[c]);
  csv << "\n";
  for (std::size_t i = 0; i < evaluations.size(); ++i) {
    for (std::size_t c = 0; c < t.names.size(); ++c) {
      csv << (c ? "," : "") << (t.numeric[c] ? csv_number(t.numbers[c][i]) : csv_quoted(t.texts[c][i]));
    }
    csv << "\n";
  }
  const std::filesystem::path d(dir);
  ReportFiles files{(d / "evaluations.csv").string(), (d / "evaluations.h5").string(),
                    (d / "curves.csv").string()};
  // All three files are written to unique temporaries first (another reporter's are never
  // touched) and renamed into place only once all are on disk, so a failure (a full disk)
  // leaves the previous report whole rather than a mix of old and new files. The table's
  // HDF5 file is built in memory (h5::File::create_in_memory).
  std::vector<unsigned char> image;
  {
    const auto guard = h5::lock();
    h5::File f = h5::File::create_in_memory(files.evaluations_h5);
    f.write_string_attribute("schema", "tumbler-evaluations");
    f.write_string_attribute("study", s.name);
    f.write_string_attribute("columns", nlohmann::json(t.names).dump());
    h5::Group g = f.create_group("table");
    for (std::size_t c = 0; c < t.names.size(); ++c) {
      // Column names such as "L_b/L" hold a slash, which HDF5 reads as a path.
      std::string name = t.names[c];
      for (char& ch : name) ch = ch == '/' ? '_' : ch;
      if (t.numeric[c]) {
        g.write_doubles(name, t.numbers[c]);
      } else {
        g.write_string_attribute(name, nlohmann::json(t.texts[c]).dump());
      }
    }
    image = f.image_and_close();
  }
  const std::string csv_text = csv.str(), curves_text = curves.str();
  std::vector<std::pair<std::string, std::string>> staged;  // temporary, final name
  try {
    staged.emplace_back(write_temporary(files.evaluations_csv, csv_text.data(), csv_text.size()),
                        files.evaluations_csv);
    staged.emplace_back(write_temporary(files.curves_csv, curves_text.data(), curves_text.size()),
                        files.curves_csv);
    staged.emplace_back(write_temporary(files.evaluations_h5, image.data(), image.size()), files.evaluations_h5);
    for (auto& [tmp, final_name] : staged) {
      rename_file(tmp, final_name);
      tmp.clear();  // renamed: nothing to remove
    }
  } catch (...) {
    for (const auto& [tmp, final_name] : staged) {
      std::error_code ec;
      if (!tmp.empty()) std::filesystem::remove(tmp, ec);
    }
    throw;
  }
  fsync_parent_dir(files.evaluations_h5);
  return files;
}

}  // namespace study
