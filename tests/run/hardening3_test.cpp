// Issue 21 ("Hardening 3"), the points in the engine and the adaptive
// strategies, end to end through the binary:
//   1. --threads far above the cores: one warning line, the same results;
//   2. a huge budget or level costs no memory before the first simulation,
//      and SIGINT stops it at once;
//   8. cpu_seconds is refused as an objective or event (it depends on the
//      machine); a huge --event is not echoed whole;
//   9. estimate: --budget, a progress line, "not rare" said with its
//      interval, JSON when interrupted.
// Each fails on the code before the issue (run with SLIPBENCH_UNDER_TEST).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/math/distributions/beta.hpp>
#include <filesystem>
#include <thread>

#include "../support/files.hpp"
#include "../support/proc.hpp"

using namespace slipbench;
using namespace slipbench::test;
namespace fs = std::filesystem;

namespace {

// Three random keys on a short filleted rhombus lap: a few ms a run.
const char* kStudy = R"([study]
name = h3
seed = 5
[controller]
v_star = uniform(0.02, 0.1)
R = 0.2
[path]
kind = rhombus
fillet = uniform(0.25, 1)
[initial]
d0 = uniform(-0.1, 0.1)
[sim]
t_end = 10
output_dt = 0.5
)";

std::string dir_for(const std::string& name) {
  return fresh_dir("hardening3_", name);
}

std::string with_out(std::vector<std::string> a, const std::string& out,
                     std::vector<std::string>& args) {
  a.insert(a.end(), {"--out", out});
  args = a;
  return out;
}

/// The JSON of a command without its timing and output name.
std::string json_head(const std::string& out) {
  const auto p = out.find(", \"out\"");
  return p == std::string::npos ? out : out.substr(0, p);
}

/// Runs the binary with stderr on a pseudo-terminal (so that the progress
/// line is on, as for a user at a terminal); returns what it wrote there.
std::string stderr_on_a_tty(const std::vector<std::string>& args, int& code) {
  int master = -1, slave = -1;
  if (openpty(&master, &slave, nullptr, nullptr, nullptr) != 0) return "openpty failed";
  std::vector<std::string> a = {binary_under_test()};
  a.insert(a.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& x : a) argv.push_back(x.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, 1);
    dup2(slave, 2);
    close(master);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(slave);
  std::string text;
  char buf[4096];
  for (;;) {
    pollfd p{master, POLLIN, 0};
    if (poll(&p, 1, 120000) <= 0) break;
    const ssize_t n = read(master, buf, sizeof buf);
    if (n <= 0) break;  // EIO once the child has closed the terminal
    text.append(buf, static_cast<std::size_t>(n));
  }
  close(master);
  int st = 0;
  waitpid(pid, &st, 0);
  code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return text;
}

}  // namespace

// Point 1: 100000 threads crashed falsify and estimate in libtbbmalloc
// (exit 139) after TBB's multi-line warning. Now the request is cut to the
// cores with one line, and the results are those of any thread count.
TEST(Hardening3, ThreadsBeyondTheCoresAreCutWithOneWarningLine) {
  const std::string d = dir_for("threads");
  const std::string study = write_file(d + "/s.ini", kStudy);
  const std::vector<std::vector<std::string>> commands = {
      {"falsify", study, "--budget", "12", "--json"},
      {"estimate", study, "--event", "envelope_ratio > 0.9", "--per-level", "10", "--p0", "0.2",
       "--json"},
      {"run", study, "--runs", "6", "--quiet"},
  };
  int n = 0;
  for (const auto& c : commands) {
    std::vector<std::string> many, one;
    const std::string a = with_out(c, d + "/many" + std::to_string(n) + ".h5", many);
    const std::string b = with_out(c, d + "/one" + std::to_string(n) + ".h5", one);
    many.insert(many.end(), {"--threads", "100000"});
    one.insert(one.end(), {"--threads", "1"});
    std::string out, err, out1, err1;
    const Exit e = run_child(many, d, &out, &err);
    EXPECT_TRUE(ran(e)) << c[0] << ": exit " << e.code << " signal " << e.signal << ": " << err;
    EXPECT_EQ(lines(err), 1) << c[0] << ": " << err;
    EXPECT_NE(err.find("warning: threads = 100000 is more than the"), std::string::npos) << err;
    EXPECT_EQ(err.find("TBB"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(a + ".journal")) << c[0];
    ASSERT_TRUE(ran(run_child(one, d, &out1, &err1))) << err1;
    EXPECT_TRUE(rows_without_timing(a) == rows_without_timing(b)) << c[0];
    ++n;
  }
}

// Point 2: falsify --budget 1e8 made 1e7 exploration points and their rows
// (19.7 GB) before its first simulation and took 46 s to stop on SIGINT;
// estimate --per-level 1e7 the same (20.5 GB, 78 s). Now the points and rows
// are made block by block: the first simulations come at once, in little
// memory, and SIGINT ends the command within seconds. Outside the
// sanitizers the child's address space is capped at 4 GB, so that the old
// code fails with bad_alloc here instead of taking the machine's memory.
TEST(Hardening3, AHugeBudgetCostsNoMemoryBeforeItsFirstSimulation) {
  const std::string d = dir_for("memory");
  const std::string study = write_file(d + "/s.ini", kStudy);
  const long as_limit = kSanitized ? -1 : 4L << 30;
  const std::vector<std::vector<std::string>> commands = {
      {"falsify", study, "--budget", "100000000"},
      {"estimate", study, "--event", "envelope_ratio > 2", "--per-level", "1000000"},
      {"estimate", study, "--event", "envelope_ratio > 2", "--method", "crude", "--per-level",
       "10000000"},
  };
  int n = 0;
  for (const auto& c : commands) {
    std::vector<std::string> args;
    const std::string out = with_out(c, d + "/m" + std::to_string(n++) + ".h5", args);
    args.insert(args.end(), {"--threads", "1", "--quiet"});
    Child ch(args, d + "/o", d + "/e", -1, "", as_limit);
    // A few finished simulations in the journal (header 24 bytes, a row
    // is over 1 kB): the first ones came.
    std::error_code ec;
    const auto t0 = std::chrono::steady_clock::now();
    while (ch.running() && !(fs::file_size(out + ".journal", ec) > 8000 && !ec) &&
           std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_TRUE(ch.running()) << c[0] << " ended before its first simulations: " << ch.err();
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 30)
        << c[0] << ": no simulation within 30 s";
    const auto ts = std::chrono::steady_clock::now();
    ch.signal(SIGINT);
    const Exit e = ch.wait(60);
    const double stop_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    EXPECT_TRUE(e.is(130)) << c[0] << ": exit " << e.code << ": " << ch.err();
    EXPECT_LT(stop_s, 10) << c[0] << " took " << stop_s << " s to stop";
    EXPECT_LT(e.max_rss_kb, kSanitized ? 2000000 : 600000) << c[0];
    std::printf("[figures] %s %s: peak RSS %ld MB, stopped %.2f s after SIGINT\n", c[0].c_str(),
                c[c.size() - 1].c_str(), e.max_rss_kb / 1024, stop_s);
    EXPECT_FALSE(ResultsReader(out).meta().complete);
  }
  // A subset level is held in memory: more than 1e6 points a level is
  // refused with one line (crude Monte Carlo streams, up to 1e7).
  std::string err;
  const Exit e = run_child({"estimate", study, "--event", "envelope_ratio > 2", "--per-level",
                            "10000000", "--out", d + "/big.h5"},
                           d, nullptr, &err);
  EXPECT_TRUE(e.is(2)) << err;
  EXPECT_TRUE(one_line_error(err));
  EXPECT_NE(err.find("--per-level 10000000: expected an integer in [10, 1e6]"), std::string::npos)
      << err;
}

// Point 8: a search or estimate driven by the machine's CPU time would not
// replay or resume; a 100 kB --event is not echoed whole.
TEST(Hardening3, CpuSecondsIsNoObjectiveAndAHugeEventIsNotEchoed) {
  const std::string d = dir_for("cpu");
  const std::string study = write_file(d + "/s.ini", kStudy);
  const std::vector<std::vector<std::string>> cases = {
      {"falsify", study, "--objective", "cpu_seconds"},
      {"estimate", study, "--event", "cpu_seconds > 0.01"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> a;
    with_out(c, d + "/x.h5", a);
    std::string err;
    const Exit e = run_child(a, d, nullptr, &err);
    EXPECT_TRUE(e.is(2)) << err;
    EXPECT_TRUE(one_line_error(err));
    EXPECT_NE(err.find("CPU time"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(d + "/x.h5.journal"));
  }
  for (const std::string& event :
       {std::string(100000, 'x') + " > 1", "envelope_ratio > " + std::string(100000, '9') + "x"}) {
    std::string err;
    const Exit e =
        run_child({"estimate", study, "--event", event, "--out", d + "/y.h5"}, d, nullptr, &err);
    EXPECT_TRUE(e.is(2)) << err.substr(0, 300);
    EXPECT_TRUE(one_line_error(err)) << err.substr(0, 300);
    EXPECT_LT(err.size(), 400u) << err.substr(0, 300);
    EXPECT_NE(err.find("bytes"), std::string::npos) << err;  // says how long it was
  }
}

// Point 9: --budget bounds an estimate; one that runs out says "not
// estimated" with the bound its levels support, and replays from its file.
TEST(Hardening3, EstimateBudgetEndsWithABoundNotAnEstimate) {
  const std::string d = dir_for("budget");
  const std::string study = write_file(d + "/s.ini", kStudy);
  const std::vector<std::string> base = {"estimate",    study, "--event", "envelope_ratio > 2",
                                         "--per-level", "20",  "--p0",    "0.1",
                                         "--budget",    "50",  "--quiet"};
  std::vector<std::string> a;
  const std::string out = with_out(base, d + "/b.h5", a);
  std::string text, err;
  ASSERT_TRUE(run_child(a, d, &text, &err).is(0)) << err;
  EXPECT_NE(text.find("not estimated: the budget of 50 simulations ran out; p < "),
            std::string::npos)
      << text;
  EXPECT_EQ(ResultsReader(out).rows(), 50);
  EXPECT_TRUE(ResultsReader(out).meta().complete);
  a.push_back("--json");
  a.push_back("--resume");
  ASSERT_TRUE(run_child(a, d, &text, &err).is(0)) << err;
  EXPECT_NE(text.find("\"budget_exhausted\": true"), std::string::npos) << text;
  EXPECT_NE(text.find("\"simulations\": 50"), std::string::npos) << text;
  EXPECT_NE(text.find("\"finished\": false"), std::string::npos) << text;
  // The same estimation without --resume: the identical result.
  std::vector<std::string> b;
  with_out(base, d + "/c.h5", b);
  b.push_back("--json");
  std::string text2;
  ASSERT_TRUE(run_child(b, d, &text2, &err).is(0)) << err;
  EXPECT_EQ(json_head(text), json_head(text2));
  // Crude Monte Carlo takes the budget's points, weighted to sum to 1.
  std::vector<std::string> c;
  const std::string crude =
      with_out({"estimate", study, "--event", "envelope_ratio > 0.9", "--method", "crude",
                "--per-level", "500", "--budget", "40", "--json"},
               d + "/crude.h5", c);
  ASSERT_TRUE(run_child(c, d, &text, &err).is(0)) << err;
  EXPECT_EQ(ResultsReader(crude).rows(), 40);
  EXPECT_NE(text.find("\"simulations\": 40"), std::string::npos) << text;
  // --budget 0 is no budget: refused.
  const Exit e = run_child(
      {"estimate", study, "--event", "envelope_ratio > 2", "--budget", "0", "--out", d + "/z.h5"},
      d, nullptr, &err);
  EXPECT_TRUE(e.is(2)) << err;
  EXPECT_TRUE(one_line_error(err));
}

// Point 9: an event that is not rare (more than N·p0 of level 0 in it) is
// crude Monte Carlo on level 0's points: said so, with the Clopper–Pearson
// interval of those points (recomputed here from /runs with Boost's beta
// quantiles).
TEST(Hardening3, AnEventThatIsNotRareIsSaidToBeCrudeMonteCarlo) {
  const std::string d = dir_for("notrare");
  const std::string study = write_file(d + "/s.ini", kStudy);
  std::vector<std::string> a;
  const std::string out = with_out({"estimate", study, "--event", "envelope_ratio > 0.5",
                                    "--require", "none", "--per-level", "60", "--json", "--quiet"},
                                   d + "/n.h5", a);
  std::string text, err;
  ASSERT_TRUE(run_child(a, d, &text, &err).is(0)) << err;
  EXPECT_NE(text.find("\"not_rare\": true"), std::string::npos) << text;
  const ResultsReader r(out);
  ASSERT_EQ(r.rows(), 60);  // level 0 only
  std::vector<unsigned char> rows;
  r.read(0, 60, rows);
  const int f = r.schema().find("envelope_ratio");
  long k = 0;
  for (long i = 0; i < 60; ++i)
    k += r.schema().number(rows.data() + i * r.schema().row_size(), f) > 0.5;
  ASSERT_GT(k, 6);
  const double lo =
      k == 0 ? 0 : boost::math::quantile(boost::math::beta_distribution<>(k, 61 - k), 0.025);
  const double hi =
      k == 60 ? 1 : boost::math::quantile(boost::math::beta_distribution<>(k + 1, 60 - k), 0.975);
  const auto at = text.find("\"ci\": [");
  ASSERT_NE(at, std::string::npos) << text;
  double got_lo = 0, got_hi = 0;
  ASSERT_EQ(std::sscanf(text.c_str() + at, "\"ci\": [%lf, %lf]", &got_lo, &got_hi), 2);
  EXPECT_NEAR(got_lo, lo, 1e-12);
  EXPECT_NEAR(got_hi, hi, 1e-12);
  // The text says it too.
  ASSERT_TRUE(run_child({"estimate", study, "--event", "envelope_ratio > 0.5", "--require", "none",
                         "--per-level", "60", "--resume", "--out", out},
                        d, &text, &err)
                  .is(0))
      << err;
  EXPECT_NE(text.find("crude Monte Carlo, 95% CI"), std::string::npos) << text;
  EXPECT_NE(text.find("the event is not rare"), std::string::npos) << text;
}

// Point 9: an interrupted `estimate --json` prints JSON (it printed a text
// line), and estimate shows a progress line at a terminal (it showed none:
// 11.5 minutes without a sign), with its stratum and level instead of an
// ETA against a plan it only bounds.
TEST(Hardening3, EstimateShowsProgressAndAnInterruptedJsonIsJson) {
  const std::string d = dir_for("progress");
  const std::string study =
      write_file(d + "/s.ini", std::string(kStudy) + "[contact]\neps = choice(0, 1e-6)\n");
  int code = -1;
  const std::string tty =
      stderr_on_a_tty({"estimate", study, "--event", "envelope_ratio > 0.9", "--per-level", "400",
                       "--threads", "1", "--out", d + "/p.h5"},
                      code);
  EXPECT_EQ(code, 0) << tty;
  EXPECT_NE(tty.find("runs/s"), std::string::npos) << tty;
  EXPECT_NE(tty.find("/2, level "), std::string::npos) << tty;  // "stratum S/2, level L"
  EXPECT_EQ(tty.find("ETA"), std::string::npos) << tty;
#if !defined(__SANITIZE_THREAD__)  // signals under TSan: see falsify_test
  const std::string out = d + "/i.h5";
  Child c({"estimate", study, "--event", "envelope_ratio > 2", "--per-level", "1000", "--threads",
           "1", "--json", "--out", out},
          d + "/o", d + "/e");
  std::error_code ec;
  while (c.running() && !(fs::file_size(out + ".journal", ec) > 8000 && !ec))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_TRUE(c.running());
  c.signal(SIGINT);
  ASSERT_TRUE(c.wait().is(130)) << c.err();
  const std::string js = c.out();
  EXPECT_EQ(js.rfind("{\"event\": \"envelope_ratio > 2\"", 0), 0u) << js;
  EXPECT_NE(js.find("\"interrupted\": true"), std::string::npos) << js;
  EXPECT_NE(js.find("\"p\": null"), std::string::npos) << js;
  EXPECT_EQ(lines(js), 1) << js;
#endif
}
