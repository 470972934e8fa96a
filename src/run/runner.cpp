#include "slipbench/run/runner.hpp"

#include <tbb/concurrent_queue.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "slipbench/io/file_safety.hpp"
#include "slipbench/io/journal.hpp"
#include "slipbench/sim/simulation.hpp"

namespace slipbench {

std::atomic<bool>& stop_requested() {
  static std::atomic<bool> flag{false};
  return flag;
}

namespace {

namespace fs = std::filesystem;

/// What the final sort and the worst-run ranking need of each row.
struct RowRef {
  long index;
  long seq;  // record number in the journal (its offset)
  bool ok;
  double bound_ratio;
};

bool worse(const RowRef& a, const RowRef& b) {
  return ranks_worse({a.index, a.ok, a.bound_ratio}, {b.index, b.ok, b.bound_ratio});
}

std::uint64_t study_hash(const Study& s, const std::string& shard) {
  std::uint64_t h = fnv1a(s.text.data(), s.text.size());
  h = fnv1a(&s.seed, sizeof s.seed, h);
  return fnv1a(shard.data(), shard.size(), h);
}

RowRef ref_of(const RowSchema& sc, long index, long seq, const unsigned char* row) {
  static const int f_out = RowSchema::standard().find("outcome");
  static const int f_br = RowSchema::standard().find("bound_ratio");
  return {index, seq, sc.text(row, f_out) == "ok", sc.number(row, f_br)};
}

RunFields compute_fields(const Study& study, long i, Trajectory* traj) {
  Scenario sc;
  RunRecord rec;
  try {
    sc = scenario_for(study, i);
  } catch (const InputError& e) {
    rec.outcome = Outcome::kInvalidScenario;
    rec.message = e.what();
    sc = Scenario{};
    return run_fields(i, sc, rec);
  }
  try {
    rec = simulate(sc, traj);
  } catch (const std::exception& e) {
    // An unexpected exception is this run's failure, never the batch's.
    rec.outcome = Outcome::kIntegratorFailure;
    rec.message = e.what();
  }
  return run_fields(i, sc, rec);
}

/// Adds the study.trajectories worst runs, re-simulated in parallel on
/// `threads` threads (0: all cores), written in index order.
void add_worst_trajectories(ResultsWriter& w, const Study& study, std::vector<RowRef> refs,
                            int threads) {
  const long k = std::min<long>(study.trajectories, static_cast<long>(refs.size()));
  if (k <= 0) return;
  std::partial_sort(refs.begin(), refs.begin() + k, refs.end(), worse);
  std::vector<long> pick;
  for (long j = 0; j < k; ++j) pick.push_back(refs[j].index);
  std::sort(pick.begin(), pick.end());
  // In batches of the thread count: memory holds at most that many
  // trajectories (each up to SimSpec::kMaxSamples rows), whatever
  // study.trajectories is.
  tbb::task_arena arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency());
  const std::size_t batch = static_cast<std::size_t>(arena.max_concurrency());
  for (std::size_t b = 0; b < pick.size(); b += batch) {
    const std::size_t n = std::min(batch, pick.size() - b);
    std::vector<Trajectory> trajs(n);
    std::vector<RunFields> fields(n);
    arena.execute([&] {
      tbb::parallel_for(std::size_t{0}, n, [&](std::size_t j) {
        fields[j] = compute_fields(study, pick[b + j], &trajs[j]);
      });
    });
    for (std::size_t j = 0; j < n; ++j) w.add_trajectory(pick[b + j], trajs[j], fields[j]);
  }
}

Outcome outcome_of(const RunFields& f) {
  for (const auto& [k, v] : f.texts)
    if (k == "outcome") {
      const auto& names = outcome_names();
      for (std::size_t i = 0; i < names.size(); ++i)
        if (names[i] == v) return static_cast<Outcome>(i);
    }
  return Outcome::kIntegratorFailure;
}

std::string shard_text(const RunOptions& o) {
  return o.shard_n > 1 ? std::to_string(o.shard_i) + "/" + std::to_string(o.shard_n) : "";
}

}  // namespace

void compute_row(const Study& study, long i, const RowSchema& schema, unsigned char* row,
                 Trajectory* traj) {
  schema.pack(compute_fields(study, i, traj), row);
}

RunSummary run_study(const Study& study, const RunOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  RunSummary sum;
  const RowSchema schema = RowSchema::standard();
  const std::size_t rs = schema.row_size();
  const long total = study.total_runs();
  const std::string shard = shard_text(opt);
  const std::string journal = opt.out + ".journal";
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
    if (!fs::is_regular_file(fs::symlink_status(journal, ec)))
      throw InputError(journal +
                       ": not a regular file; a journal must be a regular file (remove it)");
    fs::remove(journal, ec);
  }

  // The plan is streamed, never stored: run p of this shard is index
  // shard_i + p·shard_n. Memory holds only the work done (8 bytes per run
  // found done), whatever study.runs is.
  sum.planned = total > opt.shard_i ? (total - opt.shard_i + opt.shard_n - 1) / opt.shard_n : 0;
  auto mine = [&](long i) { return i >= 0 && i < total && i % opt.shard_n == opt.shard_i; };
  const std::uint64_t hash = study_hash(study, shard);

  // An earlier results file to continue is read through once before anything
  // is written: a damaged or foreign file is refused with the file and the
  // directory exactly as they were (ResultsReader checks every row).
  std::vector<long> in_file;  // its indices, increasing (the reader checks the order)
  if (opt.resume && have_out) {
    ResultsReader r(opt.out);
    if (r.meta().study_text != study.text || r.meta().seed != study.seed || r.meta().shard != shard)
      throw InputError(opt.out + ": --resume: the file holds a different study, seed or shard");
    std::vector<unsigned char> buf;
    long failed = 0, of_mine = 0;
    const int f_outcome = schema.find("outcome");
    for (long first = 0; first < r.rows(); first += 4096) {
      const long n = std::min<long>(4096, r.rows() - first);
      r.read(first, n, buf);
      for (long j = 0; j < n; ++j) {
        const long idx = schema.index(buf.data() + j * rs);
        if (idx < 0 || idx >= total)
          throw InputError(opt.out + ": run index " + std::to_string(idx) +
                           " is not a run of this study (damaged file)");
        in_file.push_back(idx);
        of_mine += mine(idx);
        failed += schema.text(buf.data() + j * rs, f_outcome) != "ok";
      }
    }
    // Nothing left to do: the file stays exactly as it is.
    if (!have_journal && of_mine == sum.planned) {
      sum.already = sum.planned;
      sum.written = r.rows();
      sum.failed = failed;
      sum.wall_seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return sum;
    }
  }

  // Existing work: the journal first, then rows of an earlier results file
  // (an interrupted run that was stopped cleanly) imported into it.
  auto jw = std::make_unique<JournalWriter>(journal, hash, rs);
  // A journal this call created and never wrote a run to is removed again
  // if the call fails, so a refused or failed start leaves nothing behind.
  struct DropEmptyJournal {
    std::unique_ptr<JournalWriter>& jw;
    std::string path;
    ~DropEmptyJournal() {
      if (jw && jw->created() && jw->records() == 0) {
        std::error_code e;
        fs::remove(path, e);
      }
    }
  } drop_guard{jw, journal};
  std::vector<long> done;  // indices done, sorted and unique after the import
  read_journal(journal, hash, rs, [&](long idx, const unsigned char*) {
    if (mine(idx)) done.push_back(idx);
  });
  std::sort(done.begin(), done.end());
  done.erase(std::unique(done.begin(), done.end()), done.end());
  if (opt.resume && have_out) {
    ResultsReader r(opt.out);
    std::vector<unsigned char> buf;
    std::vector<long> imported;
    for (long first = 0; first < r.rows(); first += 4096) {
      const long n = std::min<long>(4096, r.rows() - first);
      r.read(first, n, buf);
      for (long j = 0; j < n; ++j) {
        const unsigned char* row = buf.data() + j * rs;
        const long idx = schema.index(row);
        if (mine(idx) && !std::binary_search(done.begin(), done.end(), idx)) {
          jw->append(idx, row);
          imported.push_back(idx);
        }
      }
    }
    done.insert(done.end(), imported.begin(), imported.end());
    std::sort(done.begin(), done.end());
  }
  sum.already = static_cast<long>(done.size());
  const long todo = sum.planned - sum.already;

  // Workers take the next run of the plan from one counter (dynamic
  // dispatch: run costs are heavy-tailed); one writer thread journals the
  // rows in completion order. No exception leaves a worker or the writer:
  // the first one is kept, the pool stops, and it is reported after the
  // pool with the journal kept for --resume.
  struct Item {
    long index;
    std::vector<unsigned char> row;
  };
  tbb::concurrent_bounded_queue<Item> queue;
  queue.set_capacity(512);
  std::atomic<long> computed{0}, failed{0};
  std::atomic<bool> abort{false};
  std::exception_ptr writer_error;
  std::mutex worker_error_mutex;
  std::string worker_error;
  long worker_error_run = -1;
  const int f_out = schema.find("outcome");
  std::thread writer([&] {
    auto last = std::chrono::steady_clock::now();
    for (;;) {
      Item it;
      queue.pop(it);
      if (it.index < 0) break;
      if (writer_error) continue;  // keep draining so workers never block
      try {
        if (jw->append(it.index, it.row.data()))
          sum.warnings.push_back(journal +
                                 " was removed during the run (output directory deleted?); "
                                 "re-created it with every finished run");
        if (schema.text(it.row.data(), f_out) != "ok") ++failed;
        const long c = ++computed;
        const auto now = std::chrono::steady_clock::now();
        if (opt.progress && (now - last > std::chrono::milliseconds(250) || c == todo)) {
          last = now;
          const double el = std::chrono::duration<double>(now - t0).count();
          const double rate = c / std::max(el, 1e-9);
          const double eta = (static_cast<double>(todo) - c) / std::max(rate, 1e-9);
          std::fprintf(stderr, "\r  %ld/%ld runs   %ld failed   %.1f runs/s   ETA %.0f s   ",
                       sum.already + c, sum.planned, failed.load(), rate, eta);
          std::fflush(stderr);
        }
      } catch (...) {
        writer_error = std::current_exception();
        abort = true;
      }
    }
  });
  {
    std::atomic<long> next{0};
    auto work = [&] {
      long current = -1;
      try {
        for (;;) {
          if (stop_requested() || abort) return;
          const long p = next.fetch_add(1);
          if (p >= sum.planned) return;
          const long i = opt.shard_i + p * opt.shard_n;
          if (std::binary_search(done.begin(), done.end(), i)) continue;
          current = i;
          Item it{i, std::vector<unsigned char>(rs)};
          if (opt.before_run) opt.before_run(i);
          compute_row(study, i, schema, it.row.data());
          queue.push(std::move(it));
        }
      } catch (const std::exception& e) {
        const std::lock_guard<std::mutex> lock(worker_error_mutex);
        if (worker_error.empty()) {
          worker_error = e.what();
          worker_error_run = current;
        }
        abort = true;
      } catch (...) {
        const std::lock_guard<std::mutex> lock(worker_error_mutex);
        if (worker_error.empty()) {
          worker_error = "unknown exception";
          worker_error_run = current;
        }
        abort = true;
      }
    };
    const int nt = opt.threads > 0 ? opt.threads : tbb::this_task_arena::max_concurrency();
    tbb::task_arena arena(nt);
    arena.execute([&] {
      tbb::task_group g;
      for (int k = 0; k < nt; ++k) g.run(work);
      g.wait();
    });
  }
  queue.push(Item{-1, {}});
  writer.join();
  if (opt.progress) std::fprintf(stderr, "\n");
  // What an I/O failure from here on leaves: the journal, written back first
  // if its directory was removed (the records are read through the open
  // descriptor, so a removal during the assembly loses nothing either).
  auto keep_hint = [&]() -> std::string {
    try {
      jw->restore_if_unlinked();
    } catch (const std::exception&) {
      return "; the journal " + journal + " is lost (removed and not re-creatable)";
    }
    return "; the " + std::to_string(jw->records()) + " finished runs are kept in " + journal +
           ": fix the cause and continue with --resume";
  };
  if (writer_error) {
    try {
      std::rethrow_exception(writer_error);
    } catch (const IoError& e) {
      throw IoError(e.what() + keep_hint());
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("while journaling a run: ") + e.what() + keep_hint());
    }
  }
  if (!worker_error.empty())
    // A bug of ours (every failure of a simulation is an outcome): the study
    // stops, exit 4 (internal error), and nothing finished is lost.
    throw std::runtime_error("in a run" +
                             (worker_error_run >= 0 ? " " + std::to_string(worker_error_run) : "") +
                             ": " + worker_error + keep_hint());
  if (jw->restore_if_unlinked())
    sum.warnings.push_back(journal + " was removed during the run; re-created it");
  sum.computed = computed.load();
  sum.interrupted = stop_requested().load();

  // Assemble the results file from the journal, sorted by index (the first
  // record of an index wins; memory: one RowRef per record).
  std::vector<RowRef> refs;
  try {
    std::vector<unsigned char> row(rs);
    {
      long idx = 0;
      for (long seq = 0; seq < jw->records(); ++seq) {
        if (!jw->read_record(seq, idx, row.data()))
          throw IoError(journal + ": cannot read back journal record " + std::to_string(seq));
        if (mine(idx)) refs.push_back(ref_of(schema, idx, seq, row.data()));
      }
    }
    std::sort(refs.begin(), refs.end(), [](const RowRef& a, const RowRef& b) {
      return a.index != b.index ? a.index < b.index : a.seq < b.seq;
    });
    refs.erase(std::unique(refs.begin(), refs.end(),
                           [](const RowRef& a, const RowRef& b) { return a.index == b.index; }),
               refs.end());
    ResultsMeta meta;
    meta.study_text = study.text;
    meta.seed = study.seed;
    meta.runs_planned = total;
    meta.shard = shard;
    meta.complete = static_cast<long>(refs.size()) == sum.planned;
    {
      ResultsWriter w(opt.out, meta, schema, opt.force || opt.resume);
      std::vector<unsigned char> block;
      for (const RowRef& r : refs) {
        long idx = 0;
        if (!jw->read_record(r.seq, idx, row.data()) || idx != r.index)
          throw IoError(journal + ": cannot read back journal record " + std::to_string(r.seq));
        block.insert(block.end(), row.begin(), row.end());
        if (!r.ok) ++sum.failed;
        if (block.size() >= 256 * rs) {
          w.append(block.data(), block.size() / rs);
          block.clear();
        }
      }
      w.append(block.data(), block.size() / rs);
      if (meta.complete) add_worst_trajectories(w, study, refs, opt.threads);
      w.commit();
    }
  } catch (const IoError& e) {
    throw IoError(e.what() + keep_hint());
  } catch (const InputError& e) {
    // An output that appeared meanwhile, and the like: still nothing lost.
    throw InputError(e.what() + keep_hint());
  }
  sum.written = static_cast<long>(refs.size());
  fs::remove(journal, ec);
  jw.reset();
  sum.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

Study study_from_results(const ResultsReader& r, const std::string& path) {
  const StudyFile f = parse_study_text(r.meta().study_text, path + ":/study");
  Study s = make_study(f);
  if (s.seed != r.meta().seed)
    throw InputError(path + ": /study seed " + std::to_string(s.seed) +
                     " differs from the file's seed attribute " + std::to_string(r.meta().seed));
  return s;
}

ReplayResult replay_run(const std::string& results, long k, const std::string& out, bool force) {
  const ResultsReader r(results);
  const Study study = study_from_results(r, results);
  if (k < 0 || k >= study.total_runs())
    throw InputError(results + ": --run " + std::to_string(k) +
                     " is not a run of this study (0 to " + std::to_string(study.total_runs() - 1) +
                     ")");
  // The stored row of run K, if the file has it; reading the whole table
  // also checks it (a damaged file is refused before anything is written).
  const RowSchema& schema = r.schema();
  const std::size_t rs = schema.row_size();
  std::vector<unsigned char> buf, stored;
  for (long first = 0; first < r.rows(); first += 4096) {
    const long n = std::min<long>(4096, r.rows() - first);
    r.read(first, n, buf);
    for (long j = 0; j < n; ++j)
      if (schema.index(buf.data() + j * rs) == k)
        stored.assign(buf.begin() + j * rs, buf.begin() + (j + 1) * rs);
  }
  check_output(out, force, {results});
  Trajectory traj;
  // As `run` computes it (an invalid_scenario run is replayed as such).
  const RunFields fields = compute_fields(study, k, &traj);
  write_trajectory_file(out, traj, fields, study.text, force);
  ReplayResult res;
  res.outcome = outcome_of(fields);
  res.stored = !stored.empty();
  if (res.stored) {
    std::vector<unsigned char> now(rs);
    schema.pack(fields, now.data());
    for (const RowField& f : schema.fields())
      if (!RowSchema::is_timing(f.name) && r.has_field(f.name) &&
          std::memcmp(now.data() + f.offset, stored.data() + f.offset, f.size) != 0)
        res.differing.push_back(f.name);
  }
  return res;
}

long merge_results(const std::string& out, const std::vector<std::string>& shards, bool force) {
  if (shards.empty()) throw InputError("merge: give at least one shard file");
  check_output(out, force, shards);
  std::vector<std::unique_ptr<ResultsReader>> in;
  for (const auto& s : shards) in.push_back(std::make_unique<ResultsReader>(s));
  const ResultsMeta& m0 = in[0]->meta();
  for (size_t j = 1; j < in.size(); ++j) {
    const ResultsMeta& m = in[j]->meta();
    if (m.study_text != m0.study_text || m.seed != m0.seed || m.runs_planned != m0.runs_planned)
      throw InputError("merge: " + shards[j] + " is a shard of a different study than " +
                       shards[0] + " (study text, seed or size differ)");
  }
  const Study study = study_from_results(*in[0], shards[0]);
  const RowSchema schema = RowSchema::standard();
  const std::size_t rs = schema.row_size();
  // k-way merge of the sorted shard tables, block by block.
  struct Cursor {
    long pos = 0, first = 0;
    std::vector<unsigned char> buf;
    long n = 0;
  };
  std::vector<Cursor> cur(in.size());
  auto row_at = [&](size_t j) -> const unsigned char* {
    Cursor& c = cur[j];
    if (c.pos >= in[j]->rows()) return nullptr;
    if (c.pos >= c.first + c.n) {
      c.first = c.pos;
      c.n = std::min<long>(4096, in[j]->rows() - c.pos);
      in[j]->read(c.first, c.n, c.buf);
    }
    return c.buf.data() + (c.pos - c.first) * rs;
  };
  ResultsMeta meta;
  meta.study_text = m0.study_text;
  meta.seed = m0.seed;
  meta.runs_planned = m0.runs_planned;
  std::vector<unsigned char> block;
  std::vector<RowRef> refs;
  // Count first so that `complete` is right in the header.
  long total_rows = 0;
  for (auto& r : in) total_rows += r->rows();
  meta.complete = total_rows == m0.runs_planned;
  ResultsWriter w(out, meta, schema, force);
  long last = -1;
  for (;;) {
    int best = -1;
    long bi = 0;
    for (size_t j = 0; j < in.size(); ++j) {
      const unsigned char* row = row_at(j);
      if (!row) continue;
      const long idx = schema.index(row);
      if (best < 0 || idx < bi) {
        best = static_cast<int>(j);
        bi = idx;
      }
    }
    if (best < 0) break;
    if (bi == last)
      throw InputError("merge: run " + std::to_string(bi) + " appears in more than one shard");
    last = bi;
    const unsigned char* row = row_at(best);
    refs.push_back(ref_of(schema, bi, 0, row));
    block.insert(block.end(), row, row + rs);
    ++cur[best].pos;
    if (block.size() >= 256 * rs) {
      w.append(block.data(), block.size() / rs);
      block.clear();
    }
  }
  w.append(block.data(), block.size() / rs);
  if (meta.complete) add_worst_trajectories(w, study, refs, 0);
  w.commit();
  return static_cast<long>(refs.size());
}

}  // namespace slipbench

namespace slipbench {

BoundaryResult find_boundary(const StudyFile& file, const BoundaryOptions& opt) {
  if (!find_key(opt.key)) throw InputError("boundary: unknown key '" + opt.key + "'");
  if (!(opt.lo < opt.hi) || (opt.log && !(opt.lo > 0)))
    throw InputError("boundary: need 0 < lo < hi (log) or lo < hi");
  BoundaryResult res;
  auto eval = [&](double x, std::string& outcome, double& br) {
    StudyFile f = file;
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", x);
    f.set(opt.key, buf, "boundary");
    const Scenario sc = fixed_scenario(f);
    const RunRecord r = simulate(sc);
    ++res.evaluations;
    outcome = outcome_name(r.outcome);
    br = r.bound_ratio;
    return r.outcome == Outcome::kOk && (!opt.inside || r.bound_ratio <= 1.0);
  };
  double lo = opt.lo, hi = opt.hi;
  const bool pass_lo = eval(lo, res.lo_outcome, res.lo_bound_ratio);
  const bool pass_hi = eval(hi, res.hi_outcome, res.hi_bound_ratio);
  res.lo = lo;
  res.hi = hi;
  if (!pass_lo || pass_hi) return res;
  res.bracketed = true;
  for (int it = 0; it < 100; ++it) {
    const double width = opt.log ? hi / lo - 1.0 : (hi - lo) / std::abs(hi);
    if (width <= opt.rel_tol) break;
    const double mid = opt.log ? std::sqrt(lo * hi) : 0.5 * (lo + hi);
    std::string oc;
    double br;
    if (eval(mid, oc, br)) {
      lo = mid;
      res.lo_outcome = oc;
      res.lo_bound_ratio = br;
    } else {
      hi = mid;
      res.hi_outcome = oc;
      res.hi_bound_ratio = br;
    }
  }
  res.lo = lo;
  res.hi = hi;
  return res;
}

}  // namespace slipbench
