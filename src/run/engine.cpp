#include "run/engine.hpp"

#include <tbb/concurrent_queue.h>
#include <tbb/info.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <memory>
#include <mutex>
#include <thread>

#include "io/journal.hpp"
#include "io/row_schema_internal.hpp"
#include "run/tasks.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/sim/stepper.hpp"
#include "util/file_safety.hpp"

namespace slipbench {

bool computed_with_fd_before_0_4(const ResultsReader& r) {
  if (!r.has_field("sim.jacobian")) return true;
  if (r.rows() == 0) return false;
  std::vector<unsigned char> row;
  r.read(0, 1, row);
  return r.schema().text(row.data(), r.schema().find("sim.jacobian")).empty();
}

namespace {

namespace fs = std::filesystem;

bool worse(const RunRef& a, const RunRef& b) {
  return ranks_worse({a.index, a.ok, a.bound_ratio}, {b.index, b.ok, b.bound_ratio});
}

std::string shard_text(const RunOptions& o) {
  return o.shard_n > 1 ? std::to_string(o.shard_i) + "/" + std::to_string(o.shard_n) : "";
}

}  // namespace

int worker_threads(int requested, std::vector<std::string>* warnings) {
  // The cores this process may run on (its affinity mask: a SLURM or cgroup
  // limit counts), not the machine's. More workers than that cannot run a
  // simulation sooner, and an arena of tens of thousands of slots crashed
  // inside libtbbmalloc (issue 21, point 1) after TBB's multi-line warning.
  const int cores = std::max(1, tbb::info::default_concurrency());
  if (requested <= 0) return cores;
  if (requested > cores) {
    if (warnings)
      warnings->push_back("threads = " + std::to_string(requested) + " is more than the " +
                          std::to_string(cores) + " cores this process may use; used " +
                          std::to_string(cores));
    return cores;
  }
  return requested;
}

void add_worst_trajectories(ResultsWriter& w, const Study& study, std::vector<RunRef> refs,
                            int threads,
                            const std::function<std::vector<double>(const RunRef&)>& u_of,
                            long count) {
  const long k =
      std::min<long>(count >= 0 ? count : study.trajectories, static_cast<long>(refs.size()));
  if (k <= 0) return;
  std::partial_sort(refs.begin(), refs.begin() + k, refs.end(), worse);
  std::vector<RunRef> pick(refs.begin(), refs.begin() + k);
  std::sort(pick.begin(), pick.end(),
            [](const RunRef& a, const RunRef& b) { return a.index < b.index; });
  // In batches of the thread count: memory holds at most that many
  // trajectories (each up to SimSpec::kMaxSamples rows), whatever
  // study.trajectories is. Each is re-simulated from its point u.
  tbb::task_arena arena(worker_threads(threads, nullptr));
  const std::size_t batch = static_cast<std::size_t>(arena.max_concurrency());
  for (std::size_t b = 0; b < pick.size(); b += batch) {
    const std::size_t n = std::min(batch, pick.size() - b);
    std::vector<Trajectory> trajs(n);
    std::vector<RunFields> fields(n);
    std::vector<std::vector<double>> us(n);
    for (std::size_t j = 0; j < n; ++j) us[j] = u_of(pick[b + j]);
    tasks::run_tasks(arena, n, [&](std::size_t j) {
      fields[j] = evaluate_fields(study, pick[b + j].index, us[j], &trajs[j]);
    });
    for (std::size_t j = 0; j < n; ++j) w.add_trajectory(pick[b + j].index, trajs[j], fields[j]);
  }
}

RunFields evaluate_fields(const Study& study, long index, const std::vector<double>& u,
                          Trajectory* traj) {
  Scenario sc;
  RunRecord rec;
  try {
    sc = scenario_at(study, index, u);
  } catch (const InputError& e) {
    rec.outcome = Outcome::kInvalidScenario;
    rec.message = e.what();
    sc = Scenario{};
    return run_fields(index, sc, rec);
  }
  try {
    rec = simulate(sc, traj);
  } catch (const IntegratorError& e) {
    // The integrator's own failure (SUNDIALS refused a call) is this run's
    // outcome; any other exception is a bug and stops the study.
    rec.outcome = Outcome::kIntegratorFailure;
    rec.message = e.what();
  }
  return run_fields(index, sc, rec);
}

struct Engine::Impl {
  const Study& study;
  RunOptions opt;
  std::string strategy, shard, journal;
  RowSchema schema;
  std::size_t rs = 0;
  long planned = 0, of_shard = 0;
  int f_br = -1, f_u0 = -1;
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
  std::chrono::steady_clock::time_point last_progress;  // the writer thread's, during evaluate
  bool progress_shown = false;  // a progress line is on the terminal, not yet ended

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
      fs::remove(journal, e);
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

  void pack(const Proposal& p, const RunFields& f, unsigned char* row) const {
    RunFields all = f;
    const std::vector<std::string> keys = study.random_keys();
    for (std::size_t d = 0; d < keys.size(); ++d) all.numbers.emplace_back("u." + keys[d], p.u[d]);
    schema.pack(all, row);
    // The strategy's columns follow the u columns, in order.
    const std::size_t first = static_cast<std::size_t>(f_u0) + keys.size();
    for (std::size_t c = 0; c < p.columns.size(); ++c)
      std::memcpy(row + schema.fields()[first + c].offset, &p.columns[c], 8);
  }

  /// The u of a stored row (its u.<key> columns).
  std::vector<double> u_of(const unsigned char* row) const {
    std::vector<double> u(study.dimensions());
    for (std::size_t d = 0; d < u.size(); ++d)
      u[d] = schema.number(row, f_u0 + static_cast<int>(d));
    return u;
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

  void add_worst(ResultsWriter& w, const std::vector<RunRef>& refs, long count = -1) {
    std::vector<unsigned char> row(rs);
    add_worst_trajectories(
        w, study, refs, opt.threads,
        [&](const RunRef& r) {
          long idx = 0;
          if (!jw->read_record(r.pos, idx, row.data()))
            throw IoError(journal + ": cannot read back journal record " + std::to_string(r.pos));
          return u_of(row.data());
        },
        count);
  }
};

Engine::Engine(const Study& study, const RunOptions& opt, const std::string& strategy,
               const std::vector<std::string>& columns, long planned)
    : impl_(std::make_unique<Impl>(study, opt)) {
  Impl& m = *impl_;
  // A NUL byte would cut the name short in every file call below (issue
  // 21, point 3): refused before any of them.
  check_path(opt.out);
  m.t0 = std::chrono::steady_clock::now();
  m.last_progress = m.t0;
  m.opt.threads = worker_threads(opt.threads, &m.warnings);
  m.strategy = strategy;
  m.shard = shard_text(opt);
  m.journal = opt.out + ".journal";
  m.planned = planned;
  {
    std::vector<std::string> extra;
    for (const auto& k : study.random_keys()) extra.push_back("u." + k);
    extra.insert(extra.end(), columns.begin(), columns.end());
    m.schema = RowSchema::with_columns(extra);
  }
  m.rs = m.schema.row_size();
  m.f_br = m.schema.find("bound_ratio");
  m.f_u0 = static_cast<int>(RowSchema::standard().fields().size());

  // lstat: a symbolic link counts as present (and is refused below), never
  // as the file it points to.
  std::error_code ec;
  const bool have_out = fs::exists(fs::symlink_status(opt.out, ec));
  const bool have_journal = fs::exists(fs::symlink_status(m.journal, ec));
  if (!opt.resume && !opt.force && (have_out || have_journal))
    throw InputError(opt.out + (have_out ? ": exists" : ": an interrupted run's journal exists") +
                     "; use --force to overwrite it or --resume to continue it");
  check_output(opt.out, opt.force || opt.resume, opt.inputs);
  for (const auto& in : opt.inputs)
    if (same_file(m.journal, in))
      throw InputError(m.journal + ": is also an input of this command (" + in + ")");
  if (have_journal && journal_locked(m.journal))
    throw InputError(m.journal + ": another slipbench run is writing " + opt.out + " right now");
  if (opt.force && !opt.resume && have_journal) {
    if (!fs::is_regular_file(fs::symlink_status(m.journal, ec)))
      throw InputError(m.journal +
                       ": not a regular file; a journal must be a regular file (remove it)");
    fs::remove(m.journal, ec);
  }
  auto mine = [&](long i) { return i >= 0 && i < planned && i % opt.shard_n == opt.shard_i; };
  const long of_shard =
      planned > opt.shard_i ? (planned - opt.shard_i + opt.shard_n - 1) / opt.shard_n : 0;
  m.of_shard = of_shard;

  // An earlier results file to continue is read through once before anything
  // is written: a damaged or foreign file is refused with the file and the
  // directory exactly as they were (ResultsReader checks every row).
  std::unique_ptr<ResultsReader> earlier;
  if (opt.resume && have_out) {
    earlier = std::make_unique<ResultsReader>(opt.out);
    const ResultsReader& r = *earlier;
    if (r.meta().study_text != study.text || r.meta().seed != study.seed ||
        r.meta().shard != m.shard)
      throw InputError(opt.out + ": --resume: the file holds a different study, seed or shard");
    if (r.meta().format_version < 4 && study.is_grid())
      throw InputError(opt.out + ": --resume: results format " +
                       std::to_string(r.meta().format_version) +
                       " (an earlier slipbench) drew a grid study's random keys by run index; "
                       "this one gives every grid point the same replicates (format 4): run "
                       "the study again with --force");
    // Rows of a file written before 0.4 were computed with the
    // finite-difference Jacobian; rows added now would not be (an
    // evaluation must not depend on resume).
    if (computed_with_fd_before_0_4(r))
      throw InputError(opt.out +
                       ": --resume: written by a slipbench before 0.4 (no sim.jacobian field: "
                       "its runs used the finite-difference Jacobian, new ones would use the "
                       "exact one): run the study again with --force");
    if (r.meta().strategy != strategy)
      throw InputError(opt.out + ": --resume: the file holds the results of '" + r.meta().strategy +
                       "', not of '" + strategy + "'");
    // A file of an earlier format (no u columns) continues when its runs
    // were sampled: each imported row gets its sampler point.
    if (!r.schema().same_as(m.schema) && strategy != "sample")
      throw InputError(opt.out + ": --resume: the file's /runs fields differ from this run's");
    long of_mine = 0;
    const RowSchema& fs = r.schema();
    r.for_each_row([&](const unsigned char* row, long) {
      const long idx = fs.index(row);
      if (idx < 0 || idx >= planned)
        throw InputError(opt.out + ": run index " + std::to_string(idx) +
                         " is not a run of this study (damaged file)");
      of_mine += mine(idx);
      m.complete_failed += !fs.ok(row);
    });
    // Nothing left to do: the file stays exactly as it is. (An adaptive
    // strategy's plan is an upper bound on its evaluations: its file says
    // whether it finished.)
    if (!have_journal && r.meta().complete && (strategy != "sample" || of_mine == of_shard)) {
      m.complete_already = true;
      m.already = of_shard;
      m.complete_rows = r.rows();
      return;
    }
  }

  // Existing work: the journal first, then rows of an earlier results file
  // (an interrupted run that was stopped cleanly) imported into it.
  m.jw = std::make_unique<JournalWriter>(m.journal, m.hash(), m.rs);
  {
    long seq = 0;
    read_journal(m.journal, m.hash(), m.rs, [&](long idx, const unsigned char*) {
      if (mine(idx)) m.done.emplace_back(idx, seq);
      ++seq;
    });
  }
  // The first record of an index wins.
  std::stable_sort(m.done.begin(), m.done.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  m.done.erase(std::unique(m.done.begin(), m.done.end(),
                           [](const auto& a, const auto& b) { return a.first == b.first; }),
               m.done.end());
  if (earlier) {
    std::vector<unsigned char> buf;
    std::vector<std::pair<long, long>> imported;
    for (long first = 0; first < earlier->rows(); first += 4096) {
      const long n = std::min<long>(4096, earlier->rows() - first);
      earlier->read(first, n, buf);
      const RowSchema& fs = earlier->schema();
      std::vector<unsigned char> conv(m.rs);
      for (long j = 0; j < n; ++j) {
        const unsigned char* row = buf.data() + j * fs.row_size();
        const long idx = fs.index(row);
        if (!mine(idx) || m.find_done(idx)) continue;
        if (!fs.same_as(m.schema)) {
          // Field by field; the u columns it lacks are the sampler's point.
          for (std::size_t f = 0; f < m.schema.fields().size(); ++f) {
            const RowField& to = m.schema.fields()[f];
            const int from = fs.find(to.name);
            if (from >= 0 && fs.fields()[from].size == to.size)
              std::memcpy(conv.data() + to.offset, row + fs.fields()[from].offset, to.size);
            else
              m.schema.clear(conv.data(), static_cast<int>(f));
          }
          const std::vector<double> u = sampler_point(study, idx);
          for (std::size_t d = 0; d < u.size(); ++d)
            std::memcpy(conv.data() + m.schema.fields()[m.f_u0 + d].offset, &u[d], 8);
          row = conv.data();
        }
        imported.emplace_back(idx, m.jw->records());
        m.jw->append(idx, row);
      }
    }
    m.done.insert(m.done.end(), imported.begin(), imported.end());
    std::sort(m.done.begin(), m.done.end());
  }
  m.already = static_cast<long>(m.done.size());
}

Engine::~Engine() = default;

const RowSchema& Engine::schema() const {
  return impl_->schema;
}
bool Engine::complete_already() const {
  return impl_->complete_already;
}
long Engine::already() const {
  return impl_->already;
}
bool Engine::done(long index) const {
  return impl_->find_done(index) != nullptr;
}
long Engine::of_shard() const {
  return impl_->of_shard;
}
long Engine::finished() const {
  return static_cast<long>(impl_->done.size());
}
void Engine::set_status(std::string status) {
  impl_->status = std::move(status);
}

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

bool Engine::evaluate(long n, const std::function<bool(long, Proposal&)>& propose,
                      std::vector<unsigned char>* rows) {
  Impl& m = *impl_;
  if (m.complete_already) throw std::logic_error("Engine::evaluate on a complete file");
  const std::size_t rs = m.rs;
  if (rows) rows->assign(static_cast<std::size_t>(n) * rs, 0);

  // Workers take the next position from one counter (dynamic dispatch: run
  // costs are heavy-tailed); one writer thread journals the rows in
  // completion order. No exception leaves a worker or the writer: the first
  // one is kept, the pool stops, and it is reported after the pool with the
  // journal kept for --resume.
  struct Item {
    long index;
    std::vector<unsigned char> row;
  };
  // Pages from std::allocator (malloc), not TBB's cache_aligned_allocator:
  // that one takes memory from libtbbmalloc, whose reuse of a page freed by
  // the writer thread ThreadSanitizer cannot see (a false race between the
  // writer's pop and a worker's push, make test-tsan). One item per run:
  // cache alignment buys nothing here.
  tbb::concurrent_bounded_queue<Item, std::allocator<Item>> queue;
  queue.set_capacity(512);
  std::atomic<long> computed{0}, failed{0};
  std::atomic<bool> abort{false};
  std::exception_ptr writer_error;
  std::mutex error_mutex;
  std::exception_ptr worker_error;
  long worker_error_run = -1;
  // Written by the writer thread only, read after it is joined.
  std::vector<std::pair<long, long>> journaled;
  std::thread writer([&] {
    // The engine's clock, not this call's: an adaptive strategy calls
    // evaluate for every chain step, each shorter than the line's period.
    auto& last = m.last_progress;
    for (;;) {
      Item it{-1, {}};
      queue.pop(it);
      if (it.index < 0) break;
      if (writer_error) continue;  // keep draining so workers never block
      try {
        std::unique_lock<std::mutex> lock(m.journal_mutex);
        const long seq = m.jw->records();
        const bool restored = m.jw->append(it.index, it.row.data());
        lock.unlock();
        if (restored)
          m.warnings.push_back(m.journal +
                               " was removed during the run (output directory deleted?); "
                               "re-created it with every finished run");
        journaled.emplace_back(it.index, seq);
        if (!m.schema.ok(it.row.data())) ++failed;
        const long c = ++computed;
        const auto now = std::chrono::steady_clock::now();
        if (m.opt.progress && now - last > std::chrono::milliseconds(250)) {
          last = now;
          const double el = std::chrono::duration<double>(now - m.t0).count();
          const long done_now = m.already + m.computed + c;
          const double rate = (m.computed + c) / std::max(el, 1e-9);
          if (!m.status.empty()) {
            // An adaptive strategy's plan is only an upper bound (estimate's
            // levels): its own status instead of an ETA against it.
            std::fprintf(stderr, "\r  %ld runs   %ld failed   %.1f runs/s   %s   ", done_now,
                         failed.load(), rate, m.status.c_str());
          } else {
            const double eta = static_cast<double>(m.of_shard - done_now) / std::max(rate, 1e-9);
            std::fprintf(stderr, "\r  %ld/%ld runs   %ld failed   %.1f runs/s   ETA %.0f s   ",
                         done_now, m.of_shard, failed.load(), rate, eta);
          }
          std::fflush(stderr);
          m.progress_shown = true;
        }
      } catch (...) {
        writer_error = std::current_exception();
        abort = true;
      }
    }
  });
  std::atomic<long> next{0}, taken{0};
  auto work = [&] {
    long current = -1;
    try {
      Proposal p;
      std::vector<unsigned char> stored(rs);
      for (;;) {
        if (m.opt.stop.stop_requested() || abort) return;
        const long k = next.fetch_add(1);
        if (k >= n) return;
        ++taken;
        if (!propose(k, p)) continue;
        current = p.index;
        if (p.u.size() != m.study.dimensions())
          throw std::logic_error("a proposal with " + std::to_string(p.u.size()) +
                                 " coordinates for " + std::to_string(m.study.dimensions()) +
                                 " random keys");
        if (const auto* d = m.find_done(p.index)) {
          // Done before (resume): nothing to do for a fixed plan; else the
          // stored row, if it is this proposal's.
          if (!rows) continue;
          long idx = 0;
          bool read = false;
          {
            const std::lock_guard<std::mutex> lock(m.journal_mutex);
            read = m.jw->read_record(d->second, idx, stored.data());
          }
          if (!read || idx != p.index)
            throw IoError(m.journal + ": cannot read back journal record " +
                          std::to_string(d->second));
          const std::vector<double> u = m.u_of(stored.data());
          if (std::memcmp(u.data(), p.u.data(), 8 * u.size()) != 0)
            throw InputError(m.journal + ": run " + std::to_string(p.index) +
                             " was made at another point than this search proposes (a journal "
                             "of another slipbench version?); remove it or use --force");
          if (rows) std::memcpy(rows->data() + static_cast<std::size_t>(k) * rs, stored.data(), rs);
          continue;
        }
        Item it{p.index, std::vector<unsigned char>(rs)};
        if (m.opt.before_run) m.opt.before_run(p.index);
        m.pack(p, evaluate_fields(m.study, p.index, p.u), it.row.data());
        if (rows) std::memcpy(rows->data() + static_cast<std::size_t>(k) * rs, it.row.data(), rs);
        queue.push(std::move(it));
      }
    } catch (...) {
      const std::lock_guard<std::mutex> lock(error_mutex);
      if (!worker_error) {
        worker_error = std::current_exception();
        worker_error_run = current;
      }
      abort = true;
    }
  };
  {
    const int nt = worker_threads(m.opt.threads, nullptr);
    tbb::task_arena arena(nt);
    tasks::run_tasks(arena, static_cast<std::size_t>(nt), [&](std::size_t) { work(); });
  }
  queue.push(Item{-1, {}});
  writer.join();
  m.computed += computed.load();
  m.done.insert(m.done.end(), journaled.begin(), journaled.end());
  std::sort(m.done.begin(), m.done.end());
  // The line ends when the strategy is done with the engine (finish), not
  // after each call, unless a message follows now. Stopped means: some
  // position was never taken (a stop request after the last one was taken
  // leaves every row made, and the strategy is told them all).
  const bool stopped = taken.load() < n;
  if (writer_error || worker_error || stopped) m.end_progress();
  if (writer_error) {
    try {
      std::rethrow_exception(writer_error);
    } catch (const IoError& e) {
      throw IoError(e.what() + m.keep_hint());
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("while journaling a run: ") + e.what() + m.keep_hint());
    }
  }
  if (worker_error) {
    try {
      std::rethrow_exception(worker_error);
    } catch (const InputError& e) {
      throw InputError(e.what() + m.keep_hint());
    } catch (const IoError& e) {
      throw IoError(e.what() + m.keep_hint());
    } catch (const std::exception& e) {
      // A bug of ours (every failure of a simulation is an outcome): the
      // study stops, exit 4 (internal error), and nothing finished is lost.
      throw std::runtime_error(
          "in a run" + (worker_error_run >= 0 ? " " + std::to_string(worker_error_run) : "") +
          ": " + e.what() + m.keep_hint());
    } catch (...) {
      throw std::runtime_error("in a run: unknown exception" + m.keep_hint());
    }
  }
  if (m.jw->restore_if_unlinked())
    m.warnings.push_back(m.journal + " was removed during the run; re-created it");
  return !stopped;
}

RunSummary Engine::finish(bool complete, const std::function<void(ResultsWriter&)>& extra,
                          const std::vector<long>* keep) {
  Impl& m = *impl_;
  m.end_progress();
  RunSummary sum;
  auto mine = [&](long i) { return i >= 0 && i < m.planned && i % m.opt.shard_n == m.opt.shard_i; };
  sum.planned = m.of_shard;
  sum.already = m.already;
  sum.computed = m.computed;
  sum.interrupted = m.opt.stop.stop_requested();
  sum.warnings = m.warnings;
  if (m.complete_already) {
    sum.written = m.complete_rows;
    sum.failed = m.complete_failed;
    sum.wall_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - m.t0).count();
    return sum;
  }
  // Assemble the results file from the journal, sorted by index (the first
  // record of an index wins; memory: one RowRef per record).
  std::vector<RunRef> refs;
  try {
    std::vector<unsigned char> row(m.rs);
    {
      long idx = 0;
      for (long seq = 0; seq < m.jw->records(); ++seq) {
        if (!m.jw->read_record(seq, idx, row.data()))
          throw IoError(m.journal + ": cannot read back journal record " + std::to_string(seq));
        if (mine(idx))
          refs.push_back({idx, seq, m.schema.ok(row.data()), m.schema.number(row.data(), m.f_br)});
      }
    }
    std::sort(refs.begin(), refs.end(), [](const RunRef& a, const RunRef& b) {
      return a.index != b.index ? a.index < b.index : a.pos < b.pos;
    });
    refs.erase(std::unique(refs.begin(), refs.end(),
                           [](const RunRef& a, const RunRef& b) { return a.index == b.index; }),
               refs.end());
    ResultsMeta meta;
    meta.study_text = m.study.text;
    meta.seed = m.study.seed;
    meta.runs_planned = m.planned;
    meta.shard = m.shard;
    meta.strategy = m.strategy;
    meta.complete = complete;
    {
      ResultsWriter w(m.opt.out, meta, m.schema, m.opt.force || m.opt.resume);
      std::vector<unsigned char> block;
      for (const RunRef& r : refs) {
        long idx = 0;
        if (!m.jw->read_record(r.pos, idx, row.data()) || idx != r.index)
          throw IoError(m.journal + ": cannot read back journal record " + std::to_string(r.pos));
        block.insert(block.end(), row.begin(), row.end());
        if (!r.ok) ++sum.failed;
        if (block.size() >= 256 * m.rs) {
          w.append(block.data(), block.size() / m.rs);
          block.clear();
        }
      }
      w.append(block.data(), block.size() / m.rs);
      if (complete && keep) {
        // The runs the strategy names, ranked first in the order given.
        std::vector<RunRef> chosen;
        for (const RunRef& r : refs)
          if (std::find(keep->begin(), keep->end(), r.index) != keep->end()) chosen.push_back(r);
        for (RunRef& r : chosen) {
          r.ok = false;  // ranks_worse orders runs that are not ok by index
        }
        m.add_worst(w, chosen, static_cast<long>(chosen.size()));
      } else if (complete) {
        m.add_worst(w, refs);
      }
      if (extra) extra(w);
      w.commit();
    }
  } catch (const IoError& e) {
    throw IoError(e.what() + m.keep_hint());
  } catch (const InputError& e) {
    // An output that appeared meanwhile, and the like: still nothing lost.
    throw InputError(e.what() + m.keep_hint());
  }
  sum.written = static_cast<long>(refs.size());
  std::error_code ec;
  fs::remove(m.journal, ec);
  m.jw.reset();
  sum.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - m.t0).count();
  return sum;
}

}  // namespace slipbench
