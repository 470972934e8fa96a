// The trajectory file of docs/INTERFACE.md:
//   /trajectory/{t, x1, ..., y2}   one-dimensional float64 datasets on the output grid
//   /trajectory attributes         the run's /runs fields (metrics and every study key)
//   /study                         the study text as run
//   /  attributes                  format = "slipbench-trajectory", format_version,
//   slipbench_version
// The file is written through an AtomicOutput (file_safety.hpp): a private
// temporary beside the target, renamed into place, so a failure never leaves
// a partial file and nothing is written through a link or onto a device.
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
/// index, every study key (section.key) and every metric of `rec`.
RunFields run_fields(long index, const Scenario& sc, const RunRecord& rec);

/// Writes a trajectory file. An existing `path` is replaced only if
/// `replace` (and only if it is a regular file). Throws IoError, or
/// InputError for an existing output without `replace`.
void write_trajectory_file(const std::string& path, const Trajectory& traj, const RunFields& fields,
                           const std::string& study_text, bool replace);

}  // namespace slipbench
namespace H5 {
class Group;
}
namespace slipbench {
/// Writes the trajectory datasets and the record attributes into `g` (shared
/// by trajectory files and /trajectories/run_K of results files).
void write_trajectory_group(H5::Group& g, const Trajectory& traj, const RunFields& fields);

}  // namespace slipbench
