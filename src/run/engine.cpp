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
#include "run/engine_impl.hpp"
#include "run/tasks.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/sim/stepper.hpp"
#include "util/file_safety.hpp"
#include "util/numerics_version.hpp"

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

namespace {

/// Re-simulates `pick` from their points u_of(run) and adds their
/// trajectories, in batches of the thread count: memory holds at most that
/// many trajectories (each up to SimSpec::kMaxSamples rows), whatever
/// study.trajectories is.
void simulate_into(ResultsWriter& w, const Study& study, const std::vector<RunRef>& pick,
                   int threads, const std::function<std::vector<double>(const RunRef&)>& u_of) {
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

void record_order(ResultsWriter& w, const std::vector<RunRef>& pick, const std::string& rule) {
  std::vector<long> order;
  for (const RunRef& r : pick) order.push_back(r.index);
  w.set_stored_order(order, rule, kStoredRunTolerance);
}

}  // namespace

void add_worst_trajectories(ResultsWriter& w, const Study& study, const std::vector<RunRef>& refs,
                            int threads,
                            const std::function<std::vector<double>(const RunRef&)>& u_of,
                            const std::string& rule, long count) {
  const long k = count >= 0 ? count : study.trajectories;
  if (k <= 0 || refs.empty()) return;
  std::vector<RunRank> ranks;
  ranks.reserve(refs.size());
  for (const RunRef& r : refs) ranks.push_back(r.rank);
  const std::vector<std::size_t> chosen =
      choose_stored(ranks, k, PointSpace(study), [&](std::size_t j) { return u_of(refs[j]); });
  std::vector<RunRef> pick;
  for (const std::size_t j : chosen) pick.push_back(refs[j]);
  simulate_into(w, study, pick, threads, u_of);
  record_order(w, pick, rule);
}

void add_named_trajectories(ResultsWriter& w, const Study& study, const std::vector<RunRef>& runs,
                            int threads,
                            const std::function<std::vector<double>(const RunRef&)>& u_of) {
  simulate_into(w, study, runs, threads, u_of);
  record_order(w, runs, "named");
}

namespace {

/// Run `index` at `u`: its scenario (into sc) and record. A scenario the
/// keys reject is the outcome invalid_scenario (sc then the default one),
/// an integrator's own failure (IntegratorError) integrator_failure.
RunRecord run_at(const Study& study, long index, const std::vector<double>& u, Trajectory* traj,
                 Scenario& sc) {
  RunRecord rec;
  try {
    sc = scenario_at(study, index, u);
  } catch (const InputError& e) {
    rec.outcome = Outcome::kInvalidScenario;
    rec.message = e.what();
    sc = Scenario{};
    return rec;
  }
  try {
    rec = simulate(sc, traj);
  } catch (const IntegratorError& e) {
    // The integrator's own failure (SUNDIALS refused a call) is this run's
    // outcome; any other exception is a bug and stops the study.
    rec.outcome = Outcome::kIntegratorFailure;
    rec.message = e.what();
  }
  return rec;
}

}  // namespace

RunFields evaluate_fields(const Study& study, long index, const std::vector<double>& u,
                          Trajectory* traj) {
  Scenario sc;
  const RunRecord rec = run_at(study, index, u, traj, sc);
  return run_fields(index, sc, rec);
}

void evaluate_row(const Study& study, long index, const std::vector<double>& u,
                  const RowSchema& schema, unsigned char* row) {
  Scenario sc;
  const RunRecord rec = run_at(study, index, u, nullptr, sc);
  pack_run(schema, index, sc, rec, row);
}

/// Run i belongs to this engine's plan and shard.
bool Engine::Impl::mine(long i) const {
  return i >= 0 && i < planned && i % opt.shard_n == opt.shard_i;
}

bool Engine::Impl::check_files() {
  // lstat: a symbolic link counts as present (and is refused below), never
  // as the file it points to.
  std::error_code ec;
  const bool have_out = fs::exists(fs::symlink_status(opt.out, ec));
  const bool have_journal = fs::exists(fs::symlink_status(journal, ec));
  if (!opt.resume && !opt.force && (have_out || have_journal))
    throw InputError(opt.out + (have_out ? ": exists" : ": an interrupted run's journal exists") +
                     "; use --force to overwrite it or --resume to continue it");
  check_output(opt.out, opt.force || opt.resume, opt.inputs);
  for (const auto& in : opt.inputs)
    if (same_file(journal, in))
      throw InputError(journal + ": is also an input of this command (" + in + ")");
  if (have_journal && journal_locked(journal))
    throw InputError(journal + ": another slipbench run is writing " + opt.out + " right now");
  if (opt.force && !opt.resume && have_journal) {
    // A journal gone since the first look (the run that held it finished
    // and removed it) is no longer there to refuse: only one still there
    // and not a regular file is.
    const fs::file_status st = fs::symlink_status(journal, ec);
    if (fs::exists(st) && !fs::is_regular_file(st))
      throw InputError(journal +
                       ": not a regular file; a journal must be a regular file (remove it)");
    fs::remove(journal, ec);
  }
  return have_journal;
}

std::unique_ptr<ResultsReader> Engine::Impl::open_earlier(bool have_journal) {
  // Read through once before anything is written: a damaged or foreign file
  // is refused with the file and the directory exactly as they were
  // (ResultsReader checks every row).
  auto earlier = std::make_unique<ResultsReader>(opt.out);
  const ResultsReader& r = *earlier;
  if (r.meta().study_text != study.text || r.meta().seed != study.seed || r.meta().shard != shard)
    throw InputError(opt.out + ": --resume: the file holds a different study, seed or shard");
  if (r.meta().format_version < 4 && study.is_grid())
    throw InputError(opt.out + ": --resume: results format " +
                     std::to_string(r.meta().format_version) +
                     " (an earlier slipbench) drew a grid study's random keys by run index; "
                     "this one gives every grid point the same replicates (format 4): run "
                     "the study again with --force");
  // Rows of a file written before 0.4 were computed with the
  // finite-difference Jacobian; rows added now would not be (an evaluation
  // must not depend on resume).
  if (computed_with_fd_before_0_4(r))
    throw InputError(opt.out +
                     ": --resume: written by a slipbench before 0.4 (no sim.jacobian field: "
                     "its runs used the finite-difference Jacobian, new ones would use the "
                     "exact one): run the study again with --force");
  // Rows of another numerics epoch (util/numerics_version.hpp) were
  // rounded differently: rows added now would not be the file's.
  if (numerics_epoch(r.meta().version) != numerics_epoch(SLIPBENCH_VERSION)) {
    std::string why = opt.out;
    why.append(": --resume: written by slipbench ")
        .append(r.meta().version.empty() ? "(unknown version)" : r.meta().version)
        .append(", whose runs are computed with other numerics (rounding or method) than this ")
        .append(SLIPBENCH_VERSION)
        .append("'s (the integrator changed in ")
        .append(current_epoch_start())
        .append("): run the study again with --force, or resume with that version");
    throw InputError(why);
  }
  if (r.meta().strategy != strategy)
    throw InputError(opt.out + ": --resume: the file holds the results of '" + r.meta().strategy +
                     "', not of '" + strategy + "'");
  // A file of an earlier format (no u columns) continues when its runs were
  // sampled: each imported row gets its sampler point.
  if (!r.schema().same_as(schema) && strategy != "sample")
    throw InputError(opt.out + ": --resume: the file's /runs fields differ from this run's");
  long of_mine = 0;
  const RowSchema& fs = r.schema();
  r.for_each_row([&](const unsigned char* row, long) {
    const long idx = fs.index(row);
    if (idx < 0 || idx >= planned)
      throw InputError(opt.out + ": run index " + std::to_string(idx) +
                       " is not a run of this study (damaged file)");
    of_mine += mine(idx);
    complete_failed += !fs.ok(row);
  });
  // Nothing left to do: the file stays exactly as it is. (An adaptive
  // strategy's plan is an upper bound on its evaluations: its file says
  // whether it finished.)
  if (!have_journal && r.meta().complete && (strategy != "sample" || of_mine == of_shard)) {
    complete_already = true;
    already = of_shard;
    complete_rows = r.rows();
  }
  return earlier;
}

void Engine::Impl::read_journal_back() {
  long seq = 0;
  read_journal(journal, hash(), rs, [&](long idx, const unsigned char*) {
    if (mine(idx)) done.emplace_back(idx, seq);
    ++seq;
  });
  // The first record of an index wins.
  std::stable_sort(done.begin(), done.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  done.erase(std::unique(done.begin(), done.end(),
                         [](const auto& a, const auto& b) { return a.first == b.first; }),
             done.end());
}

void Engine::Impl::import_earlier(const ResultsReader& earlier) {
  // Rows of an interrupted run that was stopped cleanly, appended to the
  // journal (those it has already are skipped).
  const RowSchema& fs = earlier.schema();
  std::vector<unsigned char> conv(rs);
  std::vector<std::pair<long, long>> imported;
  earlier.for_each_row([&](const unsigned char* row, long) {
    const long idx = fs.index(row);
    if (!mine(idx) || find_done(idx)) return;
    if (!fs.same_as(schema)) {
      // Field by field; the u columns it lacks are the sampler's point.
      for (std::size_t f = 0; f < schema.fields().size(); ++f) {
        const RowField& to = schema.fields()[f];
        const int from = fs.find(to.name);
        if (from >= 0 && fs.fields()[from].size == to.size)
          std::memcpy(conv.data() + to.offset, row + fs.fields()[from].offset, to.size);
        else
          schema.clear(conv.data(), static_cast<int>(f));
      }
      const std::vector<double> u = sampler_point(study, idx);
      for (std::size_t d = 0; d < u.size(); ++d)
        std::memcpy(conv.data() + schema.fields()[f_u0 + d].offset, &u[d], 8);
      row = conv.data();
    }
    imported.emplace_back(idx, jw->records());
    jw->append(idx, row);
  });
  done.insert(done.end(), imported.begin(), imported.end());
  std::sort(done.begin(), done.end());
}

Engine::Engine(const Study& study, const RunOptions& opt, const std::string& strategy,
               const std::vector<std::string>& columns, long planned)
    : impl_(std::make_unique<Impl>(study, opt)) {
  Impl& m = *impl_;
  // A NUL byte would cut the name short in every file call below (issue
  // 21, point 3): refused before any of them.
  check_path(opt.out);
  m.t0 = std::chrono::steady_clock::now();
  m.last_progress = m.last_log = m.last_call = m.t0;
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
  m.rule = rank_rule_for(strategy, m.schema);
  m.f_u0 = static_cast<int>(RowSchema::standard().fields().size());
  m.of_shard = planned > opt.shard_i ? (planned - opt.shard_i + opt.shard_n - 1) / opt.shard_n : 0;

  std::error_code ec;
  const bool have_out = fs::exists(fs::symlink_status(opt.out, ec));
  const bool have_journal = m.check_files();
  // An earlier results file to continue, and the work done: the journal
  // first, then the earlier file's rows imported into it.
  std::unique_ptr<ResultsReader> earlier;
  if (opt.resume && have_out) {
    earlier = m.open_earlier(have_journal);
    if (m.complete_already) return;
  }
  m.jw = std::make_unique<JournalWriter>(m.journal, m.hash(), m.rs);
  m.read_journal_back();
  if (earlier) m.import_earlier(*earlier);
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

std::vector<RunRef> Engine::Impl::journal_refs() {
  // Sorted by index, the first record of an index winning; memory: one
  // RunRef per record.
  std::vector<RunRef> refs;
  std::vector<unsigned char> row(rs);
  long idx = 0;
  for (long seq = 0; seq < jw->records(); ++seq) {
    if (!jw->read_record(seq, idx, row.data()))
      throw IoError(journal + ": cannot read back journal record " + std::to_string(seq));
    if (mine(idx))
      refs.push_back({idx, seq, schema.ok(row.data()), rank_key(rule, schema, row.data())});
  }
  std::sort(refs.begin(), refs.end(), [](const RunRef& a, const RunRef& b) {
    return a.index != b.index ? a.index < b.index : a.pos < b.pos;
  });
  refs.erase(std::unique(refs.begin(), refs.end(),
                         [](const RunRef& a, const RunRef& b) { return a.index == b.index; }),
             refs.end());
  return refs;
}

long Engine::Impl::write_results(const std::vector<RunRef>& refs, bool complete,
                                 const std::function<void(ResultsWriter&)>& extra,
                                 const std::vector<long>* keep) {
  ResultsMeta meta;
  meta.study_text = study.text;
  meta.seed = study.seed;
  meta.runs_planned = planned;
  meta.shard = shard;
  meta.strategy = strategy;
  meta.complete = complete;
  ResultsWriter w(opt.out, meta, schema, opt.force || opt.resume);
  long failed = 0;
  std::vector<unsigned char> row(rs), block;
  for (const RunRef& r : refs) {
    long idx = 0;
    if (!jw->read_record(r.pos, idx, row.data()) || idx != r.index)
      throw IoError(journal + ": cannot read back journal record " + std::to_string(r.pos));
    block.insert(block.end(), row.begin(), row.end());
    if (!r.ok) ++failed;
    if (block.size() >= 256 * rs) {
      w.append(block.data(), block.size() / rs);
      block.clear();
    }
  }
  w.append(block.data(), block.size() / rs);
  if (complete && keep) {
    // The runs the strategy names, in the order given.
    std::vector<RunRef> chosen;
    for (const long k : *keep) {
      const auto it = std::lower_bound(refs.begin(), refs.end(), k,
                                       [](const RunRef& r, long i) { return r.index < i; });
      if (it != refs.end() && it->index == k &&
          std::none_of(chosen.begin(), chosen.end(), [&](const RunRef& c) { return c.index == k; }))
        chosen.push_back(*it);
    }
    add_named_trajectories(w, study, chosen, opt.threads, journal_u());
  } else if (complete) {
    add_worst_trajectories(w, study, refs, opt.threads, journal_u(), rule.name(), stored_count);
  }
  if (extra) extra(w);
  w.commit();
  return failed;
}

RunSummary Engine::finish(bool complete, const std::function<void(ResultsWriter&)>& extra,
                          const std::vector<long>* keep, long stored) {
  Impl& m = *impl_;
  m.stored_count = stored;
  m.end_progress();
  if (m.opt.on_progress) {
    // The last call: a study that ended has done what it planned (an
    // adaptive strategy's plan was an upper bound); a stopped one has not.
    Progress p = m.progress_at(std::chrono::steady_clock::now(), 0, 0);
    if (!m.opt.stop.stop_requested()) p.planned = p.done;
    p.final = true;
    m.opt.on_progress(p);
  }
  RunSummary sum;
  sum.planned = m.of_shard;
  sum.already = m.already;
  sum.computed = m.computed;
  sum.interrupted = m.opt.stop.stop_requested();
  sum.warnings = m.warnings;
  auto wall = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - m.t0).count();
  };
  if (m.complete_already) {
    sum.written = m.complete_rows;
    sum.failed = m.complete_failed;
    sum.wall_seconds = wall();
    return sum;
  }
  // The results file from the journal; on any failure the journal is kept.
  try {
    const std::vector<RunRef> refs = m.journal_refs();
    sum.failed = m.write_results(refs, complete, extra, keep);
    sum.written = static_cast<long>(refs.size());
  } catch (const IoError& e) {
    throw IoError(e.what() + m.keep_hint());
  } catch (const InputError& e) {
    // An output that appeared meanwhile, and the like: still nothing lost.
    throw InputError(e.what() + m.keep_hint());
  }
  std::error_code ec;
  fs::remove(m.journal, ec);
  m.jw.reset();
  sum.wall_seconds = wall();
  return sum;
}

}  // namespace slipbench
