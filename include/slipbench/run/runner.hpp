// The parallel study runner (`slipbench run`): the "sample" strategy
// (src/run/sample.cpp) driven by the engine (strategy.hpp). Replay and merge
// are in replay.hpp, the bisection in boundary.hpp.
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

#include "slipbench/run/engine_types.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// Runs the study into opt.out (algorithm above). Throws InputError (bad
/// options, an existing output without force/resume, a foreign journal or
/// results file), IoError (I/O; the finished runs are kept in the journal,
/// the message says so) and std::runtime_error for a bug of ours inside the
/// pool (the same guarantee; exit 4).
RunSummary run_study(const Study& study, const RunOptions& opt);

}  // namespace slipbench
