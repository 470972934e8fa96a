// slipbench._core: the pybind11 bindings behind `import slipbench`
// (python/slipbench/__init__.py wraps them; README "From Python").
//
// Every function here does what the command of the same name does, through
// the same library calls, so that Python and the CLI compute the same bits
// (tests/python/test_api.py compares them). The Python layer only turns
// arguments into study-file overrides and arrays into DataFrames.
//
// Threads and the GIL: simulations and studies run with the GIL released.
// A study runs on a worker thread while the calling thread polls Python's
// signal flag every 50 ms (PyErr_CheckSignals): Ctrl-C sets the study's
// StopToken, the engine stops scheduling runs and writes what is done into
// its journal, and KeyboardInterrupt is raised once it has stopped, so the
// kernel survives and the study can be resumed. A progress callback is
// called by that same polling thread, holding the GIL (ProgressRelay): the
// engine only leaves its progress in a slot; no engine or TBB thread ever
// calls into Python.
//
// Errors: InputError -> ValueError and IoError -> OSError, with the CLI's
// one-line message; anything else (a bug of ours) -> RuntimeError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <future>
#include <mutex>
#include <sstream>
#include <thread>

#include "run/front_end.hpp"
#include "run/summary_text.hpp"
#include "slipbench/io/trajectory_file.hpp"
#include "slipbench/model/law.hpp"
#include "slipbench/model/path.hpp"
#include "slipbench/report/report.hpp"
#include "slipbench/run/estimate.hpp"
#include "slipbench/run/falsify.hpp"
#include "slipbench/run/replay.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/default_study.hpp"
#include "slipbench/study/study_file.hpp"
#include "util/file_safety.hpp"
#include "util/text.hpp"

namespace py = pybind11;
using namespace slipbench;

namespace {

/// The study of a call: a file (`is_path`), the text of one, or none (the
/// defaults for simulate, the embedded default study for run), with the
/// overrides ("section.key=value") applied as --set does.
StudyFile study_of(const std::string& study, bool is_path, bool default_study,
                   const std::vector<std::string>& overrides) {
  StudyFile f = is_path          ? read_study_file(study)
                : !study.empty() ? parse_study_text(study, "<study text>")
                : default_study  ? parse_study_text(default_study_text(), "<default study>")
                                 : parse_study_text("", "<defaults>");
  for (const auto& s : overrides) apply_override(f, s, "keys");
  return f;
}

/// Hands the engine's progress to a Python callable. The engine's writer
/// thread (no GIL) only stores the latest Progress (take); the thread that
/// called us, holding the GIL, calls the callable from it (tick): at most
/// every `interval` seconds, and always for the final record. An exception
/// from the callable stops the study as Ctrl-C does (its journal kept, the
/// runs done written) and is raised again once it has stopped (rethrow).
class ProgressRelay {
 public:
  ProgressRelay(py::object callback, StopToken stop, double interval)
      : callback_(std::move(callback)), stop_(std::move(stop)), interval_(interval) {}

  /// RunOptions::on_progress: any thread, without the GIL.
  void take(const Progress& p) {
    const std::lock_guard<std::mutex> lock(mutex_);
    latest_ = p;
    fresh_ = true;
  }

  /// With the GIL held: calls the callable if a new record is due.
  void tick() {
    if (error_) return;
    Progress p;
    const auto now = std::chrono::steady_clock::now();
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (!fresh_) return;
      if (!latest_.final && called_ && now - last_ < std::chrono::duration<double>(interval_))
        return;
      p = latest_;
      fresh_ = false;
    }
    last_ = now;
    called_ = true;
    try {
      callback_(p);
    } catch (py::error_already_set&) {
      error_ = std::current_exception();
      stop_.request_stop();
    }
  }

  /// With the GIL held: raises the callable's exception, if it raised one.
  void rethrow() const {
    if (error_) std::rethrow_exception(error_);
  }

 private:
  py::object callback_;
  StopToken stop_;
  double interval_;
  std::mutex mutex_;
  Progress latest_;
  bool fresh_ = false, called_ = false;
  std::chrono::steady_clock::time_point last_;
  std::exception_ptr error_;
};

/// Runs `f` on a worker thread with the GIL released; Ctrl-C in the calling
/// thread requests `stop`. Every 50 ms (and once at the end) `relay`, if
/// any, may call its callable, holding the GIL. Returns f's result;
/// `interrupted` tells whether the user asked to stop (the caller raises
/// KeyboardInterrupt then).
template <class F>
auto interruptible(const StopToken& stop, F f, bool& interrupted, ProgressRelay* relay = nullptr)
    -> decltype(f()) {
  using R = decltype(f());
  std::packaged_task<R()> task(std::move(f));
  std::future<R> done = task.get_future();
  interrupted = false;
  {
    py::gil_scoped_release nogil;
    std::thread worker(std::move(task));
    while (done.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      py::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() != 0) {
        // KeyboardInterrupt (or a handler's exception): cleared here and
        // raised again once the study has written what it finished.
        PyErr_Clear();
        interrupted = true;
        stop.request_stop();
      }
      if (relay) relay->tick();
    }
    worker.join();
  }
  if (relay) relay->tick();  // the final record (GIL held again here)
  return done.get();         // rethrows the study's exception, translated below
}

[[noreturn]] void raise_interrupted(const std::string& what, const std::string& out) {
  // As the CLI's exit 130: the runs done are in `out` (incomplete) or, if
  // it could not be assembled, in its journal; resume continues from either.
  PyErr_SetString(PyExc_KeyboardInterrupt, (what + " interrupted: the runs done are written to " +
                                            out + "; call it again with resume=True to continue")
                                               .c_str());
  throw py::error_already_set();
}

py::dict summary_dict(const RunSummary& s, const std::string& out) {
  py::dict d;
  d["out"] = out;
  d["planned"] = s.planned;
  d["already"] = s.already;
  d["computed"] = s.computed;
  d["failed"] = s.failed;
  d["written"] = s.written;
  d["interrupted"] = s.interrupted;
  d["wall_seconds"] = s.wall_seconds;
  d["warnings"] = s.warnings;
  return d;
}

/// The request of a study command from the keyword arguments the Python
/// layer checked for type (python/slipbench/__init__.py); every check of a
/// value is the front end's (run/front_end.hpp), as for the CLI.
CommandRequest request(const std::string& command, const std::string& study, bool is_path,
                       bool default_study, const std::vector<std::string>& overrides,
                       const std::string& out, int threads, bool progress, bool resume,
                       bool force) {
  CommandRequest r;
  r.command = command;
  r.file = study_of(study, is_path, default_study, overrides);
  if (is_path) r.study_path = study;
  r.out = out;
  r.threads = threads;
  r.progress = progress;
  r.resume = resume;
  r.force = force;
  return r;
}

/// The minimum time between two calls of a progress callable (seconds):
/// often enough for a bar to look live, rarely enough to cost nothing.
constexpr double kCallbackInterval = 0.2;

/// Drives a prepared command on a worker thread (Ctrl-C stops it cleanly,
/// then raises KeyboardInterrupt) and returns its summary with `text`, what
/// the command prints, and `json`, its --json (if it has one). `callback`
/// (None: none) is called with a Progress as ProgressRelay says; what it
/// raises stops the study and is raised here.
py::dict drive_py(CommandRequest req, const py::object& callback) {
  const StopToken stop = req.stop;
  std::unique_ptr<ProgressRelay> relay;
  if (!callback.is_none()) {
    relay = std::make_unique<ProgressRelay>(callback, stop, kCallbackInterval);
    req.on_progress = [r = relay.get()](const Progress& p) { r->take(p); };
  }
  PreparedCommand pc(std::move(req));
  bool interrupted = false;
  const RunSummary sum = interruptible(
      stop, [&] { return pc.run(); }, interrupted, relay.get());
  const std::string& out = pc.options().out;
  if (relay) relay->rethrow();
  if (interrupted || sum.interrupted) raise_interrupted("slipbench." + pc.info().command, out);
  py::dict d = summary_dict(sum, out);
  d["text"] = pc.strategy().summary_text(sum);
  d["json"] = pc.strategy().summary_json(sum, out);
  return d;
}

/// The trajectory's columns as float64 arrays (kTrajectoryColumns order).
py::dict trajectory_arrays(const Trajectory& traj) {
  py::dict d;
  const py::ssize_t n = static_cast<py::ssize_t>(traj.rows.size());
  for (std::size_t c = 0; c < kTrajectoryColumns.size(); ++c) {
    py::array_t<double> a(n);
    double* p = a.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) p[i] = traj.rows[static_cast<std::size_t>(i)][c];
    d[kTrajectoryColumns[c]] = a;
  }
  return d;
}

py::dict fields_dict(const RunFields& f) {
  py::dict d;
  for (const auto& [k, v] : f.numbers) d[py::str(k)] = v;
  for (const auto& [k, v] : f.texts) d[py::str(k)] = v;
  return d;
}

py::tuple simulate_py(const std::string& study, bool is_path,
                      const std::vector<std::string>& overrides) {
  const StudyFile f = study_of(study, is_path, false, overrides);
  const Scenario sc = fixed_scenario(f);
  Trajectory traj;
  RunRecord rec;
  {
    py::gil_scoped_release nogil;
    rec = simulate(sc, &traj);
  }
  // Exactly what `slipbench simulate` writes: run_fields(0, ...) and the
  // canonical study text.
  return py::make_tuple(trajectory_arrays(traj), fields_dict(run_fields(0, sc, rec)),
                        f.canonical_text());
}

/// `slipbench replay`: run k of `results` again into the trajectory file
/// `out`, compared with its stored row (replay.hpp); the GIL is released
/// while it simulates.
py::dict replay_py(const std::string& results, long k, const std::string& out, bool force) {
  ReplayResult rr;
  {
    py::gil_scoped_release nogil;
    rr = replay_run(results, k, out, force);
  }
  py::dict d;
  d["outcome"] = std::string(outcome_name(rr.outcome));
  d["stored"] = rr.stored;
  d["differing"] = rr.differing;
  return d;
}

py::dict run_py(const std::string& study, bool is_path, const std::vector<std::string>& overrides,
                const std::string& out, int threads, bool progress, bool resume, bool force,
                int shard_i, int shard_n, const py::object& callback) {
  CommandRequest r =
      request("run", study, is_path, true, overrides, out, threads, progress, resume, force);
  r.method = "sample";
  r.shard_i = shard_i;
  r.shard_n = shard_n;
  return drive_py(std::move(r), callback);
}

py::dict falsify_py(const std::string& study, bool is_path,
                    const std::vector<std::string>& overrides, const std::string& out,
                    const std::string& objective, bool minimize, const std::string& require,
                    long budget, const std::string& method, double threshold, int threads,
                    bool progress, bool resume, bool force, const py::object& callback) {
  FalsifyOptions fo;
  fo.objective = objective;
  fo.minimize = minimize;
  fo.require_lemma1 = parse_require(require, "require");
  fo.budget = budget;
  fo.method = method;
  fo.threshold = threshold;  // NaN: the default (None)
  CommandRequest r =
      request("falsify", study, is_path, false, overrides, out, threads, progress, resume, force);
  r.method = method;
  r.options = fo;
  return drive_py(std::move(r), callback);
}

py::dict estimate_py(const std::string& study, bool is_path,
                     const std::vector<std::string>& overrides, const std::string& out,
                     const std::string& event, const std::string& require,
                     const std::string& method, double p0, long per_level, long budget, int threads,
                     bool progress, bool resume, bool force, const py::object& callback) {
  EstimateOptions eo;
  eo.event = event;
  eo.require_lemma1 = parse_require(require, "require");
  eo.method = method;
  eo.p0 = p0;
  eo.per_level = per_level;
  eo.budget = budget;  // 0: None (no limit)
  CommandRequest r =
      request("estimate", study, is_path, false, overrides, out, threads, progress, resume, force);
  r.method = method;
  r.options = eo;
  return drive_py(std::move(r), callback);
}

/// A results file's metadata (ResultsMeta, its row count and its stored
/// trajectories) as a dict.
py::dict meta_dict(const ResultsReader& r) {
  const ResultsMeta& m = r.meta();
  py::dict meta;
  meta["study"] = m.study_text;
  meta["seed"] = m.seed;
  meta["runs_planned"] = m.runs_planned;
  meta["shard"] = m.shard;
  meta["complete"] = m.complete;
  meta["created"] = m.created;
  meta["slipbench_version"] = m.version;
  meta["strategy"] = m.strategy;
  meta["format_version"] = m.format_version;
  meta["rows"] = r.rows();
  // A damaged /trajectories leaves /runs intact: its error goes to the
  // caller, which decides (read_runs and read_trajectory raise it,
  // slipbench.plot draws what does not need the trajectories).
  try {
    meta["trajectories"] = stored_runs_worst_first(r);  // worst first (INTERFACE.md 4.4)
    meta["trajectories_rule"] = r.trajectory_rule();
    meta["trajectories_error"] = "";
  } catch (const InputError& e) {
    meta["trajectories"] = std::vector<long>{};
    meta["trajectories_rule"] = "";
    meta["trajectories_error"] = e.what();
  }
  return meta;
}

/// /runs of a results file, column by column (schema order): float64,
/// int64 and bool arrays, and lists of str; with the file's metadata.
py::tuple read_runs_py(const std::string& path) {
  std::unique_ptr<ResultsReader> r;
  {
    py::gil_scoped_release nogil;
    r = std::make_unique<ResultsReader>(path);
  }
  const RowSchema& s = r->schema();
  const long n = r->rows();
  const std::size_t rs = s.row_size();
  const std::size_t nf = s.fields().size();
  // One array (or list of str) per field, filled block by block: memory is
  // the columns plus one block of rows, whatever the file's size.
  std::vector<py::object> col(nf);
  std::vector<std::string> order;
  for (std::size_t j = 0; j < nf; ++j) {
    const RowField& fd = s.fields()[j];
    order.push_back(fd.name);
    switch (fd.kind) {
      case RowField::Kind::kF64:
        col[j] = py::array_t<double>(n);
        break;
      case RowField::Kind::kI64:
        col[j] = py::array_t<std::int64_t>(n);
        break;
      case RowField::Kind::kI8:
        col[j] = py::array_t<bool>(n);
        break;
      case RowField::Kind::kStr:
        col[j] = py::list(n);
        break;
    }
  }
  constexpr long kBlock = 16384;
  std::vector<unsigned char> buf;
  for (long first = 0; first < n; first += kBlock) {
    const long m = std::min(kBlock, n - first);
    {
      py::gil_scoped_release nogil;
      r->read(first, m, buf);
    }
    for (std::size_t j = 0; j < nf; ++j) {
      const RowField& fd = s.fields()[j];
      const unsigned char* base = buf.data() + fd.offset;
      switch (fd.kind) {
        case RowField::Kind::kF64: {
          double* a = py::array_t<double>(col[j]).mutable_data() + first;
          for (long i = 0; i < m; ++i) std::memcpy(a + i, base + i * rs, 8);
          break;
        }
        case RowField::Kind::kI64: {
          std::int64_t* a = py::array_t<std::int64_t>(col[j]).mutable_data() + first;
          for (long i = 0; i < m; ++i) std::memcpy(a + i, base + i * rs, 8);
          break;
        }
        case RowField::Kind::kI8: {
          bool* a = py::array_t<bool>(col[j]).mutable_data() + first;
          for (long i = 0; i < m; ++i) a[i] = base[i * rs] != 0;
          break;
        }
        case RowField::Kind::kStr: {
          py::list l = col[j];
          for (long i = 0; i < m; ++i)
            l[static_cast<std::size_t>(first + i)] =
                py::str(s.text(buf.data() + i * rs, static_cast<int>(j)));
          break;
        }
      }
    }
  }
  py::dict cols;
  for (std::size_t j = 0; j < nf; ++j) cols[py::str(order[j])] = col[j];
  return py::make_tuple(cols, order, meta_dict(*r));
}

std::string report_py(const std::string& path, bool json, bool full,
                      const std::vector<std::string>& by, const std::vector<std::string>& compare,
                      const std::string& baseline) {
  const ResultsReader r(path);
  std::ostringstream os;
  if (!compare.empty()) {
    CompareOptions co;
    co.keys = compare;
    co.baseline = baseline;
    co.by = by;
    co.json = json;
    co.file = path;
    write_compare(os, r, co);
    return os.str();
  }
  ReportOptions ro = report_options_for(r, path, json);
  ro.by = by;
  ro.full = full;
  ro.file = path;
  write_report(os, r, ro);
  return os.str();
}

/// The path of a scenario sampled at n + 1 points evenly in arc length over
/// [0, s_max] (s_max <= 0: one lap of a closed path, or the path's length).
py::tuple path_points(const Scenario& sc, int n, double s_max) {
  if (n < 1) throw InputError("n=" + std::to_string(n) + ": expected >= 1");
  std::string why;
  const std::optional<Path> p = build_path(sc, why);
  if (!p) throw InputError("this run's path could not be built: " + why);
  const double len = s_max > 0 ? s_max : p->length();
  py::array_t<double> x(n + 1), y(n + 1);
  for (int i = 0; i <= n; ++i) {
    const PathPoint q = p->at(len * i / n);
    x.mutable_data()[i] = q.x;
    y.mutable_data()[i] = q.y;
  }
  return py::make_tuple(x, y);
}

py::tuple path_of_run(const std::string& results, long k, int n, double s_max) {
  const ResultsReader r(results);
  const StoredRun run = stored_run(r, results, k);
  return path_points(scenario_at(run.study, k, run.u), n, s_max);
}

py::tuple path_of_study(const std::string& text, int n, double s_max) {
  return path_points(fixed_scenario(parse_study_text(text, "<study text>")), n, s_max);
}

/// The commands: simulate, run, falsify, estimate (as the CLI's).
void bind_commands(py::module_& m) {
  m.def("simulate", &simulate_py, py::arg("study"), py::arg("is_path"), py::arg("overrides"));
  m.def("replay", &replay_py, py::arg("results"), py::arg("run"), py::arg("out"), py::arg("force"));
  m.def("run", &run_py, py::arg("study"), py::arg("is_path"), py::arg("overrides"), py::arg("out"),
        py::arg("threads"), py::arg("progress"), py::arg("resume"), py::arg("force"),
        py::arg("shard_i"), py::arg("shard_n"), py::arg("callback") = py::none());
  m.def("falsify", &falsify_py, py::arg("study"), py::arg("is_path"), py::arg("overrides"),
        py::arg("out"), py::arg("objective"), py::arg("minimize"), py::arg("require"),
        py::arg("budget"), py::arg("method"), py::arg("threshold"), py::arg("threads"),
        py::arg("progress"), py::arg("resume"), py::arg("force"), py::arg("callback") = py::none());
  m.def("estimate", &estimate_py, py::arg("study"), py::arg("is_path"), py::arg("overrides"),
        py::arg("out"), py::arg("event"), py::arg("require"), py::arg("method"), py::arg("p0"),
        py::arg("per_level"), py::arg("budget"), py::arg("threads"), py::arg("progress"),
        py::arg("resume"), py::arg("force"), py::arg("callback") = py::none());
  // The record a progress callable receives (slipbench.run(progress=f)).
  py::class_<Progress>(m, "Progress")
      .def_readonly("done", &Progress::done)
      .def_readonly("planned", &Progress::planned)
      .def_readonly("failed", &Progress::failed)
      .def_readonly("elapsed", &Progress::elapsed)
      .def_readonly("rate", &Progress::rate)
      .def_readonly("status", &Progress::status)
      .def_readonly("final", &Progress::final)
      .def("__repr__", [](const Progress& p) {
        return "Progress(done=" + std::to_string(p.done) +
               ", planned=" + std::to_string(p.planned) + ", failed=" + std::to_string(p.failed) +
               ", elapsed=" + text::shortest(p.elapsed) + ", status='" + p.status +
               "', final=" + (p.final ? "True" : "False") + ")";
      });
}

/// The numbers the figures draw, computed by the report and the runner:
/// stratum labels, outside counts, compare pairs, the stored runs' order.
void bind_report_numbers(py::module_& m) {
  m.def(
      "rank_runs",
      [](const std::string& path, const std::vector<long>& runs) {
        // The order of the file's strategy (run/summary_text.hpp), so that
        // the page ranks stored runs as the runner and the search do.
        py::gil_scoped_release nogil;
        return rank_runs(ResultsReader(path), runs);
      },
      py::arg("path"), py::arg("runs"));
  m.def(
      "key_strata",
      [](const std::string& path, const std::string& key) {
        KeyStrata k;
        {
          py::gil_scoped_release nogil;
          k = key_strata(ResultsReader(path), key);
        }
        return py::make_tuple(k.of_row, k.labels);
      },
      py::arg("path"), py::arg("key"));
  m.def(
      "outside_counts",
      [](const std::string& path, const std::string& field, const std::vector<std::string>& keys) {
        OutsideCounts c;
        {
          py::gil_scoped_release nogil;
          c = outside_counts(ResultsReader(path), field, keys);
        }
        py::dict d;
        d["labels"] = c.labels;
        d["ok"] = c.ok;
        d["outside"] = c.outside;
        d["total_ok"] = c.total_ok;
        d["total_outside"] = c.total_outside;
        d["nan"] = c.nan;
        d["inf"] = c.inf;
        d["nonpositive"] = c.nonpositive;
        return d;
      },
      py::arg("path"), py::arg("field"), py::arg("keys"));
  m.def(
      "compare_pairs",
      [](const std::string& path, const std::vector<std::string>& keys,
         const std::string& baseline) {
        ComparePairs p;
        {
          py::gil_scoped_release nogil;
          CompareOptions co;
          co.keys = keys;
          co.baseline = baseline;
          co.file = path;
          p = compare_pairs(ResultsReader(path), co);
        }
        return py::make_tuple(p.baseline, p.settings, p.pairs);
      },
      py::arg("path"), py::arg("keys"), py::arg("baseline"));
}

/// Reading results files: /runs, metadata, field kinds, the report, paths.
void bind_files(py::module_& m) {
  m.def("read_runs", &read_runs_py, py::arg("path"));
  m.def(
      "results_meta",
      [](const std::string& path) {
        std::unique_ptr<ResultsReader> r;
        {
          py::gil_scoped_release nogil;
          r = std::make_unique<ResultsReader>(path);
        }
        return meta_dict(*r);
      },
      py::arg("path"));
  m.def("field_kinds", [] {
    // Kinds of the /runs fields: "f8", "i8", "bool" or "str".
    py::dict d;
    const RowSchema standard = RowSchema::standard();
    for (const RowField& f : standard.fields())
      d[py::str(f.name)] = f.kind == RowField::Kind::kF64   ? "f8"
                           : f.kind == RowField::Kind::kI64 ? "i8"
                           : f.kind == RowField::Kind::kI8  ? "bool"
                                                            : "str";
    return d;
  });
  m.def("report", &report_py, py::arg("path"), py::arg("json"), py::arg("full"), py::arg("by"),
        py::arg("compare"), py::arg("baseline"));
  m.def("path_of_run", &path_of_run, py::arg("results"), py::arg("run"), py::arg("n"),
        py::arg("s_max"));
  m.def("path_of_study", &path_of_study, py::arg("study_text"), py::arg("n"), py::arg("s_max"));
}

/// The tables the documents are checked against, the options' defaults and
/// the report's number formats.
void bind_tables(py::module_& m) {
  m.def(
      "study_entries",
      [](const std::string& text, const std::string& source) {
        std::vector<std::pair<std::string, std::string>> v;
        for (const StudyEntry& e : parse_study_text(text, source).entries)
          v.emplace_back(e.key, e.value);
        return v;
      },
      py::arg("study_text"), py::arg("source") = "<study text>");
  m.def("option_defaults", [] {
    // The defaults of falsify's and estimate's options, from their structs
    // (falsify.hpp, estimate.hpp): __init__.py's signatures take them from
    // here, as the CLI's options do, so each is written once.
    const FalsifyOptions f;
    const EstimateOptions e;
    py::dict fd, ed, out;
    fd["objective"] = f.objective;
    fd["minimize"] = f.minimize;
    fd["require"] = require_name(f.require_lemma1);
    fd["budget"] = f.budget;
    fd["method"] = f.method;
    ed["require"] = require_name(e.require_lemma1);
    ed["method"] = e.method;
    ed["p0"] = e.p0;
    ed["per_level"] = e.per_level;
    out["falsify"] = fd;
    out["estimate"] = ed;
    return out;
  });
  // The report's number formats (util/text.hpp), so that a page or a
  // figure states a number as the report prints it (python/slipbench/
  // figures.py and page.py use nothing else).
  m.def("format_g4", &text::g4, py::arg("x"));
  m.def("format_shortest", &text::shortest, py::arg("x"));
  m.def("format_value", &text::value_label, py::arg("key"), py::arg("x"));
  m.def("format_percent", &text::percent, py::arg("k"), py::arg("n"));
  m.def("format_share", &text::share, py::arg("k"), py::arg("n"), py::arg("lo"), py::arg("hi"));
  // Lemma 1's ρ (Boost.Math's W0(1/e)), for the envelope and the ball a
  // trajectory figure draws (python/slipbench/trajectory_figures.py), so
  // the constant is the one the metrics use, not re-typed.
  m.def("lemma1_rho", &lemma1_rho);
  m.def("outcome_names", &outcome_names);
  m.def("contact_models", [] { return contact_model_names(); });
  m.def("path_kinds", [] {
    std::vector<std::string> v;
    for (PathKind k : {PathKind::kRhombus, PathKind::kCircle, PathKind::kSpline, PathKind::kLine})
      v.push_back(path_kind_name(k));
    return v;
  });
  m.def("law_names", &law_names);
  m.def("is_sample_strategy", &is_sample_strategy);
  m.def("path_smoothness_names", [] {
    std::vector<std::string> v;
    for (Smoothness k : {Smoothness::kSmooth, Smoothness::kKappaJumps, Smoothness::kSharp})
      v.push_back(smoothness_name(k));
    return v;
  });
  m.def("integrator_names", [] {
    std::vector<std::string> v;
    for (Integrator k : kIntegrators) v.push_back(integrator_name(k));
    return v;
  });
  m.def("trajectory_columns", [] {
    return std::vector<std::string>(kTrajectoryColumns.begin(), kTrajectoryColumns.end());
  });
  m.def("study_keys", [] {
    // The key table of scenario.hpp, in its order: name, type ("real",
    // "int", "bool" or "word"), default and allowed as the study file's
    // messages state them ("" for an unset default). tests/docs_test.py
    // checks docs/INTERFACE.md's key table against it.
    py::list keys;
    for (const KeyInfo& k : study_keys()) {
      py::dict d;
      d["name"] = k.name;
      d["type"] = k.type == KeyType::kReal   ? "real"
                  : k.type == KeyType::kInt  ? "int"
                  : k.type == KeyType::kBool ? "bool"
                                             : "word";
      d["default"] = k.def;
      d["allowed"] = k.allowed;
      keys.append(d);
    }
    return keys;
  });
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "slipbench's C++ core (use the slipbench package, not this module)";
  m.attr("version") = SLIPBENCH_VERSION;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const IoError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    }
  });
  bind_commands(m);
  bind_files(m);
  bind_report_numbers(m);
  bind_tables(m);
}
