#pragma once
// Result files: one RunResult per HDF5 file (DIR/result.h5 of `tumbler run`, and each entry
// of the point cache results/cache/<hash>.h5), plus the summary.json digest.
//
// Layout, schema "tumbler-result" version 3 (bump kResultSchemaVersion on any change an
// older reader would misread, its digest included; readers accept versions 1 to
// kResultSchemaVersion and reject newer ones). Version 2 is version 3 without /timings
// settle_at_rest (it reads back as -1, not known); version 1 is version 2 without /axial;
// it reads back with RunResult::axial.present false and NaN axial scalars (cached points
// written before either existed keep their cache key and stay valid; a version 2 record's
// digest is checked as version 2 wrote it, a version 1 record's not at all):
//
//   /                      attributes
//     schema               string  "tumbler-result"
//     schema_version       int64   3
//     scene_json           string  canonical resolved scene (the cache key's source)
//     particle_count       int64
//     status               string  "ok" | "censored" | "unstable" | "failed"
//     message              string
//     neighbour_rebuilds   int64
//     final_kinetic_energy double  [J]
//     tumbler_version, git_commit, backend, device, host,
//     started_utc, finished_utc          string  (Provenance)
//     physics_version      int64   (Provenance)
//   /curve                 attributes cell_size (double [m]), axial_slices (int64)
//     time, index, axial_index           1-D double datasets of equal length
//                                        (axial_index may be empty)
//   /objectives/target     MixingTime at the scene's target (RunResult::mixing)
//   /objectives/t95        MixingTime at 0.95 (RunResult::mixing95)
//                          attributes, one per field: target, t_raw, t_fit, k, m0, t0,
//                          fit_rms, t_raw_revolutions, t_fit_revolutions (double);
//                          reached, fit_ok, censored (int64 0/1)
//   /timings               attributes, one per Timings field: settle_simulated,
//                          settle_wall, mixing_simulated, mixing_wall, total_wall,
//                          particle_steps_per_second (double); settle_steps,
//                          mixing_steps (int64)
//   /axial                 (version 2, when RunResult::axial.present) the axial transport
//                          diagnostics (objectives/axial_transport.hpp), one entry per
//                          Lacey sample:
//     time                           1-D double [s]
//     crossings_up, crossings_down   1-D int64: mid-plane crossings towards +z / -z in the
//                                    interval ending at each sample, both species (entry 0
//                                    is 0); _A and _B: per species
//     mean_z_A, mean_z_B             1-D double [m]: mean axial position of each species
//     var_z_A, var_z_B               1-D double [m^2]: variance of the species' positions
//     disp_var_A, disp_var_B         1-D double [m^2]: variance of the interior particles'
//                                    displacements since the first sample (D's fit)
//                          attributes: drum_length, convective_share,
//                          convective_share_until (double); per species X in {A, B}:
//                          D_X, D_X_se, D_X_sigma0_2, D_X_t_end (double), D_X_points,
//                          D_X_ok, count_X, interior_X (int64), D_X_note (string)
//
// NaN doubles (t_raw when never reached, a failed fit) are stored as IEEE NaN and read
// back as NaN.
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "study/run_result.hpp"

namespace study {

namespace h5 {
class File;
}

inline constexpr const char* kResultSchema = "tumbler-result";
inline constexpr int kResultSchemaVersion = 3;

// A result file that cannot be trusted: missing, truncated, not HDF5, another schema or
// version, or lacking a field. The message names the file and what is wrong; the cache
// reports such a file and evaluates the point again.
class CorruptResult : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Atomic: builds the file in memory (h5::File::create_in_memory), writes it to
// path + ".tmp.<pid>.<random>" in the same directory, fsyncs it, then renames it over
// `path` (h5::File::write_atomically). A crash leaves either the old file or the new
// one at `path` (at worst a stray temporary), never a half-written result. Throws
// Hdf5Error / std::system_error (the temporary is removed) or std::invalid_argument for an
// inconsistent curve. With replace false a file already at `path` is kept and nothing is
// written (false returned; rename_file_unless_present).
bool write_result(const std::string& path, const RunResult& r, bool replace = true);

// Reads a whole record or throws CorruptResult; never returns a partial record.
RunResult read_result(const std::string& path);

// The same record into / from the root of an open file, for files that carry more than a
// result (study/checkpoint). The caller holds h5::lock(); read_result_from throws
// CorruptResult naming `path`.
void write_result_into(h5::File& f, const RunResult& r);
RunResult read_result_from(const h5::File& f, const std::string& path);

// The root attribute "digest" of a record of that schema version holding r (16 hex digits
// of FNV-1a over every value the writer puts in the record, in order): what the reader
// compares with the stored one.
std::string result_digest(const RunResult& r, std::int64_t schema_version);

// "ok", "censored", "unstable", "failed"; run_status_from_string throws
// std::invalid_argument on anything else.
RunStatus run_status_from_string(const std::string& s);

// The content of summary.json: objectives, counts, speed, status and provenance.
// Non-finite numbers (NaN times of a run that never mixed) become null.
nlohmann::json summary_json(const RunResult& r);

}  // namespace study
