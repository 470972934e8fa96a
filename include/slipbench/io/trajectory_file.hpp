// The trajectory file of INTERFACE.md:
//   /trajectory/{t, x1, ..., y2}   one-dimensional float64 datasets on the output grid
//   /trajectory attributes         the run's /runs fields (metrics and every study key)
//   /study                         the study text as run
//   /  attributes                  format = "slipbench-trajectory", format_version,
//   slipbench_version
// The file is written to a temporary name beside the target and renamed into
// place, so a failure never leaves a partial file. Throws IoError.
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

void write_trajectory_file(const std::string& path, const Trajectory& traj, const RunFields& fields,
                           const std::string& study_text);

}  // namespace slipbench
namespace H5 {
class Group;
}
namespace slipbench {
/// Writes the trajectory datasets and the record attributes into `g` (shared
/// by trajectory files and /trajectories/run_K of results files).
void write_trajectory_group(H5::Group& g, const Trajectory& traj, const RunFields& fields);

/// Fails early (IoError) if `path` cannot be created: the directory is
/// missing or not writable. Leaves nothing behind.
void check_writable(const std::string& path);

}  // namespace slipbench
