// engine.hpp: one evaluation pass (Engine::evaluate): workers on a oneTBB
// arena, one writer thread journaling their rows, the progress line.
#include <tbb/concurrent_queue.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <exception>
#include <thread>

#include "run/engine_impl.hpp"
#include "run/tasks.hpp"
#include "run/worker.hpp"

namespace slipbench {

bool Engine::evaluate_blocks(long n, const std::function<bool(long, Proposal&)>& propose,
                             const std::function<void(const RowBlock&)>& take) {
  std::vector<unsigned char> rows;
  for (long first = 0; first < n; first += kBlockPositions) {
    const long m = std::min(kBlockPositions, n - first);
    if (!evaluate(
            m, [&](long k, Proposal& p) { return propose(first + k, p); }, &rows))
      return false;
    take(RowBlock{impl_->schema, first, m, rows.data(), first + m == n});
  }
  return true;
}

namespace {

/// A finished run on its way from a worker to the writer thread.
struct Item {
  long index;
  std::vector<unsigned char> row;
};

}  // namespace

/// What one Engine::evaluate call's workers and writer thread share. No
/// exception leaves a worker or the writer: the first one is kept here, the
/// pool stops, and it is reported after the pool with the journal kept.
struct Engine::Impl::Pass {
  // Pages from std::allocator (malloc), not TBB's cache_aligned_allocator:
  // that one takes memory from libtbbmalloc, whose reuse of a page freed by
  // the writer thread ThreadSanitizer cannot see (a false race between the
  // writer's pop and a worker's push, make test-tsan). One item per run:
  // cache alignment buys nothing here.
  tbb::concurrent_bounded_queue<Item, std::allocator<Item>> queue;
  std::atomic<long> computed{0}, failed{0};
  std::atomic<bool> abort{false};
  std::exception_ptr writer_error;
  std::mutex error_mutex;
  std::exception_ptr worker_error;
  long worker_error_run = -1;
  // Written by the writer thread only, read after it is joined.
  std::vector<std::pair<long, long>> journaled;
  std::atomic<long> next{0}, taken{0};
};

namespace {

/// "120/400 runs   3 failed   2.1 runs/s   ETA 133 s": the progress line's
/// words, the terminal's and the log's. An adaptive strategy's plan is only
/// an upper bound (estimate's levels): its own status instead of an ETA.
std::string progress_words(const Progress& p) {
  char b[160];
  if (!p.status.empty()) {
    std::snprintf(b, sizeof b, "%ld runs   %ld failed   %.1f runs/s   ", p.done, p.failed, p.rate);
    return b + p.status;
  }
  const double eta = static_cast<double>(p.planned - p.done) / std::max(p.rate, 1e-9);
  std::snprintf(b, sizeof b, "%ld/%ld runs   %ld failed   %.1f runs/s   ETA %.0f s", p.done,
                p.planned, p.failed, p.rate, eta);
  return b;
}

}  // namespace

void Engine::Impl::show_progress(long c, long failed) {
  // The engine's clock, not this call's: an adaptive strategy calls
  // evaluate for every chain step, each shorter than the line's period.
  using std::chrono::duration;
  const auto now = std::chrono::steady_clock::now();
  const bool line = opt.progress && now - last_progress > std::chrono::milliseconds(250);
  const bool log = opt.progress_every > 0 && now - last_log >= duration<double>(opt.progress_every);
  const bool call = opt.on_progress && now - last_call >= std::chrono::milliseconds(100);
  if (!line && !log && !call) return;
  const Progress p = progress_at(now, c, failed);
  if (line) {
    last_progress = now;
    std::fprintf(stderr, "\r  %s   ", progress_words(p).c_str());
    std::fflush(stderr);
    progress_shown = true;
  }
  if (log) {
    // A whole line each time: a log (a pipe, a cluster job's output file)
    // shows every one, where a \r-updated line would show nothing until
    // the end.
    last_log = now;
    std::fprintf(stderr, "progress: %s   %.0f s elapsed\n", progress_words(p).c_str(), p.elapsed);
    std::fflush(stderr);
  }
  if (call) {
    last_call = now;
    opt.on_progress(p);
  }
}

void Engine::Impl::journal_rows(Pass& p) {
  for (;;) {
    Item it{-1, {}};
    p.queue.pop(it);
    if (it.index < 0) break;
    if (p.writer_error) continue;  // keep draining so workers never block
    try {
      std::unique_lock<std::mutex> lock(journal_mutex);
      const long seq = jw->records();
      const bool restored = jw->append(it.index, it.row.data());
      lock.unlock();
      if (restored)
        warnings.push_back(journal +
                           " was removed during the run (output directory deleted?); "
                           "re-created it with every finished run");
      p.journaled.emplace_back(it.index, seq);
      if (!schema.ok(it.row.data())) ++p.failed;
      show_progress(++p.computed, p.failed.load());
    } catch (...) {
      p.writer_error = std::current_exception();
      p.abort = true;
    }
  }
}

bool Engine::Impl::stored_row(const Proposal& p, unsigned char* out) {
  const auto* d = find_done(p.index);
  if (!d) return false;
  long idx = 0;
  bool read = false;
  {
    const std::lock_guard<std::mutex> lock(journal_mutex);
    read = jw->read_record(d->second, idx, out);
  }
  if (!read || idx != p.index)
    throw IoError(journal + ": cannot read back journal record " + std::to_string(d->second));
  const std::vector<double> u = u_of(out);
  if (std::memcmp(u.data(), p.u.data(), 8 * u.size()) != 0)
    throw InputError(journal + ": run " + std::to_string(p.index) +
                     " was made at another point than this search proposes (a journal "
                     "of another slipbench version?); remove it or use --force");
  return true;
}

void Engine::Impl::work(Pass& pass, long n, const std::function<bool(long, Proposal&)>& propose,
                        std::vector<unsigned char>* rows) {
  long current = -1;
  try {
    Proposal p;
    for (;;) {
      if (opt.stop.stop_requested() || pass.abort) return;
      const long k = pass.next.fetch_add(1);
      if (k >= n) return;
      ++pass.taken;
      if (!propose(k, p)) continue;
      current = p.index;
      if (p.u.size() != study.dimensions())
        throw std::logic_error("a proposal with " + std::to_string(p.u.size()) +
                               " coordinates for " + std::to_string(study.dimensions()) +
                               " random keys");
      unsigned char* out = rows ? rows->data() + static_cast<std::size_t>(k) * rs : nullptr;
      // Done before (resume): nothing to do for a fixed plan; else the
      // stored row, if it is this proposal's.
      if (find_done(p.index) && (!rows || stored_row(p, out))) continue;
      Item it{p.index, std::vector<unsigned char>(rs)};
      if (opt.before_run) opt.before_run(p.index);
      evaluate_into(p, it.row.data());
      if (out) std::memcpy(out, it.row.data(), rs);
      pass.queue.push(std::move(it));
    }
  } catch (...) {
    const std::lock_guard<std::mutex> lock(pass.error_mutex);
    if (!pass.worker_error) {
      pass.worker_error = std::current_exception();
      pass.worker_error_run = current;
    }
    pass.abort = true;
  }
}

void Engine::Impl::rethrow(Pass& p) {
  if (p.writer_error) {
    try {
      std::rethrow_exception(p.writer_error);
    } catch (const IoError& e) {
      throw IoError(e.what() + keep_hint());
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("while journaling a run: ") + e.what() + keep_hint());
    }
  }
  if (!p.worker_error) return;
  try {
    std::rethrow_exception(p.worker_error);
  } catch (const InputError& e) {
    throw InputError(e.what() + keep_hint());
  } catch (const IoError& e) {
    throw IoError(e.what() + keep_hint());
  } catch (const std::exception& e) {
    // A bug of ours (every failure of a simulation is an outcome): the
    // study stops, exit 4 (internal error), and nothing finished is lost.
    throw std::runtime_error(
        "in a run" + (p.worker_error_run >= 0 ? " " + std::to_string(p.worker_error_run) : "") +
        ": " + e.what() + keep_hint());
  } catch (...) {
    throw std::runtime_error("in a run: unknown exception" + keep_hint());
  }
}

bool Engine::Impl::evaluate_remote(long n, const std::function<bool(long, Proposal&)>& propose,
                                   std::vector<unsigned char>* rows) {
  if (!pool)
    pool = std::make_unique<WorkerPool>(study, schema, opt.workers, opt.worker_cmd, warnings);
  long k_next = 0, now = 0, failed = 0;
  std::vector<std::pair<long, long>> journaled;
  Proposal p;
  // Proposals are made here, in position order, as workers need them: memory
  // holds the chunks in flight, not the batch (a fixed plan's batch is all
  // its runs). A run done before (resume) gets its stored row as locally.
  const auto next = [&](std::vector<RemoteTask>& out, std::size_t max) {
    while (out.size() < max && k_next < n) {
      const long k = k_next++;
      if (!propose(k, p)) continue;
      if (p.u.size() != study.dimensions())
        throw std::logic_error("a proposal with " + std::to_string(p.u.size()) +
                               " coordinates for " + std::to_string(study.dimensions()) +
                               " random keys");
      unsigned char* dst = rows ? rows->data() + static_cast<std::size_t>(k) * rs : nullptr;
      if (find_done(p.index) && (!rows || stored_row(p, dst))) continue;
      out.push_back(RemoteTask{k, p.index, p.u, p.columns});
    }
  };
  std::vector<unsigned char> row(rs);
  const auto done = [&](const RemoteTask& t, const unsigned char* r) {
    std::memcpy(row.data(), r, rs);
    set_point(t.u, t.columns, row.data());
    if (rows) std::memcpy(rows->data() + static_cast<std::size_t>(t.pos) * rs, row.data(), rs);
    const long seq = jw->records();
    if (jw->append(t.index, row.data()))
      warnings.push_back(journal +
                         " was removed during the run (output directory deleted?); "
                         "re-created it with every finished run");
    journaled.emplace_back(t.index, seq);
    failed += !schema.ok(row.data());
    show_progress(++now, failed);
  };
  bool complete = false;
  // Where the runs done are, if any: workers refused at the start leave an
  // empty journal, which the engine removes.
  const auto hint = [&] { return jw->records() > 0 ? keep_hint() : std::string(); };
  try {
    complete = pool->run(next, done, opt.stop);
  } catch (const InputError& e) {
    end_progress();
    throw InputError(e.what() + hint());
  } catch (const IoError& e) {
    end_progress();
    throw IoError(e.what() + hint());
  } catch (const std::exception& e) {
    end_progress();
    throw std::runtime_error(e.what() + hint());
  }
  computed += now;
  failed_before += failed;
  done_insert(journaled);
  if (!complete) end_progress();
  return complete;
}

bool Engine::evaluate(long n, const std::function<bool(long, Proposal&)>& propose,
                      std::vector<unsigned char>* rows) {
  Impl& m = *impl_;
  if (m.complete_already) throw std::logic_error("Engine::evaluate on a complete file");
  if (rows) rows->assign(static_cast<std::size_t>(n) * m.rs, 0);
  if (m.opt.workers > 0) return m.evaluate_remote(n, propose, rows);
  // Workers take the next position from one counter (dynamic dispatch: run
  // costs are heavy-tailed); one writer thread journals the rows in
  // completion order.
  Impl::Pass pass;
  pass.queue.set_capacity(512);
  std::thread writer([&] { m.journal_rows(pass); });
  {
    const int nt = worker_threads(m.opt.threads, nullptr);
    tbb::task_arena arena(nt);
    tasks::run_tasks(arena, static_cast<std::size_t>(nt),
                     [&](std::size_t) { m.work(pass, n, propose, rows); });
  }
  pass.queue.push(Item{-1, {}});
  writer.join();
  m.computed += pass.computed.load();
  m.failed_before += pass.failed.load();
  m.done_insert(pass.journaled);
  // The line ends when the strategy is done with the engine (finish), not
  // after each call, unless a message follows now. Stopped means: some
  // position was never taken (a stop request after the last one was taken
  // leaves every row made, and the strategy is told them all).
  const bool stopped = pass.taken.load() < n;
  if (pass.writer_error || pass.worker_error || stopped) m.end_progress();
  m.rethrow(pass);
  if (m.jw->restore_if_unlinked())
    m.warnings.push_back(m.journal + " was removed during the run; re-created it");
  return !stopped;
}

}  // namespace slipbench
