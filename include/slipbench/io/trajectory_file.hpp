// The trajectory file of docs/INTERFACE.md section 5:
//   /trajectory/{t, x1, ..., y2}   one-dimensional float64 datasets on the output grid
//   /trajectory attributes         the run's /runs fields (metrics and every study key)
//   /study                         the study text as run
//   /  attributes                  format = "slipbench-trajectory", format_version,
//   slipbench_version
// The file is written through an AtomicOutput (src/util/file_safety.hpp): a
// private temporary beside the target, renamed into place, so a failure never
// leaves a partial file and nothing is written through a link or onto a
// device. The library has no C++ reader of it: Python reads it with h5py
// (slipbench.read_trajectory, docs/INTERFACE.md section 8).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/scenario.hpp"

namespace slipbench {

/// A run's fields as in /runs: name → number, and name → text.
struct RunFields {
  std::vector<std::pair<std::string, double>> numbers;
  std::vector<std::pair<std::string, std::string>> texts;
};
/// index, every study key (section.key) and every metric of `rec`, named as
/// the /runs fields (docs/INTERFACE.md 4.3; booleans as 0 or 1, counts as
/// doubles). Pure function.
RunFields run_fields(long index, const Scenario& sc, const RunRecord& rec);

class RowSchema;
/// Packs run `index` into `row`, a row of `schema` (whose fields begin with
/// RowSchema::standard()'s; the others are zeroed): the bytes
/// schema.pack(run_fields(index, sc, rec), row) gives, through field sources
/// bound once by name (the per-run path: no name lookup, no field names
/// made). Throws InputError for a word longer than its field, as pack.
void pack_run(const RowSchema& schema, long index, const Scenario& sc, const RunRecord& rec,
              unsigned char* row);

/// Writes a trajectory file (`traj` from simulate(), `fields` from
/// run_fields(), `study_text` stored as /study). An existing `path` is
/// replaced only if `replace` (and only if it is a regular file). Throws
/// IoError (unwritable, disk full), or InputError for an existing output
/// without `replace`.
void write_trajectory_file(const std::string& path, const Trajectory& traj, const RunFields& fields,
                           const std::string& study_text, bool replace);

}  // namespace slipbench
