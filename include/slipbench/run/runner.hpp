// The parallel study runner (`slipbench run`) and the file operations built
// on it (replay, merge).
//
// Algorithm of run_study:
//   indices  = { i < total_runs : i mod N = I }            (--shard I/N)
//   done     = rows of an existing results file and of <out>.journal (--resume)
//   parallel_for over indices − done on a TBB arena of T threads:
//       scenario_for(study, i) → simulate → row        (a failure is the row's outcome)
//       the row is queued to one writer thread that appends it to the journal
//   finally: rows of the journal, sorted by index, streamed into <out> (temporary
//   file + rename); the study.trajectories worst runs are re-simulated (runs are
//   pure functions of (study, seed, i)) and stored; the journal is removed.
// Memory is flat in the number of runs: rows live in a bounded queue and on
// disk; only (index, offset, rank keys) are kept per run for the final sort.
// RunOptions::stop (SIGINT/SIGTERM in the CLI, Ctrl-C in Python) stops the
// scheduling of new runs; the runs done are written.
//
// Thread-safety: run_study and the file operations below block the calling
// thread until done and keep no state between calls. A study runs on its
// own oneTBB arena of RunOptions::threads threads plus one writer thread.
// Calls for different outputs may run concurrently; never two on one output
// (while a study runs, its journal's flock(2) makes a second one on the same
// output fail with InputError, where the file system supports flock). The
// Study and options are only read, and only during the call.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "slipbench/io/results_file.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// A request to stop a study: shared by copies, so the caller keeps one and
/// hands another to the engine (RunOptions::stop). The engine stops
/// scheduling new runs once it is set; the runs done are written, the journal
/// kept for --resume. Setting it is a lock-free atomic store, safe from a
/// signal handler (the CLI's SIGINT/SIGTERM) and from any thread (the Python
/// bindings' Ctrl-C watcher). A default-constructed token has its own flag.
class StopToken {
 public:
  StopToken() : flag_(std::make_shared<std::atomic<bool>>(false)) {}
  void request_stop() const { flag_->store(true); }
  bool stop_requested() const { return flag_->load(); }
  /// The flag itself, for a signal handler (lives as long as a copy does).
  std::atomic<bool>* flag() const { return flag_.get(); }

 private:
  std::shared_ptr<std::atomic<bool>> flag_;
};

/// How a study is run (the CLI's run options, docs/INTERFACE.md 2.3).
struct RunOptions {
  std::string out;  ///< the results file
  /// Files the command read (the study file): the output, its journal and
  /// temporaries may never be one of them (README "File safety").
  std::vector<std::string> inputs;
  int threads = 0;  ///< 0: all cores; must be ≥ 0
  /// Shard I/N: only runs with index % N == I. Requires 0 ≤ shard_i <
  /// shard_n (not checked here: the CLI and the bindings check it).
  int shard_i = 0, shard_n = 1;
  bool resume = false;
  bool force = false;
  bool progress = false;  ///< a live progress line on stderr
  StopToken stop;         ///< set it to stop the study (see StopToken)
  /// Test seam: called in the worker before run i is computed. An exception
  /// from it stands for a bug of ours inside the pool: the study stops with
  /// the message, the finished runs kept in the journal for --resume.
  std::function<void(long)> before_run;
};

/// What run_study, falsify or estimate did.
struct RunSummary {
  long planned = 0;   ///< runs of this shard
  long already = 0;   ///< found done (resume)
  long computed = 0;  ///< run now
  long failed = 0;    ///< outcome != ok among all rows written
  long written = 0;   ///< rows in the output file
  bool interrupted = false;
  double wall_seconds = 0;
  std::vector<std::string> warnings;  ///< e.g. the journal had to be re-created
};

/// Runs the study into opt.out (algorithm above). Throws InputError (bad
/// options, an existing output without force/resume, a foreign journal or
/// results file), IoError (I/O; the finished runs are kept in the journal,
/// the message says so) and std::runtime_error for a bug of ours inside the
/// pool (the same guarantee; exit 4).
RunSummary run_study(const Study& study, const RunOptions& opt);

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

namespace slipbench {

/// Stability boundary of one key (issue "Studies" 2): bisection on the
/// outcome of single runs with every other key fixed.
struct BoundaryOptions {
  std::string key = "contact.eps";
  double lo = 1e-9, hi = 1.0;
  bool log = true;        ///< bisect in log space (geometric midpoints)
  double rel_tol = 0.02;  ///< stop when hi/lo − 1 (log) or (hi − lo)/hi ≤ rel_tol
  bool inside = false;    ///< criterion: ok and bound_ratio ≤ 1 (else: outcome ok)
};
/// What find_boundary found.
struct BoundaryResult {
  bool bracketed = false;  ///< the criterion holds at lo and fails at hi
  double lo = 0, hi = 0;   ///< final bracket: passes at lo, fails at hi
  std::string lo_outcome, hi_outcome;
  double hi_bound_ratio = 0, lo_bound_ratio = 0;
  int evaluations = 0;
};
/// Bisects `opt.key` over [lo, hi] for the study file's fixed scenario
/// (distributions are an InputError, as for simulate), at most 100
/// bisections plus the two ends, one simulation each on the calling thread.
/// Throws InputError for an unknown key, a bracket that is not 0 < lo < hi
/// (log) or lo < hi, or a value of the key the scenario rejects.
BoundaryResult find_boundary(const StudyFile& file, const BoundaryOptions& opt);

}  // namespace slipbench
