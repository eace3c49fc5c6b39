#pragma once
// Tidy exports of a study's evaluations (SPEC §7): one row per evaluation with full double
// precision, parameters, objectives, status, seed, fidelity, wall time and provenance, as
// CSV and as an HDF5 table, plus the mixing curves as a long CSV for the plots. In the
// CSVs a value that does not exist (NaN: the objective of an unstable or failed point, a
// mixing time never reached) is an empty cell; the HDF5 table holds NaN there.
#include <string>
#include <vector>

#include "study/evaluator.hpp"

namespace study {

struct ReportFiles {
  std::string evaluations_csv;
  std::string evaluations_h5;
  std::string curves_csv;
};

// A number as a CSV cell: full precision (%.17g); NaN (a value that does not exist) is
// an empty cell, never the text "nan" that a reader could take for a result.
std::string csv_number(double v);

// Writes DIR/evaluations.csv, DIR/evaluations.h5 and DIR/curves.csv (each atomically).
// `search` gives the optimisation search index of each evaluation (-1 for none).
ReportFiles write_report(const Study& s, const std::vector<Evaluation>& evaluations,
                         const std::vector<int>& search, const std::string& dir);

}  // namespace study
