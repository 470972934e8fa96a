// Operations on results files that re-run stored runs: `slipbench replay`
// (one run again, bit for bit, compared with its stored row), `merge` (shard
// files into one) and the study a results file was made from.
//
// Runs are pure functions of (study text, seed, index, u) (engine.hpp's
// contract), so a stored run is made again exactly; any difference is a
// reproducibility failure and replay says which fields differ.
// Thread-safety: each call blocks and keeps no state; calls on different
// outputs may run concurrently.
#pragma once

#include <string>
#include <vector>

#include "slipbench/io/results_file.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// Run K of a results file as replay makes it again: the study, the stored
/// row (empty if the file holds none) and the point u of the unit cube the
/// run was made at (its u.<key> columns, else the sampler's point). Reads
/// and checks the whole /runs table. Throws InputError (K not a run of the
/// study, an adaptive file without K's row, a damaged file) / IoError.
struct StoredRun {
  Study study;
  std::vector<unsigned char> row;
  std::vector<double> u;
};
StoredRun stored_run(const ResultsReader& r, const std::string& path, long k);

/// What replay_run found.
struct ReplayResult {
  Outcome outcome = Outcome::kOk;
  bool stored = false;                 ///< the file holds run K's row
  std::vector<std::string> differing;  ///< fields (timing excluded) that differ from it
  /// The largest relative difference among the differing numeric fields.
  double largest_rel_diff = 0;
  std::string file_version;  ///< the slipbench version that wrote the file
  /// False if that version computes runs with other rounding than this one
  /// (another numerics epoch: differences at rounding level are expected).
  bool same_numerics = true;
};
/// Re-simulates run K of a results file into a trajectory file and compares
/// its record with the stored row, if any (runs are pure functions of the
/// study, so any difference is a reproducibility failure). Reads and checks
/// the whole /runs table first. Throws InputError (K not a run of the study,
/// damaged file) / IoError.
/// An existing `out` is replaced only with `force`; never the results file.
ReplayResult replay_run(const std::string& results, long k, const std::string& out,
                        bool force = false);

/// Merges shard files into `out` (same study, seed; no index twice) and
/// returns the number of rows written; the worst runs' trajectories are
/// re-simulated if the merged file is complete. An existing `out` is
/// replaced only with `force`; never one of the shards. Throws InputError
/// (no shards, shards of different studies, strategies or formats, an index
/// twice) / IoError.
long merge_results(const std::string& out, const std::vector<std::string>& shards, bool force);

/// Rebuilds a study from a results file's /study text (`path` names the
/// file in messages). A file written before 0.4 is given sim.jacobian = fd,
/// the method its runs used. Throws InputError if /study is not a valid
/// study or its seed differs from the file's seed attribute.
Study study_from_results(const ResultsReader& r, const std::string& path);

}  // namespace slipbench
