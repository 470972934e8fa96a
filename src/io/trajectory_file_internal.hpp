// The trajectory group shared by trajectory files and the /trajectories/run_K
// groups of results files (internal to src/io; the public part is
// include/slipbench/io/trajectory_file.hpp).
#pragma once

#include "slipbench/io/trajectory_file.hpp"

namespace H5 {
class Group;
}

namespace slipbench {

/// Writes the trajectory datasets (kTrajectoryColumns, chunked with
/// Fletcher-32) and the record attributes into `g`. Throws H5::Exception;
/// the callers turn it into IoError.
void write_trajectory_group(H5::Group& g, const Trajectory& traj, const RunFields& fields);

}  // namespace slipbench
