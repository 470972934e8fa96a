// The types every study command shares (`run`, `falsify`, `estimate` and any
// registered strategy, strategy.hpp): how a study is run (RunOptions, with
// its StopToken) and what the driver did (RunSummary). Plain data: no
// function here touches a file.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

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

/// Where a study is (RunOptions::on_progress, the progress line).
struct Progress {
  long done = 0;       ///< runs done, those found done by --resume included
  long planned = 0;    ///< runs of this shard (an adaptive strategy's: an upper bound)
  long failed = 0;     ///< of the runs computed now, those not ok
  double elapsed = 0;  ///< wall seconds since the engine started
  double rate = 0;     ///< runs computed now per wall second
  std::string status;  ///< the strategy's status (Strategy::status), may be empty
  bool final = false;  ///< the last call: the study ended (done == planned unless stopped)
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
  bool progress = false;  ///< a live progress line on stderr (\r-updated: a terminal's)
  /// > 0: one full progress line on stderr every progress_every wall seconds
  /// (for a log: a pipe, a cluster job's output); 0: none. Independent of
  /// `progress` (the CLI sets one or the other).
  double progress_every = 0;
  /// Called with the study's progress on the engine's writer thread (never a
  /// worker of the pool) at most every 100 ms while runs finish, and once at
  /// the end with final = true. It must be quick and must not throw; to stop
  /// the study it requests `stop`. Empty: not called.
  std::function<void(const Progress&)> on_progress;
  StopToken stop;  ///< set it to stop the study (see StopToken)
  /// > 0: the runs are computed by this many worker processes (`slipbench
  /// worker`, docs/INTERFACE.md 2.12), each started by `/bin/sh -c
  /// worker_cmd` with a socket as its stdin and stdout; `threads` then only
  /// re-simulates the stored trajectories here. The results are the same
  /// bytes as with 0 (timing fields apart), whatever the count and whichever
  /// worker is lost (its runs are computed again). 0: this process's threads.
  int workers = 0;
  /// The command that starts one worker, e.g. "srun -n1 -c4 --exclusive
  /// slipbench worker" inside a SLURM allocation; required if workers > 0
  /// (the CLI's default: this binary's own `worker`).
  std::string worker_cmd;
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

}  // namespace slipbench
