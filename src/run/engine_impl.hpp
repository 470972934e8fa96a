// The engine's state (engine.hpp's Engine::Impl), shared by its two source
// files: engine.cpp (opening: the output, the journal, --resume; finish:
// the results file) and engine_evaluate.cpp (one evaluation pass: the
// workers, the writer thread, the progress line).
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "io/journal.hpp"
#include "run/engine.hpp"
#include "run/worker.hpp"

namespace slipbench {

struct Engine::Impl {
  const Study& study;
  RunOptions opt;
  std::string strategy, shard, journal;
  RowSchema schema;
  std::size_t rs = 0;
  long planned = 0, of_shard = 0;
  int f_u0 = -1;
  /// The file's rule for its stored runs (rank_rule_for of the strategy),
  /// and how many it stores (-1: study.trajectories; Engine::finish).
  RankRule rule;
  long stored_count = -1;
  std::unique_ptr<JournalWriter> jw;
  // The writer thread appends while workers read stored rows (resume): one
  // journal call at a time (JournalWriter is not thread-safe).
  std::mutex journal_mutex;
  // (index, journal record) of every finished run, sorted by index.
  std::vector<std::pair<long, long>> done;
  long already = 0;
  bool complete_already = false;
  long complete_rows = 0, complete_failed = 0;
  long computed = 0;
  std::vector<std::string> warnings;
  std::string status;  // set_status: shown by the progress line instead of an ETA
  std::chrono::steady_clock::time_point t0;
  // The writer thread's, during evaluate: when the terminal's line, the
  // --progress-every log line and on_progress last showed.
  std::chrono::steady_clock::time_point last_progress, last_log, last_call;
  bool progress_shown = false;  // a progress line is on the terminal, not yet ended
  long failed_before = 0;       // runs computed not ok in earlier evaluate passes

  /// The progress after `c` more runs of this pass, `failed` of them not ok.
  Progress progress_at(std::chrono::steady_clock::time_point now, long c, long failed) const {
    Progress p;
    p.elapsed = std::chrono::duration<double>(now - t0).count();
    p.done = already + computed + c;
    p.planned = of_shard;
    p.failed = failed_before + failed;
    p.rate = static_cast<double>(computed + c) / std::max(p.elapsed, 1e-9);
    p.status = status;
    return p;
  }

  /// Ends the progress line (before a message, the summary, or the end).
  void end_progress() {
    if (progress_shown) std::fprintf(stderr, "\n");
    progress_shown = false;
  }

  Impl(const Study& s, const RunOptions& o) : study(s), opt(o) {}

  ~Impl() {
    end_progress();
    // A journal this engine created and never wrote a run to is removed
    // again, so a refused or failed start leaves nothing behind.
    if (jw && jw->created() && jw->records() == 0) {
      std::error_code e;
      jw.reset();
      std::filesystem::remove(journal, e);
    }
  }

  std::uint64_t hash() const {
    std::uint64_t h = fnv1a(study.text.data(), study.text.size());
    h = fnv1a(&study.seed, sizeof study.seed, h);
    h = fnv1a(shard.data(), shard.size(), h);
    // "sample" keeps the hash of journals written before strategies existed.
    if (strategy != "sample") h = fnv1a(strategy.data(), strategy.size(), h);
    return h;
  }

  /// Evaluates proposal p into `row`: the run's fields (pack_run), its
  /// point in the u.<key> columns and the strategy's columns after them,
  /// all by position (no field looked up by name).
  void evaluate_into(const Proposal& p, unsigned char* row) const {
    evaluate_row(study, p.index, p.u, schema, row);
    set_point(p.u, p.columns, row);
  }

  /// Writes a run's point into its u.<key> columns and the strategy's
  /// columns after them (what evaluate_row leaves to the caller).
  void set_point(const std::vector<double>& u, const std::vector<double>& columns,
                 unsigned char* row) const {
    const std::size_t u0 = static_cast<std::size_t>(f_u0);
    for (std::size_t d = 0; d < u.size(); ++d)
      std::memcpy(row + schema.fields()[u0 + d].offset, &u[d], 8);
    const std::size_t first = u0 + u.size();
    for (std::size_t c = 0; c < columns.size(); ++c)
      std::memcpy(row + schema.fields()[first + c].offset, &columns[c], 8);
  }

  /// The u of a stored row (its u.<key> columns).
  std::vector<double> u_of(const unsigned char* row) const {
    std::vector<double> u(study.dimensions());
    for (std::size_t d = 0; d < u.size(); ++d)
      u[d] = schema.number(row, f_u0 + static_cast<int>(d));
    return u;
  }

  /// Adds a pass's (index, journal record) pairs to `done`, sorted.
  void done_insert(const std::vector<std::pair<long, long>>& journaled) {
    done.insert(done.end(), journaled.begin(), journaled.end());
    std::sort(done.begin(), done.end());
  }

  const std::pair<long, long>* find_done(long index) const {
    const auto it = std::lower_bound(done.begin(), done.end(), std::make_pair(index, -1L));
    return it != done.end() && it->first == index ? &*it : nullptr;
  }

  std::string keep_hint() {
    try {
      jw->restore_if_unlinked();
    } catch (const std::exception&) {
      return "; the journal " + journal + " is lost (removed and not re-creatable)";
    }
    return "; the " + std::to_string(jw->records()) + " finished runs are kept in " + journal +
           ": fix the cause and continue with --resume";
  }

  // The steps of Engine::Engine, in order.
  bool mine(long i) const;
  /// The output and its journal may be written (file safety, --force,
  /// --resume, another run's lock); returns whether a journal exists.
  bool check_files();
  /// The results file --resume continues, checked to be this study's and
  /// strategy's; sets complete_already if nothing is left to do.
  std::unique_ptr<ResultsReader> open_earlier(bool have_journal);
  void read_journal_back();
  void import_earlier(const ResultsReader& earlier);

  // The parts of Engine::finish.
  std::vector<RunRef> journal_refs();
  /// Writes and commits the results file; returns the rows not ok.
  long write_results(const std::vector<RunRef>& refs, bool complete,
                     const std::function<void(ResultsWriter&)>& extra,
                     const std::vector<long>* keep);

  // The parts of Engine::evaluate.
  struct Pass;
  /// The writer thread: journals the rows the workers queue.
  void journal_rows(Pass& p);
  void show_progress(long computed_now, long failed_now);
  /// A worker: takes positions until none is left, a stop or an error.
  void work(Pass& p, long n, const std::function<bool(long, Proposal&)>& propose,
            std::vector<unsigned char>* rows);
  /// Copies the stored row of a proposal done before into `out`, checking
  /// that it was made at the proposal's point; false if not done.
  bool stored_row(const Proposal& p, unsigned char* out);
  /// Rethrows the first error of the pass, saying where the runs done are.
  void rethrow(Pass& p);
  /// Engine::evaluate with opt.workers worker processes (worker.hpp): the
  /// proposals made here in position order, chunk by chunk as workers ask,
  /// each row journaled as it arrives.
  bool evaluate_remote(long n, const std::function<bool(long, Proposal&)>& propose,
                       std::vector<unsigned char>* rows);

  /// The worker processes (opt.workers > 0), started by the first
  /// evaluate. Last: destroyed first, while what it refers to lives.
  std::unique_ptr<WorkerPool> pool;

  /// A stored run's point: its journal record's u.<key> columns.
  std::function<std::vector<double>(const RunRef&)> journal_u() {
    return [this](const RunRef& r) {
      std::vector<unsigned char> row(rs);
      long idx = 0;
      if (!jw->read_record(r.pos, idx, row.data()))
        throw IoError(journal + ": cannot read back journal record " + std::to_string(r.pos));
      return u_of(row.data());
    };
  }
};

}  // namespace slipbench
