// Issue "Hardening 2": the findings of a hostile-user campaign, each turned
// into a test that fails on the code before the fix (run the through-the-
// binary tests against an earlier build with SLIPBENCH_UNDER_TEST=path).
//
//  1. a value longer than its /runs field is refused at validation (it made
//     `run` abort), and no exception leaves a worker of the pool;
//  2. temporaries and journals never follow a planted symbolic link;
//  3. no command replaces an existing output without --force, nor (even with
//     it) anything that is not a regular file, nor one of its own inputs;
//  4. a study file must be a regular file of at most 16 MiB (a FIFO hung,
//     a directory read as an empty study, /dev/zero exhausted memory);
//  5. memory follows the work, not the plan, and SIGINT acts at once;
//  6. a runaway run ends as time_limit after sim.max_cpu_seconds;
//  7. study.name is a safe file name; an unknown command is one line;
// and results files written before fields were read by name still open.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>

#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>

#include "../support/files.hpp"
#include "../support/proc.hpp"
#include "io/journal.hpp"
#include "io/results_file_internal.hpp"
#include "run/runner_internal.hpp"
#include "slipbench/report/report.hpp"
#include "slipbench/run/boundary.hpp"
#include "slipbench/run/replay.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/study/study_file.hpp"

using namespace slipbench;
using namespace slipbench::test;
namespace fs = std::filesystem;

namespace {

// Short runs, several path kinds; ~0.3 s on 2 cores.
const char* kStudy = R"([study]
name = h2
runs = 30
seed = 3
trajectories = 1
[contact]
eps = choice(0, 1e-6)
[controller]
v_star = uniform(0.03, 0.08)
R = 0.3
[path]
kind = choice(circle, rhombus)
fillet = 0.5
[sim]
t_end = 15
output_dt = 0.5
)";

const char* kOneRun = "[study]\nruns = 1\n[path]\nkind = circle\n[sim]\nt_end = 5\n";

std::string dir_for(const std::string& name) {
  return fresh_dir("hard2_", name);
}

bool is_symlink(const std::string& p) {
  std::error_code ec;
  return fs::is_symlink(fs::symlink_status(p, ec));
}

/// "x y; x y; ..." for n points on a circle of radius 3, `digits` decimals.
std::string circle_waypoints(int n, int digits) {
  std::string s;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * M_PI * k / n;
    char b[96];
    std::snprintf(b, sizeof b, "%s%.*f %.*f", k ? "; " : "", digits, 3 * std::cos(a), digits,
                  3 * std::sin(a));
    s += b;
  }
  return s;
}

Study study_of(const std::string& text) {
  return make_study(parse_study_text(text, "<test>"));
}

}  // namespace

// ---------------------------------------------------------------------------
// 1. The abort.

// 300 waypoints (4,500 characters) given with --set on a one-run circle
// study: `run` died with SIGABRT (exit 134) and left a 24-byte journal.
TEST(Abort, ValueLongerThanItsFieldIsRefusedAtValidation) {
  const std::string d = dir_for("long");
  const std::string study = write_file(d + "/one.ini", kOneRun);
  const std::string wp = circle_waypoints(300, 4);
  ASSERT_GT(wp.size(), kMaxWaypointsChars);
  for (const char* cmd : {"run", "simulate"}) {
    std::string err;
    const Exit e = run_child({cmd, study, "--set", "path.kind=spline", "--set",
                              "path.waypoints=" + wp, "--out", d + "/out.h5"},
                             d, nullptr, &err);
    EXPECT_TRUE(e.is(2)) << cmd << ": exit " << e.code << " signal " << e.signal << ": " << err;
    EXPECT_TRUE(one_line_error(err)) << cmd;
    EXPECT_NE(err.find("path.waypoints"), std::string::npos) << err;
    EXPECT_NE(err.find("at most 1023"), std::string::npos) << err;
    EXPECT_EQ(listing(d), std::set<std::string>({"one.ini", "child.out", "child.err"})) << cmd;
  }
  // One that fits is run and stored whole.
  const std::string fits = circle_waypoints(38, 9);
  ASSERT_LE(fits.size(), kMaxWaypointsChars);
  ASSERT_GT(fits.size(), 900u);
  std::string err;
  const Exit e = run_child({"run", study, "--set", "path.kind=spline", "--set",
                            "path.waypoints=" + fits, "--quiet", "--out", d + "/fits.h5"},
                           d, nullptr, &err);
  ASSERT_TRUE(ran(e)) << err;
  const ResultsReader r(d + "/fits.h5");
  std::vector<unsigned char> buf;
  r.read(0, 1, buf);
  EXPECT_EQ(r.schema().text(buf.data(), r.schema().find("path.waypoints")), fits);
  EXPECT_EQ(r.schema().text(buf.data(), r.schema().find("outcome")), "ok");
}

// A bug of ours inside the pool (here an injected exception in a worker)
// stops the study with a message; the finished runs stay in the journal and
// --resume completes the study exactly as an uninterrupted run.
TEST(Abort, AnExceptionInAWorkerStopsTheStudyAndKeepsTheJournal) {
  const std::string d = dir_for("worker");
  const Study st = study_of(kStudy);
  RunOptions ref;
  ref.out = d + "/ref.h5";
  ref.threads = 2;
  run_study(st, ref);
  RunOptions o;
  o.out = d + "/out.h5";
  o.threads = 2;
  o.before_run = [](long i) {
    if (i == 21) throw std::logic_error("injected bug");
  };
  std::string what;
  try {
    run_study(st, o);
    ADD_FAILURE() << "the injected exception did not stop the study";
  } catch (const InputError& e) {
    ADD_FAILURE() << "reported as bad input: " << e.what();
  } catch (const IoError& e) {
    ADD_FAILURE() << "reported as an I/O error: " << e.what();
  } catch (const std::runtime_error& e) {
    what = e.what();
  }
  EXPECT_NE(what.find("run 21"), std::string::npos) << what;
  EXPECT_NE(what.find("injected bug"), std::string::npos) << what;
  EXPECT_NE(what.find("kept in"), std::string::npos) << what;
  EXPECT_NE(what.find("--resume"), std::string::npos) << what;
  EXPECT_FALSE(fs::exists(o.out));
  ASSERT_TRUE(fs::exists(o.out + ".journal"));
  EXPECT_FALSE(journal_locked(o.out + ".journal"));
  // Header 24 bytes, then records of index, row and checksum.
  const long records = (static_cast<long>(fs::file_size(o.out + ".journal")) - 24) /
                       static_cast<long>(RowSchema::standard().row_size() + 16);
  EXPECT_GE(records, 10);
  // --resume (the hook gone): the same rows as the uninterrupted run.
  RunOptions r = o;
  r.before_run = nullptr;
  r.resume = true;
  const RunSummary s = run_study(st, r);
  EXPECT_EQ(s.already, records);
  EXPECT_EQ(rows_without_timing(o.out), rows_without_timing(ref.out));
  EXPECT_FALSE(fs::exists(o.out + ".journal"));
}

// The same at the very first run: nothing finished, nothing left behind, so
// a plain `run` afterwards is not refused.
TEST(Abort, AnExceptionBeforeAnyRunLeavesNothing) {
  const std::string d = dir_for("first");
  const Study st = study_of(kStudy);
  RunOptions o;
  o.out = d + "/out.h5";
  o.threads = 1;
  o.before_run = [](long) { throw std::bad_alloc(); };
  EXPECT_THROW(run_study(st, o), std::exception);
  EXPECT_EQ(listing(d), std::set<std::string>{});
  o.before_run = nullptr;
  EXPECT_NO_THROW(run_study(st, o));
  EXPECT_TRUE(fs::exists(o.out));
}

// ---------------------------------------------------------------------------
// 2. Symbolic links planted where slipbench writes.

// A link at the old fixed temporary name OUT.tmp: `run` wrote through it and
// renamed the link into place, so OUT pointed at the victim, overwritten.
TEST(Symlinks, RunNeverWritesThroughAPlantedTemporary) {
  const std::string d = dir_for("runtmp");
  const std::string study = write_file(d + "/s.ini", kStudy);
  const std::string victim = write_file(d + "/victim", "precious\n");
  const std::string out = d + "/out.h5";
  fs::create_symlink(victim, out + ".tmp");
  std::string err;
  const Exit e = run_child({"run", study, "--quiet", "--out", out}, d, nullptr, &err);
  ASSERT_TRUE(ran(e)) << err;
  EXPECT_EQ(bytes(victim), "precious\n");
  EXPECT_FALSE(is_symlink(out));
  EXPECT_EQ(ResultsReader(out).rows(), 30);
}

// simulate's temporary was OUT.tmp.<pid>: links planted for the next few
// hundred PIDs caught it.
TEST(Symlinks, SimulateNeverWritesThroughAPlantedTemporary) {
  const std::string d = dir_for("simtmp");
  const std::string study = write_file(d + "/one.ini", kOneRun);
  const std::string victim = write_file(d + "/victim", "precious\n");
  const std::string out = d + "/t.h5";
  long last = 0;
  std::ifstream("/proc/sys/kernel/ns_last_pid") >> last;
  for (long p = last + 1; p <= last + 400; ++p)
    fs::create_symlink(victim, out + ".tmp." + std::to_string(p));
  std::string err;
  const Exit e = run_child({"simulate", study, "--quiet", "--out", out}, d, nullptr, &err);
  ASSERT_TRUE(ran(e)) << err;
  EXPECT_EQ(bytes(victim), "precious\n");
  EXPECT_FALSE(is_symlink(out));
  EXPECT_TRUE(fs::is_regular_file(out));
}

// --resume with OUT.journal a link to a small file truncated and overwrote
// the file; a FIFO or a hard link there is refused too.
TEST(Symlinks, JournalThatIsNotARegularFileOfOursIsRefused) {
  const std::string d = dir_for("journal");
  const std::string study = write_file(d + "/s.ini", kStudy);
  const std::string out = d + "/out.h5";
  const std::string victim = write_file(d + "/victim", "precious\n");
  struct Case {
    std::string what;
    std::function<void()> plant;
  };
  const std::vector<Case> cases = {
      {"symbolic link", [&] { fs::create_symlink(victim, out + ".journal"); }},
      {"dangling symbolic link", [&] { fs::create_symlink(d + "/nowhere", out + ".journal"); }},
      {"hard link", [&] { fs::create_hard_link(victim, out + ".journal"); }},
      {"FIFO", [&] { mkfifo((out + ".journal").c_str(), 0644); }},
  };
  for (const Case& c : cases) {
    fs::remove(out + ".journal");
    c.plant();
    for (const char* mode : {"--resume", "--force"}) {
      std::string err;
      const Exit e =
          run_child({"run", study, mode, "--quiet", "--out", out}, d, nullptr, &err, -1, 30);
      EXPECT_FALSE(e.timed_out) << c.what << " " << mode << ": hung";
      if (std::string(mode) == "--force" && c.what == "hard link") {
        // --force removes the name OUT.journal (never the file it shares
        // with the victim) and runs.
        EXPECT_TRUE(ran(e)) << c.what << " " << mode << ": " << err;
      } else {
        EXPECT_TRUE(e.is(2)) << c.what << " " << mode << ": exit " << e.code << ": " << err;
        EXPECT_TRUE(one_line_error(err)) << c.what;
      }
      EXPECT_EQ(bytes(victim), "precious\n") << c.what << " " << mode;
      fs::remove(out);
      if (!fs::exists(fs::symlink_status(out + ".journal"))) c.plant();
    }
  }
  EXPECT_EQ(bytes(victim), "precious\n");
}

// ---------------------------------------------------------------------------
// 3. Outputs.

// Every command that writes refuses an existing output without --force
// (simulate replaced it, even its own study file), and replaces it with.
TEST(Outputs, ExistingOutputNeedsForce) {
  const std::string d = dir_for("exists");
  const std::string study = write_file(d + "/s.ini", kStudy);
  const std::string one = write_file(d + "/one.ini", kOneRun);
  const std::string results = d + "/r.h5";
  ASSERT_TRUE(ran(run_child({"run", study, "--quiet", "--out", results}, d)));
  const std::string shard0 = d + "/p0.h5";
  ASSERT_TRUE(ran(run_child({"run", study, "--quiet", "--shard", "0/1", "--out", shard0}, d)));
  const std::string taken = d + "/taken.h5";
  struct Cmd {
    std::string what;
    std::vector<std::string> args;
  };
  const std::vector<Cmd> cmds = {
      {"simulate", {"simulate", one, "--quiet", "--out", taken}},
      {"run", {"run", study, "--quiet", "--out", taken}},
      {"replay", {"replay", results, "--run", "2", "--out", taken}},
      {"merge", {"merge", taken, shard0}},
  };
  for (const Cmd& c : cmds) {
    write_file(taken, "keep me\n");
    std::string err;
    Exit e = run_child(c.args, d, nullptr, &err);
    EXPECT_TRUE(e.is(2)) << c.what << ": exit " << e.code << ": " << err;
    EXPECT_TRUE(one_line_error(err)) << c.what;
    EXPECT_NE(err.find("--force"), std::string::npos) << c.what << ": " << err;
    EXPECT_EQ(bytes(taken), "keep me\n") << c.what;
    std::vector<std::string> forced = c.args;
    forced.push_back("--force");
    e = run_child(forced, d, nullptr, &err);
    EXPECT_TRUE(ran(e)) << c.what << " --force: " << err;
    EXPECT_NE(bytes(taken), "keep me\n") << c.what << " --force";
  }
}

// With --force still nothing but a regular file is replaced: not a symbolic
// link (nor its target), a FIFO, a directory or a device node (as root,
// `--out /dev/null --force` would have replaced /dev/null).
TEST(Outputs, ForceReplacesOnlyRegularFiles) {
  const std::string d = dir_for("nonregular");
  const std::string study = write_file(d + "/s.ini", kStudy);
  const std::string one = write_file(d + "/one.ini", kOneRun);
  const std::string victim = write_file(d + "/victim", "precious\n");
  const std::string results = d + "/r.h5";
  ASSERT_TRUE(ran(run_child({"run", study, "--quiet", "--out", results}, d)));
  struct Target {
    std::string what, path;
    std::function<bool()> still_there;
  };
  std::vector<Target> targets;
  {
    const std::string p = d + "/link.h5";
    fs::create_symlink(victim, p);
    targets.push_back({"symbolic link", p, [p] { return is_symlink(p); }});
  }
  {
    const std::string p = d + "/fifo.h5";
    mkfifo(p.c_str(), 0644);
    targets.push_back({"FIFO", p, [p] {
                         struct stat st {};
                         return lstat(p.c_str(), &st) == 0 && S_ISFIFO(st.st_mode);
                       }});
  }
  {
    const std::string p = d + "/dir.h5";
    fs::create_directories(p);
    targets.push_back({"directory", p, [p] { return fs::is_directory(p); }});
  }
  {
    // A character device like /dev/null, where mknod is permitted (root).
    const std::string p = d + "/null.h5";
    if (mknod(p.c_str(), S_IFCHR | 0666, makedev(1, 3)) == 0)
      targets.push_back({"character device", p, [p] {
                           struct stat st {};
                           return lstat(p.c_str(), &st) == 0 && S_ISCHR(st.st_mode);
                         }});
  }
  int refusals = 0;
  for (const Target& t : targets) {
    const std::vector<std::vector<std::string>> cmds = {
        {"simulate", one, "--quiet", "--force", "--out", t.path},
        {"run", study, "--quiet", "--force", "--out", t.path},
        {"replay", results, "--run", "1", "--force", "--out", t.path},
        {"merge", t.path, results, "--force"},
    };
    for (const auto& c : cmds) {
      std::string err;
      const Exit e = run_child(c, d, nullptr, &err, -1, 60);
      EXPECT_FALSE(e.timed_out) << t.what << ": " << c[0] << " hung";
      EXPECT_TRUE(e.is(3)) << t.what << ": " << c[0] << ": exit " << e.code << ": " << err;
      EXPECT_TRUE(one_line_error(err)) << t.what << ": " << c[0];
      EXPECT_TRUE(t.still_there()) << t.what << ": " << c[0] << " replaced it";
      EXPECT_EQ(bytes(victim), "precious\n") << t.what << ": " << c[0];
      refusals += e.is(3);
    }
  }
  std::printf("[figures] --force onto %zu kinds of non-regular file x 4 commands: %d refusals\n",
              targets.size(), refusals);
}

// A command never writes onto one of its inputs (`simulate own.ini --out
// own.ini` exited 0 and left an HDF5 file), also through a hard link.
TEST(Outputs, NeverOntoItsOwnInput) {
  const std::string d = dir_for("own");
  const std::string own = write_file(d + "/own.ini", kOneRun);
  fs::create_hard_link(own, d + "/alias.ini");
  const std::string results = d + "/r.h5";
  ASSERT_TRUE(ran(run_child({"run", own, "--quiet", "--out", results}, d)));
  const std::string rbytes = bytes(results);
  const std::vector<std::vector<std::string>> cmds = {
      {"simulate", own, "--out", own},
      {"simulate", own, "--out", own, "--force"},
      {"simulate", own, "--out", d + "/alias.ini", "--force"},
      {"run", own, "--out", own, "--force"},
      {"run", own, "--out", d + "/alias.ini", "--resume"},
      {"replay", results, "--run", "0", "--out", results, "--force"},
      {"merge", results, results, "--force"},
  };
  for (const auto& c : cmds) {
    std::string err;
    const Exit e = run_child(c, d, nullptr, &err);
    std::string what;
    for (const auto& a : c) what += a + " ";
    EXPECT_TRUE(e.is(2)) << what << ": exit " << e.code << ": " << err;
    EXPECT_TRUE(one_line_error(err)) << what;
    EXPECT_EQ(bytes(own), kOneRun) << what;
    EXPECT_EQ(bytes(results), rbytes) << what;
  }
}

// ---------------------------------------------------------------------------
// 4. Study files that never end.

TEST(Inputs, StudyFileMustBeARegularFileOfBoundedSize) {
  const std::string d = dir_for("inputs");
  const std::string fifo = d + "/fifo.ini";
  mkfifo(fifo.c_str(), 0644);
  fs::create_directories(d + "/dir.ini");
  const std::string big = d + "/big.ini";
  {
    // A valid study padded with comments past 16 MiB.
    std::ofstream f(big);
    f << kOneRun;
    const std::string line(1023, '#');
    for (int k = 0; k < 17 * 1024; ++k) f << line << "\n";
  }
  struct Case {
    std::string what, path, says;
  };
  const std::vector<Case> cases = {
      {"FIFO", fifo, "FIFO"},
      {"directory", d + "/dir.ini", "directory"},
      {"/dev/zero", "/dev/zero", "character device"},
      {"17 MiB file", big, "16 MiB"},
  };
  for (const Case& c : cases) {
    for (const std::string cmd : {"run", "simulate", "boundary"}) {
      std::vector<std::string> args = {cmd, c.path};
      if (cmd != "boundary") args.insert(args.end(), {"--out", d + "/o.h5"});
      std::string err;
      const Exit e = run_child(args, d, nullptr, &err, -1, 20);
      EXPECT_FALSE(e.timed_out) << c.what << ": " << cmd << " hung";
      EXPECT_TRUE(e.is(2)) << c.what << ": " << cmd << ": exit " << e.code << " signal " << e.signal
                           << ": " << err;
      EXPECT_TRUE(one_line_error(err)) << c.what << ": " << cmd;
      EXPECT_NE(err.find(c.path), std::string::npos) << err;
      EXPECT_NE(err.find(c.says), std::string::npos) << err;
      EXPECT_LT(e.max_rss_kb, 200 * 1024 + (kSanitized ? 800 * 1024 : 0)) << c.what;
      EXPECT_FALSE(fs::exists(d + "/o.h5"));
    }
  }
  // A missing study file stays an I/O error (exit 3).
  std::string err;
  EXPECT_TRUE(run_child({"run", d + "/missing.ini", "--out", d + "/o.h5"}, d, nullptr, &err).is(3))
      << err;
}

// ---------------------------------------------------------------------------
// 5. The plan is streamed.

// --runs 1e9 on a tiny study used 12 GB before the first run and SIGINT took
// 100 s to act. Memory must stay that of the work done, and SIGINT act
// within a second (plus the runs in flight, here milliseconds each).
TEST(Plan, MemoryAndSigintDoNotDependOnThePlannedRuns) {
  const std::string d = dir_for("plan");
  const std::string study =
      write_file(d + "/tiny.ini",
                 "[study]\nruns = 1\n[path]\nkind = circle\n[sim]\nt_end = 20\noutput_dt = 1\n");
  for (const char* runs : {"1000000000", "300000000"}) {
    const std::string out = d + "/out.h5";
    fs::remove(out);
    Child c({"run", study, "--runs", runs, "--quiet", "--out", out}, d + "/o", d + "/e");
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    ASSERT_TRUE(c.running()) << c.err();
    const auto t0 = std::chrono::steady_clock::now();
    c.signal(SIGINT);
    const Exit e = c.wait(60);
    const double stop_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_TRUE(e.is(130)) << runs << ": exit " << e.code << " signal " << e.signal << " "
                           << c.err();
    EXPECT_LT(stop_s, kSanitized ? 3.0 : 1.0) << runs;
    EXPECT_LT(e.max_rss_kb, (kSanitized ? 1000 : 200) * 1024) << runs;
    ResultsReader r(out);
    EXPECT_GT(r.rows(), 10) << runs;
    EXPECT_FALSE(r.meta().complete);
    EXPECT_EQ(std::to_string(r.meta().runs_planned), runs);
    std::printf(
        "[figures] --runs %s: %ld runs done in 1.5 s, SIGINT took %.2f s, peak RSS %ld MB\n", runs,
        r.rows(), stop_s, e.max_rss_kb / 1024);
  }
}

// ---------------------------------------------------------------------------
// 6. A runaway run.

// A huge gain makes every step tiny: here controller.k3 = 1e6 on a circle
// takes 7.7-8.6 s of CPU for 1.2e6 steps (0.7e6 rejected)
// with the finite-difference Jacobian (sim.jacobian = fd; with the exact
// one, the default since 0.4, this run is no longer a runaway) and the
// algebraic slip rows in the error test (sim.error_test = all; without them,
// the default since 0.12, it is not one either: 181 steps, 3 ms).
// With sim.max_cpu_seconds it ends as time_limit and the study goes on.
TEST(Runaway, RunEndsAsTimeLimitAfterMaxCpuSeconds) {
  const std::string d = dir_for("runaway");
  const std::string study = write_file(d + "/s.ini", R"([study]
runs = 1
sampler = grid
[controller]
v_star = 0.05
R = 2
k3 = grid(1, 1e6)
[path]
kind = circle
radius = 2.5
[initial]
d0 = 0.05
alpha0 = 0.1
[sim]
t_end = 120
max_cpu_seconds = 0.5
jacobian = fd
error_test = all
)");
  std::string out, err;
  const Exit e = run_child({"run", study, "--quiet", "--out", d + "/r.h5"}, d, &out, &err, -1, 60);
  ASSERT_TRUE(e.is(1)) << "one run is not ok: " << err;
  EXPECT_LT(e.seconds, 10.0);
  const ResultsReader r(d + "/r.h5");
  ASSERT_EQ(r.rows(), 2);
  std::vector<unsigned char> buf;
  r.read(0, 2, buf);
  const RowSchema& s = r.schema();
  for (long i = 0; i < 2; ++i) {
    const unsigned char* row = buf.data() + i * s.row_size();
    const double k3 = s.number(row, s.find("controller.k3"));
    const std::string oc = s.text(row, s.find("outcome"));
    EXPECT_EQ(s.number(row, s.find("sim.max_cpu_seconds")), 0.5);
    if (k3 == 1) {
      EXPECT_EQ(oc, "ok");
    } else {
      EXPECT_EQ(oc, "time_limit");
      const double cpu = s.number(row, s.find("cpu_seconds"));
      EXPECT_GE(cpu, 0.5);
      EXPECT_LT(cpu, 2.0);
      EXPECT_LT(s.number(row, s.find("t_reached")), 120.0);
    }
  }
  EXPECT_NE(out.find("time_limit 1"), std::string::npos) << out;
  // The key is validated like every other.
  EXPECT_TRUE(run_child({"simulate", study, "--set", "sim.max_cpu_seconds=-1", "--set",
                         "controller.k3=1", "--out", d + "/x.h5"},
                        d, nullptr, &err)
                  .is(2))
      << err;
}

// ---------------------------------------------------------------------------
// 7. Minor.

TEST(Minor, StudyNameIsASafeFileName) {
  const std::string d = dir_for("name");
  for (const char* name : {"..", ".hidden", "a/b", "-x", "a..b", "sp ace", "~home"}) {
    const std::string study = write_file(
        d + "/s.ini", std::string("[study]\nname = ") + name + "\nruns = 1\n[sim]\nt_end = 1\n");
    std::string err;
    const Exit e = run_child({"run", study, "--quiet"}, d, nullptr, &err, -1, 60, d);
    EXPECT_TRUE(e.is(2)) << name << ": exit " << e.code << ": " << err;
    EXPECT_TRUE(one_line_error(err)) << name;
    EXPECT_NE(err.find("study.name"), std::string::npos) << err;
    EXPECT_EQ(listing(d), std::set<std::string>({"s.ini", "child.out", "child.err"})) << name;
  }
  const std::string study =
      write_file(d + "/s.ini", "[study]\nname = ok_name-1.2\nruns = 1\n[sim]\nt_end = 1\n");
  std::string err;
  EXPECT_TRUE(ran(run_child({"run", study, "--quiet"}, d, nullptr, &err, -1, 60, d))) << err;
  EXPECT_TRUE(fs::exists(d + "/ok_name-1.2.h5"));
}

TEST(Minor, UnknownCommandIsOneLine) {
  const std::string d = dir_for("cmd");
  std::string out, err;
  const Exit e = run_child({"frobnicate", "x"}, d, &out, &err);
  EXPECT_TRUE(e.is(2));
  EXPECT_TRUE(one_line_error(err));
  EXPECT_NE(err.find("frobnicate"), std::string::npos);
  EXPECT_NE(err.find("--help"), std::string::npos);
  EXPECT_EQ(out, "");
}

// ---------------------------------------------------------------------------
// Fields read by name: a results file of slipbench 0.1.0 (before
// sim.max_cpu_seconds existed) opens, reports, replays, resumes and merges.

TEST(ByName, ResultsFileOfTheEarlierFormatStillOpens) {
  const std::string d = dir_for("byname");
  const std::string old = d + "/old.h5";
  fs::copy_file(std::string(SLIPBENCH_TEST_DATA) + "/results_format2_v010.h5", old);
  const std::string before = bytes(old);
  const ResultsReader r(old);
  EXPECT_FALSE(r.has_field("sim.max_cpu_seconds"));
  EXPECT_TRUE(r.has_field("bound_ratio"));
  ASSERT_EQ(r.rows(), 6);
  std::vector<unsigned char> buf;
  r.read(0, 6, buf);
  const RowSchema& s = r.schema();
  // Each stored row is the run this slipbench computes for the same study
  // (runs are pure functions of study, seed and index; a file without the
  // sim.jacobian field is recomputed with sim.jacobian = fd, as 0.1.0 did,
  // and one written before 0.11 with sim.integrator = rosenbrock, RODAS4P):
  // keys and outcome exactly, the metric to rounding (the stages' LU has
  // rounded differently since issue 26: bound_ratio here is 1e-11 … 2e-6,
  // e_ult at the integration's noise floor, so the tolerance is absolute at
  // atol / r* ≈ 4e-9 plus a relative 1e-4); the missing field reads as "not
  // recorded".
  const Study st = study_from_results(r, old);
  for (long i = 0; i < 6; ++i) {
    const unsigned char* row = buf.data() + i * s.row_size();
    std::vector<unsigned char> now(s.row_size());
    compute_row(st, i, s, now.data());
    EXPECT_TRUE(std::isnan(s.number(row, s.find("sim.max_cpu_seconds"))));
    for (const char* k : {"index", "contact.eps", "controller.v_star", "path.fillet"})
      EXPECT_EQ(s.number(row, s.find(k)), s.number(now.data(), s.find(k))) << k;
    EXPECT_EQ(s.text(row, s.find("path.kind")), s.text(now.data(), s.find("path.kind")));
    EXPECT_EQ(s.text(row, s.find("outcome")), s.text(now.data(), s.find("outcome")));
    const double a = s.number(row, s.find("bound_ratio")),
                 b = s.number(now.data(), s.find("bound_ratio"));
    EXPECT_NEAR(a, b, 1e-8 + 1e-4 * std::abs(a)) << "run " << i;
  }
  std::string out, err;
  EXPECT_TRUE(run_child({"report", old}, d, &out, &err).is(0)) << err;
  EXPECT_NE(out.find("6 runs"), std::string::npos) << out;
  // Its runs are of another numerics epoch (util/numerics_version.hpp):
  // the replay, with the methods it was computed with, differs at rounding
  // level, and says why.
  EXPECT_TRUE(run_child({"replay", old, "--run", "3", "--out", d + "/t.h5"}, d, &out, &err).is(5))
      << err;
  EXPECT_NE(out.find("run 3 of"), std::string::npos) << out;
  EXPECT_NE(err.find("written by slipbench 0.1.0"), std::string::npos) << err;
  EXPECT_NE(err.find("largest relative difference"), std::string::npos) << err;
  // --resume is refused (its runs used the finite-difference Jacobian of
  // slipbench < 0.4, new ones would not) and leaves it byte for byte.
  EXPECT_TRUE(run_child({"run", std::string(SLIPBENCH_TEST_DATA) + "/results_format2_v010.ini",
                         "--resume", "--quiet", "--out", old},
                        d, &out, &err)
                  .is(2))
      << err;
  EXPECT_NE(err.find("before 0.4"), std::string::npos) << err;
  EXPECT_EQ(bytes(old), before);
  // A partial file of that version (rows 0-2 of it, as an interrupted run
  // left it) is refused the same way, untouched.
  {
    ResultsMeta pm = r.meta();
    pm.complete = false;
    ResultsWriter w(d + "/partial.h5", pm, r.schema(), false);
    w.append(buf.data(), 3);
    w.commit();
    const std::string pbytes = bytes(d + "/partial.h5");
    const std::string ini = std::string(SLIPBENCH_TEST_DATA) + "/results_format2_v010.ini";
    EXPECT_TRUE(
        run_child({"run", ini, "--resume", "--quiet", "--out", d + "/partial.h5"}, d, &out, &err)
            .is(2))
        << err;
    EXPECT_EQ(bytes(d + "/partial.h5"), pbytes);
  }
  EXPECT_TRUE(run_child({"merge", d + "/m.h5", old}, d, &out, &err).is(0)) << err;
  const ResultsReader m(d + "/m.h5");
  EXPECT_TRUE(m.has_field("sim.max_cpu_seconds"));
  // Its rows are 0.1.0's: the merged file says so, so that --resume refuses
  // to add this build's rows to it.
  EXPECT_EQ(m.meta().version, r.meta().version);
  EXPECT_EQ(rows_without_timing(d + "/m.h5"), rows_without_timing(old));
}
