// Scale-out (issue 25, point 3): the runs of a batch computed by worker
// processes, `slipbench worker`, each started by a shell command (by default
// this binary's own `worker`; on a cluster `srun -n1 ... slipbench worker`,
// which places it on a node of the allocation and forwards its stdin and
// stdout). docs/INTERFACE.md 2.12 describes the protocol; README "Scale-out"
// says why it is pipes (a socket pair) over srun and not ZeroMQ.
//
//   Engine::evaluate ──chunks of (index, u)──▶ WorkerPool ──BATCH──▶ worker k
//        ▲                                         │ poll()      (evaluate_row)
//        └── each row as it arrives (journaled) ◀──┴──ROWS───────────┘
//
// Contract:
//  * A row is a pure function of (study text, seed, index, u) (engine.hpp),
//    so a row computed by any worker is the byte-for-byte row this process
//    would compute (timing fields apart). The coordinator journals rows as
//    they arrive and tells the strategy in position order, exactly as
//    without workers: the results file is the same whatever the number of
//    workers and whichever of them is lost.
//  * A worker that is lost (its connection closes: killed, its node gone,
//    its srun step cancelled) loses only its chunk in flight: the chunk is
//    re-dispatched to another worker and the slot restarted. A chunk that
//    loses three workers in a row stops the study (a crash of ours on those
//    runs, exit 4); losing every worker stops it with IoError (exit 3). In
//    both cases the journal is kept: --resume continues.
//  * A worker of another slipbench version or protocol, or a command that
//    does not start a worker at all, is refused with one line (InputError).
//  * An exception inside a worker's evaluation (a bug of ours: every
//    failure of a simulation is an outcome) comes back as an ERROR frame
//    and stops the study with its message (std::runtime_error, exit 4).
// Not thread-safe: the thread that drives the Engine drives the pool.
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "slipbench/io/row_schema.hpp"
#include "slipbench/run/engine_types.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// The protocol's version: a frame of another version is refused. Raised
/// whenever a frame's layout or meaning changes.
inline constexpr std::uint32_t kWorkerProtocol = 2;

/// `slipbench worker`: serves the protocol on `in` / `out` (its stdin and
/// stdout) until `in` closes, evaluating each batch on `threads` threads
/// (0: the cores this process may use). Returns the exit status: 0 at the
/// end of input, 2 for a protocol error (a message on stderr and, if it can
/// be sent, an ERROR frame).
int serve_worker(int in, int out, int threads);

/// One run a worker computes: the position of the batch it fills, its
/// index and point. (The strategy's own columns are set by the coordinator,
/// which has them.)
struct RemoteTask {
  long pos = 0;
  long index = 0;
  std::vector<double> u;
  std::vector<double> columns;
};

/// The coordinator's side: `workers` worker processes, each started by
/// `/bin/sh -c cmd` with a socket as its stdin and stdout, in a process
/// group of its own (a Ctrl-C at the terminal stops the coordinator, which
/// stops the workers; not the workers first). Started lazily by run().
class WorkerPool {
 public:
  WorkerPool(const Study& study, const RowSchema& schema, int workers, std::string cmd,
             std::vector<std::string>& warnings);
  /// Closes every connection (a worker exits at the end of its input) and
  /// reaps the workers; one that has not exited after 10 s is killed.
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Computes tasks until next() has none left: next(out, max) appends up to
  /// `max` tasks to `out` (in increasing position order; none: done), and
  /// done(task, row) receives each row (schema's row_size bytes: the fields
  /// evaluate_row fills) in the order they arrive. Stops dispatching once
  /// `stop` is requested and returns false after the chunks in flight are
  /// back; true when every task is done. Throws as described above.
  bool run(const std::function<void(std::vector<RemoteTask>&, std::size_t)>& next,
           const std::function<void(const RemoteTask&, const unsigned char*)>& done,
           const StopToken& stop);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace slipbench
