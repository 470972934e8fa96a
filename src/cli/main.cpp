// slipbench command line: the only place that parses argv.
//
// Exit status (docs/INTERFACE.md, README "Exit status"): 0 success; 1 the study
// ran but some runs failed (recorded, never dropped); 2 bad usage or input;
// 3 I/O failure; 4 internal error (a bug of ours: the message says what, and
// a study's finished runs are kept in its journal); 5 replay's record differs
// from the stored row; 130 interrupted (SIGINT or SIGTERM; the runs done are
// written).
#include <signal.h>
#include <unistd.h>

#include <boost/program_options.hpp>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "io/results_file_internal.hpp"
#include "run/engine.hpp"
#include "run/front_end.hpp"
#include "run/summary_text.hpp"
#include "run/worker.hpp"
#include "slipbench/io/trajectory_file.hpp"
#include "slipbench/report/report.hpp"
#include "slipbench/run/boundary.hpp"
#include "slipbench/run/estimate.hpp"
#include "slipbench/run/falsify.hpp"
#include "slipbench/run/replay.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/default_study.hpp"
#include "slipbench/study/study_file.hpp"
#include "util/file_safety.hpp"
#include "util/numerics_version.hpp"
#include "util/text.hpp"

namespace po = boost::program_options;
using namespace slipbench;

namespace {

const char* kUsage =
    "usage: slipbench <command> [options]\n"
    "\n"
    "commands:\n"
    "  simulate [STUDY.ini] [--set section.key=value ...] --out TRAJ.h5 [--force]\n"
    "      one closed-loop run with every parameter fixed; writes its trajectory\n"
    "  run [STUDY.ini] [--runs N] [--seed S] [--threads T] [--out FILE.h5] [--shard I/N]\n"
    "      [--resume] [--force] [--set section.key=value ...] [--quiet] [--full]\n"
    "      a Monte Carlo study (no file: the embedded default study); prints its report\n"
    "  replay RESULTS.h5 --run K --out TRAJ.h5 [--force]   re-run run K bit for bit\n"
    "  report RESULTS.h5 [--by key,key,...] [--full] [--json] [--compare KEY [--baseline V]]\n"
    "      the study's report: headline, outcomes and the strata that fail most (--full: all)\n"
    "  merge OUT.h5 SHARD.h5 [SHARD.h5 ...] [--force]\n"
    "  falsify STUDY.ini [--objective METRIC] [--minimize] [--require lemma1|none]\n"
    "      [--budget N] [--method cmaes|random] [--threshold X] [--seed S] [--threads T]\n"
    "      [--out F.h5] [--resume] [--force] [--set ...] [--json]\n"
    "      search the study's distributions for the worst value of a /runs metric\n"
    "  estimate STUDY.ini --event 'METRIC > X' [--require lemma1|none] [--method subset|crude]\n"
    "      [--p0 0.1] [--per-level N] [--budget N] [--seed S] [--threads T] [--out F.h5]\n"
    "      [--resume] [--json] [--workers W [--worker-cmd CMD]]\n"
    "      the probability of a rare event of a /runs metric (subset simulation)\n"
    "  worker [--threads T] [--check]\n"
    "      compute runs for falsify/estimate --workers (the protocol on stdin/stdout)\n"
    "  boundary [STUDY.ini] [--key K] [--lo A] [--hi B] [--inside] [--set ...]\n"
    "      bisect one key for the stability boundary of a fixed scenario\n"
    "  plot RESULTS.h5|TRAJ.h5 OUTDIR [--by K1,K2] [--compare KEY] [--worst N]\n"
    "      figures and an HTML page of a results or trajectory file (python3 -m slipbench.plot)\n"
    "\n"
    "  slipbench --help | <command> --help | --version\n";

/// --quiet's one meaning on every command (docs/INTERFACE.md 2): no progress
/// line, neither the terminal's nor the --progress-every log; what the
/// command prints on stdout (its result, its JSON) and errors and warnings on
/// stderr are unchanged. Commands without a progress line accept it too, so
/// a script may pass it to any command.
const char* kQuietHelp = "no progress line (results, errors and warnings are still printed)";

/// A default as the help shows it: the shortest text that reads back as the
/// same value (Boost would print 0.1 as 0.10000000000000001).
std::string default_text(double v) {
  return text::shortest(v);
}
std::string default_text(long v) {
  return std::to_string(v);
}
std::string default_text(const std::string& v) {
  return v;
}

/// An option bound to `v` whose default is v's present value, shown shortest.
template <class T>
po::typed_value<T>* with_default(T& v) {
  return po::value<T>(&v)->default_value(v, default_text(v));
}

/// Prints a command's --help in the one style of every command (slipbench
/// plot prints the same, python/slipbench/plot.py): the usage line, the
/// options with their defaults, then examples that work from a checkout
/// (cwd the checkout, `slipbench` the built binary; tests/python/
/// test_cli_conventions.py runs every one, in the order of kUsage). `notes`,
/// if any, go between the options and the examples.
void print_help(const std::string& usage, const po::options_description& opts,
                std::initializer_list<const char*> examples, const char* notes = "") {
  std::cout << "usage: " << usage << "\n\n" << opts << "\n" << notes << "examples:\n";
  for (const char* e : examples) std::cout << "  " << e << "\n";
}

/// --progress-every SECONDS of run, falsify and estimate.
const char* kProgressEveryHelp =
    "when stderr is not a terminal, one progress line every SECONDS (0: none)";
constexpr double kProgressEveryDefault = 60;

/// replay's status when the replayed record differs from the stored row:
/// distinct from 1 (reproduced, but the run is not ok), which is a result.
constexpr int kReplayDiffers = 5;

void print_record(std::ostream& os, const std::string& source, const Scenario& sc,
                  const RunRecord& r, const std::string& out, size_t samples) {
  os << "slipbench simulate: " << source << "\n";
  os << "  scenario    path " << path_kind_name(sc.path.kind) << " (lap "
     << fmt(r.path_length, "%.4g") << " m), eps = " << fmt(sc.contact.eps)
     << (sc.contact.eps == 0 ? " (rigid)" : "") << ", v_star = " << fmt(sc.controller.v_star)
     << " m/s, kv = " << fmt(sc.controller.kv) << " 1/s, law " << law(sc.controller.law).name()
     << ", integrator " << integrator_name(sc.sim.integrator) << "\n";
  os << "  outcome     " << outcome_name(r.outcome) << "   t_reached = " << fmt(r.t_reached)
     << " s of " << fmt(r.t_end) << " s" << (r.message.empty() ? "" : "   (" + r.message + ")")
     << "\n";
  const bool inside = r.bound_ratio <= 1.0;
  os << "  Lemma 1     r_star = " << fmt(r.r_star) << "   e_ult = " << fmt(r.e_ult)
     << "   bound_ratio = " << fmt(r.bound_ratio)
     << (std::isnan(r.bound_ratio) ? "" : (inside ? " (inside the ball)" : " (OUTSIDE the ball)"))
     << "   envelope_ratio = " << fmt(r.envelope_ratio) << "\n";
  os << "  tracking    d_max = " << fmt(r.d_max) << " m   d_ult = " << fmt(r.d_ult)
     << " m (d_star = " << fmt(r.d_star) << ")   alpha_ult = " << fmt(r.alpha_ult)
     << " rad   speed_err_ult = " << fmt(r.speed_err_ult)
     << " m/s   corner_dev = " << fmt(r.corner_dev) << " m\n";
  os << "  slip        slip_lat_max = " << fmt(r.slip_lat_max)
     << " m/s (xi = " << fmt(sc.controller.xi) << ": Assumption 1 "
     << (r.assumption1_held ? "held" : "violated") << ")   slip_max = " << fmt(r.slip_max)
     << " m/s\n";
  os << "  control     sat_fraction = " << fmt(r.sat_fraction) << "   u_max = " << fmt(r.u_max)
     << " N m\n";
  os << "  cost        " << r.steps << " steps (" << r.rejected_steps << " rejected), "
     << r.rhs_evals << " rhs evals, " << r.jac_evals << " Jacobians, " << r.branch_switches
     << " branch switches, " << fmt(1e3 * r.cpu_seconds, "%.1f") << " ms CPU\n";
  if (!out.empty()) os << "  wrote       " << out << " (" << samples << " samples)\n";
}

/// Parses a command's arguments: named options plus positional ones.
po::variables_map parse_args(const std::vector<std::string>& args,
                             const po::options_description& opts,
                             const po::options_description& hidden, const char* positional,
                             int count) {
  po::options_description all;
  all.add(opts).add(hidden);
  po::positional_options_description pos;
  pos.add(positional, count);
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(all).positional(pos).run(), vm);
  po::notify(vm);
  return vm;
}

int cmd_simulate(const std::vector<std::string>& args) {
  po::options_description opts("simulate options");
  std::vector<std::string> sets;
  std::string out, study;
  opts.add_options()("help,h", "show this help")(
      "set", po::value<std::vector<std::string>>(&sets)->composing(),
      "override a study key: section.key=value (repeatable)")("out,o", po::value<std::string>(&out),
                                                              "trajectory file to write (HDF5)")(
      "force", "replace an existing --out (a regular file only)")("quiet,q", kQuietHelp);
  po::options_description hidden;
  hidden.add_options()("study", po::value<std::string>(&study));
  const po::variables_map vm = parse_args(args, opts, hidden, "study", 1);
  if (vm.count("help")) {
    print_help(
        "slipbench simulate [STUDY.ini] [--set section.key=value ...] --out TRAJ.h5 "
        "[--force] [--quiet]",
        opts,
        {"slipbench simulate studies/single_circle.ini --out circle.h5",
         "slipbench simulate --set contact.eps=1e-3 --set controller.v_star=0.05 --out "
         "soft.h5"});
    return 0;
  }
  if (out.empty()) throw InputError("simulate: --out TRAJ.h5 is required");
  StudyFile f = study.empty() ? parse_study_text("", "<defaults>") : read_study_file(study);
  for (const auto& s : sets) apply_override(f, s);
  Scenario sc = fixed_scenario(f);
  const bool force = vm.count("force") > 0;
  // Fail before the run, not after; never onto the study file itself.
  check_output(out, force, study.empty() ? std::vector<std::string>{} : std::vector{study});
  Trajectory traj;
  const RunRecord rec = simulate(sc, &traj);
  write_trajectory_file(out, traj, run_fields(0, sc, rec), f.canonical_text(), force);
  print_record(std::cout, f.source, sc, rec, out, traj.rows.size());
  return rec.outcome == Outcome::kOk ? 0 : 1;
}

// The stop token of this process's study (RunOptions::stop): set by the
// first SIGINT/SIGTERM. Its flag lives as long as the token, i.e. the program.
const StopToken& process_stop() {
  static const StopToken token;
  return token;
}

void on_signal(int) {
  // First signal: stop scheduling runs and write what is done; a second
  // one falls back to the default action. (An atomic store: signal-safe.)
  process_stop().flag()->store(true);
  signal(SIGINT, SIG_DFL);
  signal(SIGTERM, SIG_DFL);
}

bool parse_shard(const std::string& s, int& i, int& n) {
  const auto slash = s.find('/');
  if (slash == std::string::npos) return false;
  try {
    size_t a = 0, b = 0;
    i = std::stoi(s.substr(0, slash), &a);
    n = std::stoi(s.substr(slash + 1), &b);
    if (a != slash || b != s.size() - slash - 1) return false;
  } catch (...) {
    return false;
  }
  return true;  // the range is the front end's check (run/front_end.hpp)
}

/// Drives a prepared command with SIGINT and SIGTERM caught for a clean
/// stop, and prints what it did: its summary (or its JSON with --json), the
/// warnings, and how to continue if it was interrupted. Returns 130 if it
/// was, else 0.
int drive_and_print(PreparedCommand& pc, bool json, RunSummary& sum) {
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  sum = pc.run();
  for (const auto& w : sum.warnings) std::cerr << "slipbench: warning: " << w << "\n";
  const std::string& out = pc.options().out;
  const std::string js = json ? pc.strategy().summary_json(sum, out) : std::string();
  if (!js.empty())
    std::cout << js << "\n";
  else
    std::cout << "slipbench " << pc.info().command << ": " << pc.source() << " -> " << out << "\n"
              << pc.strategy().summary_text(sum) << "\n";
  if (!sum.interrupted) return 0;
  // Beside the summary, on stderr after JSON (stdout stays one JSON object).
  (js.empty() ? std::cout : std::cerr)
      << "interrupted: continue with  slipbench " << pc.info().command << " ... --out " << out
      << " --resume\n";
  return 130;
}

/// The request of a study command: the engine's options shared by run,
/// falsify and estimate (--threads, --resume, --force, --quiet,
/// --progress-every; the process's stop token). The progress line: on a
/// terminal the updating line, else (a pipe, a cluster's log) one line every
/// --progress-every seconds; --quiet neither.
CommandRequest request(const std::string& command, const po::variables_map& vm, StudyFile file,
                       const std::string& study, const std::string& out, int threads,
                       double progress_every) {
  if (!(progress_every >= 0) || std::isinf(progress_every))
    throw InputError("--progress-every " + text::shortest(progress_every) +
                     ": expected seconds >= 0 (0: no progress lines)");
  CommandRequest r;
  r.command = command;
  r.file = std::move(file);
  r.study_path = study;
  r.out = out;
  r.threads = threads;
  r.resume = vm.count("resume") > 0;
  r.force = vm.count("force") > 0;
  const bool quiet = vm.count("quiet") > 0, tty = isatty(STDERR_FILENO) != 0;
  r.progress = !quiet && tty;
  r.progress_every = quiet || tty ? 0 : progress_every;
  r.stop = process_stop();
  return r;
}

int cmd_run(const std::vector<std::string>& args) {
  po::options_description opts("run options");
  std::vector<std::string> sets;
  std::string out, study, shard;
  long runs = 0;
  long long seed = -1;
  int threads = 0;
  double every = kProgressEveryDefault;
  opts.add_options()("help,h", "show this help")(
      "runs", po::value<long>(&runs), "override study.runs")("seed", po::value<long long>(&seed),
                                                             "override study.seed")(
      "threads", po::value<int>(&threads), "worker threads (default: all cores)")(
      "out,o", po::value<std::string>(&out), "results file (default: <study.name>.h5)")(
      "shard", po::value<std::string>(&shard), "run only runs with index % N == I (I/N)")(
      "resume", "continue an interrupted run into --out")("force", "overwrite an existing --out")(
      "set", po::value<std::vector<std::string>>(&sets)->composing(),
      "override a study key: section.key=value (repeatable)")("quiet,q", kQuietHelp)(
      "progress-every", with_default(every), kProgressEveryHelp)(
      "full", "the report at the end lists every stratum (default: the ones that fail most)");
  po::options_description hidden;
  hidden.add_options()("study", po::value<std::string>(&study));
  const po::variables_map vm = parse_args(args, opts, hidden, "study", 1);
  if (vm.count("help")) {
    print_help("slipbench run [STUDY.ini] [options]", opts,
               {"slipbench run --runs 40 --out default.h5",
                "slipbench run studies/custom_example.ini --runs 30 --shard 0/2 --out part0.h5",
                "slipbench run studies/custom_example.ini --runs 30 --shard 1/2 --out part1.h5"});
    return 0;
  }
  StudyFile f = study.empty() ? parse_study_text(default_study_text(), "<default study>")
                              : read_study_file(study);
  if (vm.count("runs")) {
    if (runs < 1) throw InputError("--runs " + std::to_string(runs) + ": expected an integer >= 1");
    f.set("study.runs", std::to_string(runs), "--runs");
  }
  if (vm.count("seed")) {
    if (seed < 0) throw InputError("--seed " + std::to_string(seed) + ": expected an integer >= 0");
    f.set("study.seed", std::to_string(seed), "--seed");
  }
  for (const auto& s : sets) apply_override(f, s);
  CommandRequest req = request("run", vm, std::move(f), study, out, threads, every);
  req.method = "sample";
  if (!shard.empty() && !parse_shard(shard, req.shard_i, req.shard_n))
    throw InputError("--shard '" + shard + "': expected I/N with 0 <= I < N");
  PreparedCommand pc(std::move(req));
  RunSummary sum;
  if (drive_and_print(pc, false, sum) != 0) return 130;
  const ResultsReader r(pc.options().out);
  ReportOptions ro;
  ro.full = vm.count("full") > 0;
  ro.file = pc.options().out;
  write_report(std::cout, r, ro);
  return sum.failed ? 1 : 0;
}

int cmd_report(const std::vector<std::string>& args) {
  po::options_description opts("report options");
  std::string file, by, compare, baseline;
  opts.add_options()("help,h", "show this help")(
      "by", po::value<std::string>(&by),
      "strata: comma-separated fields (default path.kind,eps decade,v_star bin; with --compare "
      "path.kind,path_smoothness)")(
      "full", "list every stratum (default: the few that fail most, sized for a terminal)")(
      "json", "print JSON (every stratum, with or without --full)")(
      "compare", po::value<std::string>(&compare),
      "paired comparison of the settings of KEY[,KEY...] (grid keys of a paired study)")(
      "baseline", po::value<std::string>(&baseline),
      "with --compare: the setting the others are tested against (default: the first)")("quiet,q",
                                                                                        kQuietHelp);
  po::options_description hidden;
  hidden.add_options()("file", po::value<std::string>(&file));
  const po::variables_map vm = parse_args(args, opts, hidden, "file", 1);
  if (vm.count("help")) {
    print_help(
        "slipbench report RESULTS.h5 [--by key,key,...] [--full] [--json]\n"
        "       slipbench report RESULTS.h5 --compare KEY[,KEY...] [--baseline VALUE] "
        "[--by ...] [--json]",
        opts,
        {"slipbench report default.h5", "slipbench report default.h5 --by path.kind --full",
         "slipbench report part0.h5 --json"});
    return 0;
  }
  if (file.empty()) throw InputError("report: give a results file");
  auto split = [](const std::string& text) {
    std::vector<std::string> v;
    std::stringstream ss(text);
    std::string item;
    while (std::getline(ss, item, ','))
      if (item.find_first_not_of(" \t") != std::string::npos) {
        const auto b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
        v.push_back(item.substr(b, e - b + 1));
      }
    return v;
  };
  if (vm.count("baseline") && !vm.count("compare"))
    throw InputError("report: --baseline needs --compare KEY");
  // --compare has its own layout; a --full that changed nothing would mislead.
  if (vm.count("full") && vm.count("compare"))
    throw InputError("report: --full is for the study report, not --compare");
  const ResultsReader r(file);
  if (vm.count("compare")) {
    CompareOptions co;
    co.keys = split(compare);
    if (co.keys.empty()) throw InputError("report --compare '" + compare + "': give a key");
    co.baseline = baseline;
    co.by = split(by);
    co.json = vm.count("json") > 0;
    co.file = file;
    write_compare(std::cout, r, co);
    return 0;
  }
  ReportOptions ro = report_options_for(r, file, vm.count("json") > 0);
  ro.by = split(by);
  ro.full = vm.count("full") > 0;
  ro.file = file;
  write_report(std::cout, r, ro);
  return 0;
}

int cmd_replay(const std::vector<std::string>& args) {
  po::options_description opts("replay options");
  std::string file, out;
  long k = -1;
  opts.add_options()("help,h", "show this help")("run", po::value<long>(&k), "run index K")(
      "out,o", po::value<std::string>(&out), "trajectory file to write")(
      "force", "replace an existing --out (a regular file only)")("quiet,q", kQuietHelp);
  po::options_description hidden;
  hidden.add_options()("file", po::value<std::string>(&file));
  const po::variables_map vm = parse_args(args, opts, hidden, "file", 1);
  if (vm.count("help")) {
    print_help("slipbench replay RESULTS.h5 --run K --out TRAJ.h5 [--force]", opts,
               {"slipbench replay default.h5 --run 3 --out run3.h5"},
               "exit status:\n"
               "  0  reproduced bit for bit, and the run is ok\n"
               "  1  reproduced bit for bit, and the run is not ok (its outcome reproduced)\n"
               "  5  not reproduced: the replayed record differs from the stored row\n"
               "  2  bad input    3  I/O failure\n\n");
    return 0;
  }
  if (file.empty() || !vm.count("run") || out.empty())
    throw InputError("replay: usage: slipbench replay RESULTS.h5 --run K --out TRAJ.h5");
  const ReplayResult rr = replay_run(file, k, out, vm.count("force") > 0);
  std::cout << "slipbench replay: run " << k << " of " << file << ": " << outcome_name(rr.outcome)
            << " -> " << out
            << (!rr.stored             ? " (the file holds no row for this run)"
                : rr.differing.empty() ? " (identical to the stored row)"
                                       : " (DIFFERS from the stored row)")
            << "\n";
  if (!rr.differing.empty()) {
    std::string names;
    for (const auto& n : rr.differing) names += (names.empty() ? "" : ", ") + n;
    std::cerr << "slipbench: replay: run " << k << " of " << file
              << " is not reproduced: fields differ: " << names << " (largest relative difference "
              << rr.largest_rel_diff << ")";
    if (!rr.same_numerics)
      std::cerr << "; the file was written by slipbench "
                << (rr.file_version.empty() ? "(unknown version)" : rr.file_version)
                << ", which rounds differently from this " << SLIPBENCH_VERSION
                << " (the integrator changed in " << current_epoch_start()
                << "): differences at rounding level are expected";
    std::cerr << "\n";
    return kReplayDiffers;
  }
  return rr.outcome == Outcome::kOk ? 0 : 1;
}

int cmd_boundary(const std::vector<std::string>& args) {
  po::options_description opts("boundary options");
  std::vector<std::string> sets;
  std::string study;
  BoundaryOptions bo;
  opts.add_options()("help,h", "show this help")("key", with_default(bo.key), "the key to bisect")(
      "lo", with_default(bo.lo), "lower end (the criterion must hold)")(
      "hi", with_default(bo.hi), "upper end (the criterion must fail)")(
      "linear", "bisect linearly (default: in log space)")("tol", with_default(bo.rel_tol),
                                                           "relative width to stop at")(
      "inside", "criterion: outcome ok and bound_ratio <= 1 (default: outcome ok)")(
      "set", po::value<std::vector<std::string>>(&sets)->composing(),
      "override a study key: section.key=value (repeatable)")("quiet,q", kQuietHelp);
  po::options_description hidden;
  hidden.add_options()("study", po::value<std::string>(&study));
  const po::variables_map vm = parse_args(args, opts, hidden, "study", 1);
  if (vm.count("help")) {
    print_help(
        "slipbench boundary [STUDY.ini] [--key K] [--lo A] [--hi B] [--inside] "
        "[--set section.key=value ...]",
        opts,
        {"slipbench boundary studies/single_circle.ini --inside --tol 0.2",
         "slipbench boundary --key controller.v_star --lo 0.01 --hi 2 --linear --tol 0.1"});
    return 0;
  }
  bo.log = !vm.count("linear");
  bo.inside = vm.count("inside") > 0;
  if (!(bo.rel_tol > 0)) throw InputError("--tol: expected a number > 0");
  StudyFile f = study.empty() ? parse_study_text("", "<defaults>") : read_study_file(study);
  for (const auto& s : sets) apply_override(f, s);
  const BoundaryResult r = find_boundary(f, bo);
  std::cout << "slipbench boundary: " << bo.key
            << " (criterion: " << (bo.inside ? "ok and inside the ball" : "outcome ok") << ", "
            << r.evaluations << " runs)\n";
  if (!r.bracketed) {
    std::cout << "  no transition in [" << fmt(bo.lo) << ", " << fmt(bo.hi)
              << "]: the criterion must hold at lo and fail at hi; at lo " << r.lo_outcome
              << " (bound_ratio " << fmt(r.lo_bound_ratio) << "), at hi " << r.hi_outcome
              << " (bound_ratio " << fmt(r.hi_bound_ratio) << ")\n";
    return 1;
  }
  std::cout << "  boundary in (" << fmt(r.lo, "%.6g") << ", " << fmt(r.hi, "%.6g")
            << "]: " << r.lo_outcome << " (bound_ratio " << fmt(r.lo_bound_ratio) << ") at "
            << fmt(r.lo, "%.6g") << ", " << r.hi_outcome << " (bound_ratio "
            << fmt(r.hi_bound_ratio) << ") at " << fmt(r.hi, "%.6g") << "\n";
  return 0;
}

int cmd_merge(const std::vector<std::string>& args) {
  po::options_description opts("merge options");
  std::vector<std::string> files;
  opts.add_options()("help,h", "show this help")("force", "overwrite an existing OUT.h5")(
      "quiet,q", kQuietHelp);
  po::options_description hidden;
  hidden.add_options()("files", po::value<std::vector<std::string>>(&files));
  const po::variables_map vm = parse_args(args, opts, hidden, "files", -1);
  if (vm.count("help")) {
    print_help("slipbench merge OUT.h5 SHARD.h5 [SHARD.h5 ...] [--force]", opts,
               {"slipbench merge merged.h5 part0.h5 part1.h5"});
    return 0;
  }
  if (files.size() < 2)
    throw InputError("merge: usage: slipbench merge OUT.h5 SHARD.h5 [SHARD.h5 ...]");
  const std::vector<std::string> shards(files.begin() + 1, files.end());
  const long n = merge_results(files[0], shards, vm.count("force") > 0);
  std::cout << "slipbench merge: " << n << " runs from " << shards.size() << " files -> "
            << files[0] << "\n";
  return 0;
}

/// --workers and --worker-cmd of falsify and estimate (docs/INTERFACE.md 2.12).
struct WorkerArgs {
  int workers = 0;
  std::string cmd;
};

void add_worker_options(po::options_description& opts, WorkerArgs& w) {
  opts.add_options()("workers", po::value<int>(&w.workers),
                     "compute the runs in W worker processes (slipbench worker; default 0: "
                     "this process's threads)")(
      "worker-cmd", po::value<std::string>(&w.cmd),
      "the shell command that starts one worker (default: this binary's own worker, "
      "threads/W threads each; on SLURM e.g. 'srun -n1 -c4 --exclusive slipbench worker')");
}

/// A word for /bin/sh: single-quoted, a ' inside as '\''.
std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (const char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// The request's workers: --worker-cmd as given, else this binary's own
/// `worker` on this machine, the coordinator's threads shared among them.
void apply_workers(CommandRequest& r, const WorkerArgs& w, int threads) {
  r.workers = w.workers;
  r.worker_cmd = w.cmd;
  if (w.workers <= 0 || !w.cmd.empty()) return;
  std::error_code ec;
  const std::string exe = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  if (ec) throw IoError("--workers: cannot find this binary (/proc/self/exe); give --worker-cmd");
  const int each = std::max(1, worker_threads(threads, nullptr) / w.workers);
  // exec: the worker is the shell's process, so a lost one is reported by
  // its own status, without the shell's "Killed" line.
  r.worker_cmd = "exec " + shell_quote(exe) + " worker --threads " + std::to_string(each);
}

int cmd_worker(const std::vector<std::string>& args) {
  po::options_description opts("worker options");
  int threads = 0;
  opts.add_options()("help,h", "show this help")("threads", po::value<int>(&threads),
                                                 "threads per batch (default: all cores)")(
      "check",
      "print the version, protocol and threads a worker here would have, and exit (e.g. "
      "srun -n2 slipbench worker --check: do the nodes run this build?)")("quiet,q", kQuietHelp);
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(opts).run(), vm);
  po::notify(vm);
  if (vm.count("help")) {
    print_help("slipbench worker [--threads T] [--check]", opts, {"slipbench worker --check"},
               "A long-lived process that computes the runs of falsify and estimate --workers:\n"
               "it reads batches of (index, u) on stdin and writes packed rows on stdout (the\n"
               "protocol of docs/INTERFACE.md 2.12). The coordinator starts it, with\n"
               "--worker-cmd; it ends when its input does. (Started by hand, with a terminal\n"
               "as its stdin or stdout, it exits 2.)\n\n");
    return 0;
  }
  if (threads < 0) throw InputError("--threads " + std::to_string(threads) + ": expected >= 1");
  if (vm.count("check")) {
    std::cout << "slipbench worker: slipbench " << SLIPBENCH_VERSION << ", worker protocol "
              << kWorkerProtocol << ", " << worker_threads(threads, nullptr) << " threads\n";
    return 0;
  }
  if (isatty(STDIN_FILENO) || isatty(STDOUT_FILENO))
    throw InputError(
        "worker: its stdin and stdout are a coordinator's (falsify or estimate --workers "
        "starts it), not a terminal");
  return serve_worker(STDIN_FILENO, STDOUT_FILENO, threads);
}

/// The study file of falsify or estimate, with --seed (if given) and --set applied.
StudyFile study_with_overrides(const std::string& path, const po::variables_map& vm, long long seed,
                               const std::vector<std::string>& sets) {
  StudyFile f = read_study_file(path);
  if (vm.count("seed")) {
    if (seed < 0) throw InputError("--seed " + std::to_string(seed) + ": expected an integer >= 0");
    f.set("study.seed", std::to_string(seed), "--seed");
  }
  for (const auto& s : sets) apply_override(f, s);
  return f;
}

int cmd_falsify(const std::vector<std::string>& args) {
  po::options_description opts("falsify options");
  std::vector<std::string> sets;
  // Every default below is the options struct's own (falsify.hpp).
  FalsifyOptions fo;
  std::string out, study, require = require_name(fo.require_lemma1);
  long long seed = -1;
  int threads = 0;
  double threshold = NAN, every = kProgressEveryDefault;
  opts.add_options()("help,h", "show this help")("objective", with_default(fo.objective),
                                                 "the /runs metric to drive to its worst value")(
      "minimize", "search for its minimum")(
      "require", with_default(require),
      "lemma1: rank evaluations breaking Lemma 1's hypotheses last; none")(
      "budget", with_default(fo.budget), "total simulations")("method", with_default(fo.method),
                                                              "cmaes or random")(
      "threshold", po::value<double>(&threshold),
      "counter-example beyond this value (default 1 for a maximized *_ratio)")(
      "seed", po::value<long long>(&seed), "override study.seed (the search's seed)")(
      "threads", po::value<int>(&threads), "worker threads (default: all cores)")(
      "out,o", po::value<std::string>(&out), "results file (default: <study.name>.falsify.h5)")(
      "resume", "continue an interrupted search into --out")("force", "replace an existing --out")(
      "set", po::value<std::vector<std::string>>(&sets)->composing(),
      "override a study key: section.key=value (repeatable)")("json", "print JSON")(
      "quiet,q", kQuietHelp)("progress-every", with_default(every), kProgressEveryHelp);
  WorkerArgs workers;
  add_worker_options(opts, workers);
  po::options_description hidden;
  hidden.add_options()("study", po::value<std::string>(&study));
  const po::variables_map vm = parse_args(args, opts, hidden, "study", 1);
  if (vm.count("help")) {
    print_help("slipbench falsify STUDY.ini [options]", opts,
               {"slipbench falsify studies/falsify_example.ini --budget 40 --out falsify.h5",
                "slipbench falsify studies/falsify_example.ini --method random --budget 40 --json "
                "--out random.h5"});
    return 0;
  }
  if (study.empty())
    throw InputError("falsify: give a study file (its distributions are searched)");
  fo.require_lemma1 = parse_require(require, "--require");
  fo.minimize = vm.count("minimize") > 0;
  // An explicit NaN is no threshold (NaN in FalsifyOptions means the default).
  if (vm.count("threshold")) {
    if (std::isnan(threshold)) throw InputError("--threshold: expected a finite number");
    fo.threshold = threshold;
  }
  CommandRequest req = request("falsify", vm, study_with_overrides(study, vm, seed, sets), study,
                               out, threads, every);
  req.method = fo.method;
  req.options = fo;
  apply_workers(req, workers, threads);
  PreparedCommand pc(std::move(req));
  RunSummary sum;
  return drive_and_print(pc, vm.count("json") > 0, sum);
}

int cmd_estimate(const std::vector<std::string>& args) {
  po::options_description opts("estimate options");
  std::vector<std::string> sets;
  // Every default below is the options struct's own (estimate.hpp).
  EstimateOptions eo;
  std::string out, study, require = require_name(eo.require_lemma1);
  long long seed = -1;
  int threads = 0;
  double every = kProgressEveryDefault;
  opts.add_options()("help,h", "show this help")("event", po::value<std::string>(&eo.event),
                                                 "'METRIC > X' or 'METRIC < X'")(
      "require", with_default(require), "lemma1: the event needs Lemma 1's hypotheses held; none")(
      "method", with_default(eo.method), "subset or crude")("p0", with_default(eo.p0),
                                                            "conditional probability per level")(
      "per-level", with_default(eo.per_level), "simulations per level (crude: in all)")(
      "budget", po::value<long>(&eo.budget),
      "at most this many simulations in all (default: no limit)")(
      "seed", po::value<long long>(&seed), "override study.seed")(
      "threads", po::value<int>(&threads), "worker threads (default: all cores)")(
      "out,o", po::value<std::string>(&out), "results file (default: <study.name>.estimate.h5)")(
      "resume", "continue an interrupted estimation into --out")("force",
                                                                 "replace an existing --out")(
      "set", po::value<std::vector<std::string>>(&sets)->composing(),
      "override a study key: section.key=value (repeatable)")("json", "print JSON")(
      "quiet,q", kQuietHelp)("progress-every", with_default(every), kProgressEveryHelp);
  WorkerArgs workers;
  add_worker_options(opts, workers);
  po::options_description hidden;
  hidden.add_options()("study", po::value<std::string>(&study));
  const po::variables_map vm = parse_args(args, opts, hidden, "study", 1);
  if (vm.count("help")) {
    print_help("slipbench estimate STUDY.ini --event 'METRIC > X' [options]", opts,
               {"slipbench estimate studies/estimate_example.ini --event 'envelope_ratio > 0.8' "
                "--per-level 100 --out estimate.h5",
                "slipbench estimate studies/estimate_example.ini --event 'envelope_ratio > 0.8' "
                "--method crude --per-level 200 --json --out crude.h5"});
    return 0;
  }
  if (study.empty())
    throw InputError("estimate: give a study file (its distributions are integrated over)");
  eo.require_lemma1 = parse_require(require, "--require");
  // Given, 0 is refused (not given, the options' 0 means no limit).
  if (vm.count("budget") && eo.budget < 1)
    throw InputError("--budget " + std::to_string(eo.budget) + ": expected an integer >= 1");
  CommandRequest req = request("estimate", vm, study_with_overrides(study, vm, seed, sets), study,
                               out, threads, every);
  req.method = eo.method;
  req.options = eo;
  apply_workers(req, workers, threads);
  PreparedCommand pc(std::move(req));
  RunSummary sum;
  return drive_and_print(pc, vm.count("json") > 0, sum);
}

/// `slipbench plot ...` is `python3 -m slipbench.plot ...` (python/slipbench/
/// plot.py): the figures are drawn by matplotlib, so this only finds the
/// package built beside this binary (build/python) and execs Debian's
/// interpreter with it first on PYTHONPATH. Its exit status is plot's.
int cmd_plot(const std::vector<std::string>& args) {
#ifndef SLIPBENCH_PYTHON_DIR
  (void)args;
  throw InputError(
      "plot: this slipbench was built without its Python module (SLIPBENCH_PYTHON=OFF)");
#else
  std::string dir = SLIPBENCH_PYTHON_DIR;
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec && std::filesystem::exists(exe.parent_path() / "python" / "slipbench" / "plot.py", ec))
    dir = (exe.parent_path() / "python").string();
  const char* old = std::getenv("PYTHONPATH");
  const std::string path = dir + (old && *old ? ":" + std::string(old) : "");
  setenv("PYTHONPATH", path.c_str(), 1);
  // argv[0] is the full path: Python derives its prefix from it.
  std::vector<std::string> argv_s = {SLIPBENCH_PYTHON_EXECUTABLE, "-m", "slipbench.plot"};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::cout.flush();
  execv(SLIPBENCH_PYTHON_EXECUTABLE, argv.data());
  throw IoError(std::string("plot: cannot run ") + SLIPBENCH_PYTHON_EXECUTABLE + ": " +
                std::strerror(errno));
#endif
}

}  // namespace

int main(int argc, char** argv) {
  // A file-size limit (ulimit -f, quota-like sandboxes) then fails the write
  // with EFBIG, reported as an I/O error (exit 3), instead of killing us.
  signal(SIGXFSZ, SIG_IGN);
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    if (args.empty()) {
      std::cerr << kUsage;
      return 2;
    }
    const std::string cmd = args[0];
    args.erase(args.begin());
    if (cmd == "--help" || cmd == "-h" || cmd == "help") {
      std::cout << kUsage;
      return 0;
    }
    if (cmd == "--version") {
      std::cout << "slipbench " << SLIPBENCH_VERSION << "\n";
      return 0;
    }
    if (cmd == "simulate") return cmd_simulate(args);
    if (cmd == "run") return cmd_run(args);
    if (cmd == "report") return cmd_report(args);
    if (cmd == "replay") return cmd_replay(args);
    if (cmd == "merge") return cmd_merge(args);
    if (cmd == "boundary") return cmd_boundary(args);
    if (cmd == "falsify") return cmd_falsify(args);
    if (cmd == "estimate") return cmd_estimate(args);
    if (cmd == "plot") return cmd_plot(args);
    if (cmd == "worker") return cmd_worker(args);
    std::cerr << "slipbench: unknown command '" << one_line_message(cmd)
              << "' (commands: simulate, run, replay, report, merge, boundary, falsify, estimate, "
                 "plot, worker; "
                 "see slipbench "
                 "--help)\n";
    return 2;
  } catch (const IoError& e) {
    std::cerr << "slipbench: " << e.what() << "\n";
    if (hdf5_close_failed()) {
      // libhdf5 would crash closing the failed file at exit (io/results_file_internal.hpp).
      std::cout.flush();
      std::cerr.flush();
      _exit(3);
    }
    return 3;
  } catch (const InputError& e) {
    std::cerr << "slipbench: " << e.what() << "\n";
    return 2;
  } catch (const po::error& e) {
    std::cerr << "slipbench: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "slipbench: internal error: " << e.what() << "\n";
    return 4;
  }
}
