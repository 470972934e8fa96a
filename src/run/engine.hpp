// The evaluation engine shared by every strategy (issue "Adaptive studies" 1):
// `run` (the fixed samplers), `falsify` and `estimate`.
//
//   strategy ──proposals (index, u, its own columns)──▶ Engine::evaluate
//       ▲                                                  │ oneTBB arena of T threads:
//       └────────────── rows, in proposal order ◀──────────┤ scenario_at(study, index, u)
//                                                          │ → simulate → row
//                                                          └ one writer thread journals
//                                                            each finished row
//   Engine::finish: the journal's rows, sorted by index, into the results file
//   (+ the worst runs' trajectories, re-simulated from their stored u, and the
//   strategy's own datasets), renamed into place; the journal removed.
//
// Contract:
//  * An evaluation is a pure function of (study text, seed, index, u): never
//    of thread count, shard, resume or the order runs finish in.
//  * Every finished evaluation is in the journal before evaluate() returns
//    it, so a kill -9 loses at most the runs in flight. On --resume the
//    journal (and an earlier results file of the same study and strategy)
//    are read back: a proposal whose index is already done gets its stored
//    row instead of a new run, after checking that the stored u is the one
//    proposed bit for bit (else the journal belongs to another search and
//    the run stops). A deterministic strategy therefore replays its past
//    and continues identically.
//  * A failure of a simulation is an outcome in its row. Anything else
//    thrown inside the pool (a bug of ours) stops the evaluation: evaluate()
//    throws std::runtime_error naming the run, the journal kept (exit 4).
//  * RunOptions::stop (SIGINT/SIGTERM in the CLI) stop the scheduling of new runs;
//    evaluate() returns false and finish() writes what is done.
// Memory: the proposals and rows of one evaluate() call (one block with
// evaluate_blocks) and 16 bytes per finished run.
// Threads: RunOptions::threads, at most the cores the process may use
// (worker_threads: a larger request is cut, with a warning).
// Not thread-safe: one thread drives an Engine.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "io/results_file_internal.hpp"
#include "run/stored_runs.hpp"
#include "slipbench/io/results_file.hpp"
#include "slipbench/run/engine_types.hpp"
#include "slipbench/run/strategy.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// The fields of run `index` at point `u` (run_fields of the scenario and its
/// record). A scenario the keys reject is the outcome invalid_scenario, an
/// integrator's own failure (IntegratorError) integrator_failure; any other
/// exception propagates (a bug, not a result).
RunFields evaluate_fields(const Study& study, long index, const std::vector<double>& u,
                          Trajectory* traj = nullptr);
/// The same run packed into `row` of `schema` (pack_run: the bytes
/// schema.pack(evaluate_fields(...)) gives, without making the fields).
void evaluate_row(const Study& study, long index, const std::vector<double>& u,
                  const RowSchema& schema, unsigned char* row);

/// A run as the stored-run choice sees it; `pos` locates its row (a journal
/// record, a table row) for the caller, `rank` is its place in the file's
/// rule (rank_key of its row, run/stored_runs.hpp).
struct RunRef {
  long index;
  long pos;
  bool ok;
  RunRank rank;
};

/// Adds the `count` (−1: study.trajectories) runs of `refs` that the file's
/// rule ranks first, never two near-duplicates (choose_stored,
/// run/stored_runs.hpp), to `w`, re-simulated from their points u_of(run) on
/// `threads` threads (0: all cores), and records their order (worst first)
/// and `rule` on /trajectories (ResultsWriter::set_stored_order).
void add_worst_trajectories(ResultsWriter& w, const Study& study, const std::vector<RunRef>& refs,
                            int threads,
                            const std::function<std::vector<double>(const RunRef&)>& u_of,
                            const std::string& rule, long count = -1);

/// Adds the trajectories of `runs` (a strategy's own choice, Strategy::keep)
/// in the order given, with the rule "named".
void add_named_trajectories(ResultsWriter& w, const Study& study, const std::vector<RunRef>& runs,
                            int threads,
                            const std::function<std::vector<double>(const RunRef&)>& u_of);

/// True if the file's runs were computed before the key sim.jacobian existed
/// (no such field, or its first row leaves it empty): with the
/// finite-difference Jacobian, then the only method. Replay and merge then
/// recompute them with sim.jacobian = fd; --resume refuses such a file.
bool computed_with_fd_before_0_4(const ResultsReader& r);

/// The worker threads a request of `requested` gives: 0 (or less) all the
/// cores this process may use (its affinity mask), a larger request than
/// that the cores, with a line in `warnings` (if given) saying so.
int worker_threads(int requested, std::vector<std::string>* warnings);

class Engine {
 public:
  /// The positions evaluate_blocks evaluates at once: its memory bound.
  static constexpr long kBlockPositions = 4096;

  /// Opens the evaluation of `study` into opt.out for the strategy named
  /// `strategy` ("sample", or e.g. "falsify cmaes envelope_ratio max 300":
  /// a study's journal and results file belong to one strategy text, and
  /// --resume with another is refused), with the strategy's own float64
  /// /runs columns `columns` after the standard fields and the u.<key>
  /// coordinates. `planned` is the number of evaluations the strategy may
  /// make (runs_planned; indices are below it). Checks the output (file
  /// safety), reads back a journal and (--resume) an earlier results file.
  /// Throws InputError / IoError.
  Engine(const Study& study, const RunOptions& opt, const std::string& strategy,
         const std::vector<std::string>& columns, long planned);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  const RowSchema& schema() const;
  /// Runs of this shard below the plan's size (the most there can be).
  long of_shard() const;
  /// True once --resume found every planned run of this shard in the earlier
  /// results file and no journal: nothing to do, and finish() leaves the
  /// file exactly as it is.
  bool complete_already() const;
  /// Evaluations found done (journal and earlier file) when opened.
  long already() const;
  /// True if run `index` is done (in the journal).
  bool done(long index) const;
  /// Runs of this shard done so far (journal and earlier file).
  long finished() const;

  /// Evaluates positions k = 0, ..., n − 1: propose(k, p) fills p and returns
  /// true, or returns false to skip k. Positions are taken in increasing
  /// order by the workers (dynamic dispatch). If `rows` is given, it is
  /// resized to n rows and row k receives position k's row (a skipped
  /// position: zeros); a proposal of a run done before (resume) gets its
  /// stored row, its point checked against the proposal's. Without `rows`
  /// such a proposal is skipped (a fixed plan needs no row back). Returns
  /// false if stopped by RunOptions::stop before every position was
  /// evaluated. Throws as described above.
  bool evaluate(long n, const std::function<bool(long, Proposal&)>& propose,
                std::vector<unsigned char>* rows = nullptr);

  /// As evaluate, in blocks of at most kBlockPositions positions, handing
  /// each block's rows to take in position order once the block is done
  /// (RowBlock::last on the last). Memory is one block of rows whatever n is, so a budget of 1e8 or
  /// a subset level of 1e6 points is never held as rows at once (issue 21,
  /// point 2). Returns false if stopped; the rows of the block under way
  /// are then journaled but not handed on.
  bool evaluate_blocks(long n, const std::function<bool(long, Proposal&)>& propose,
                       const std::function<void(const RowBlock&)>& take);

  /// A status the progress line shows instead of an ETA against `planned`
  /// (which an adaptive strategy only bounds), e.g. "stratum 2/4, level 3".
  /// Set between evaluate calls only (the writer thread reads it during one).
  void set_status(std::string status);

  /// Writes the results file: the journal's rows sorted by index, `complete`
  /// as given, if complete the trajectories of the `stored` (−1:
  /// study.trajectories) runs the file's rule ranks first
  /// (add_worst_trajectories) or, if `keep` is given, of the runs it lists,
  /// then `extra` (the strategy's own datasets), and renames it into place.
  /// Returns the summary. Throws IoError (the journal kept, the message
  /// says so).
  RunSummary finish(bool complete, const std::function<void(ResultsWriter&)>& extra = nullptr,
                    const std::vector<long>* keep = nullptr, long stored = -1);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace slipbench
