// `slipbench estimate` end to end (issue "Adaptive studies" 3 and 4): the same
// estimation on 1 and 2 threads, kill -9 / --resume give the identical
// estimation, strata from choice keys, the unreachable event gives a bound,
// and bad options are refused with one line and nothing written.
#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "../support/files.hpp"
#include "../support/proc.hpp"

using namespace slipbench;
using namespace slipbench::test;
namespace fs = std::filesystem;

namespace {

const char* kStudy = R"([study]
name = est
seed = 4
[controller]
v_star = uniform(0.02, 0.1)
R = 0.2
[path]
kind = rhombus
fillet = uniform(0.25, 1)
[initial]
d0 = uniform(-0.1, 0.1)
[sim]
t_end = 20
output_dt = 0.5
)";

std::string dir_for(const std::string& name) {
  return fresh_dir("estimate_", name);
}

std::string json_of(const std::vector<std::string>& args, const std::string& d) {
  std::string out, err;
  const Exit e = run_child(args, d, &out, &err);
  EXPECT_TRUE(e.is(0)) << err;
  // Timing and the output name differ between runs: cut them off.
  const auto p = out.find(", \"out\"");
  return p == std::string::npos ? out : out.substr(0, p);
}

}  // namespace

TEST(Estimate, SameOnOneAndTwoThreadsAndAfterKillNine) {
  const std::string d = dir_for("threads");
  const std::string study = write_file(d + "/est.ini", kStudy);
  const std::vector<std::string> base = {"estimate",    study, "--event", "envelope_ratio > 0.85",
                                         "--per-level", "200", "--json",  "--quiet"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = base;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  const auto t0 = std::chrono::steady_clock::now();
  const std::string one = json_of(with({"--threads", "1", "--out", d + "/1.h5"}), d);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string two = json_of(with({"--threads", "2", "--out", d + "/2.h5"}), d);
  EXPECT_EQ(one, two);
  EXPECT_NE(one.find("\"reached\": true"), std::string::npos) << one;
  EXPECT_TRUE(rows_without_timing(d + "/1.h5") == rows_without_timing(d + "/2.h5"));
  // kill -9 at random moments, then --resume: the identical estimation.
  std::mt19937_64 g(9);
  const std::string out = d + "/k.h5";
  const int kills = kill_until_done(with({"--resume", "--out", out}), d, 0.7 * wall, g);
  EXPECT_GE(kills, 1);
  EXPECT_TRUE(rows_without_timing(out) == rows_without_timing(d + "/1.h5"));
  // SIGINT: exit 130 with the simulations done written, then --resume
  // completes the identical estimation. Not under ThreadSanitizer, which
  // defers a signal landing on a thread asleep in libtbb's futex wait (see
  // falsify_test); the release and ASan builds run it.
#if !defined(__SANITIZE_THREAD__)
  {
    const std::string si = d + "/si.h5";
    Child c(with({"--threads", "1", "--out", si}), d + "/o", d + "/e");
    std::error_code ec;
    while (c.running() && !(fs::file_size(si + ".journal", ec) > 100000 && !ec))
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ASSERT_TRUE(c.running()) << "finished before the signal";
    c.signal(SIGINT);
    ASSERT_TRUE(c.wait().is(130)) << c.err();
    EXPECT_FALSE(ResultsReader(si).meta().complete);
    EXPECT_EQ(json_of(with({"--resume", "--out", si}), d), one);
    EXPECT_TRUE(rows_without_timing(si) == rows_without_timing(d + "/1.h5"));
  }
#endif
  // The finished file: --resume replays it to the same result, unchanged.
  const std::string before = bytes(out);
  EXPECT_EQ(json_of(with({"--resume", "--out", out}), d), one);
  EXPECT_EQ(bytes(out), before);
}

TEST(Estimate, ChoiceKeysAreStrataAndAnImpossibleEventGivesABound) {
  const std::string d = dir_for("strata");
  const std::string study =
      write_file(d + "/est.ini", std::string(kStudy) + "[contact]\neps = choice(0, 1e-6)\n");
  const std::string js = json_of({"estimate", study, "--event", "envelope_ratio > 0.85",
                                  "--per-level", "100", "--json", "--out", d + "/s.h5"},
                                 d);
  EXPECT_NE(js.find("\"stratum\": \"contact.eps=0\", \"weight\": 0.5"), std::string::npos) << js;
  EXPECT_NE(js.find("\"stratum\": \"contact.eps=1e-6\", \"weight\": 0.5"), std::string::npos) << js;
  // sat_fraction is at most 1: the event sat_fraction > 2 is never reached.
  std::string out, err;
  const Exit e = run_child({"estimate", study, "--event", "sat_fraction > 2", "--require", "none",
                            "--per-level", "100", "--out", d + "/b.h5"},
                           d, &out, &err);
  ASSERT_TRUE(e.is(0)) << err;
  EXPECT_NE(out.find("no sample reached the event; p < "), std::string::npos) << out;
  EXPECT_NE(out.find("not an estimate"), std::string::npos) << out;
  // Above this space's supremum (about 0.855): the levels stall, not 40 of them.
  ASSERT_TRUE(run_child({"estimate", study, "--event", "envelope_ratio > 1.2", "--per-level", "100",
                         "--json", "--out", d + "/c.h5"},
                        d, &out, &err)
                  .is(0))
      << err;
  EXPECT_NE(out.find("\"reached\": false, \"p\": null"), std::string::npos) << out;
  EXPECT_NE(out.find("\"stalled\": true"), std::string::npos) << out;
}

TEST(Estimate, BadOptionsAreRefusedWithNothingWritten) {
  const std::string d = dir_for("bad");
  const std::string study = write_file(d + "/est.ini", kStudy);
  const std::string fixed = write_file(d + "/fixed.ini", "[path]\nkind = circle\n");
  struct Case {
    std::vector<std::string> args;
    std::string says;
  };
  const std::vector<Case> cases = {
      {{"estimate", study}, "--event"},
      {{"estimate", study, "--event", "envelope_ratio"}, "--event 'envelope_ratio'"},
      {{"estimate", study, "--event", "speed > 1"}, "'speed' is not a numeric"},
      {{"estimate", study, "--event", "outcome > 1"}, "'outcome' is not a numeric"},
      {{"estimate", study, "--event", "envelope_ratio > x"}, "the threshold 'x'"},
      {{"estimate", study, "--event", "envelope_ratio > 1", "--p0", "0.7"}, "--p0 0.7"},
      {{"estimate", study, "--event", "envelope_ratio > 1", "--p0", "0"}, "--p0 0"},
      {{"estimate", study, "--event", "envelope_ratio > 1", "--per-level", "0"}, "--per-level 0"},
      {{"estimate", study, "--event", "envelope_ratio > 1", "--method", "mcmc"}, "--method 'mcmc'"},
      {{"estimate", fixed, "--event", "envelope_ratio > 1"}, "no key has a distribution"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> a = c.args;
    a.insert(a.end(), {"--out", d + "/x.h5"});
    std::string err;
    const Exit e = run_child(a, d, nullptr, &err);
    EXPECT_TRUE(e.is(2)) << c.says << ": exit " << e.code << ": " << err;
    EXPECT_TRUE(one_line_error(err)) << c.says;
    EXPECT_NE(err.find(c.says), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(d + "/x.h5")) << c.says;
    EXPECT_FALSE(fs::exists(d + "/x.h5.journal")) << c.says;
  }
  // --resume with another event or method: refused, the file unchanged.
  ASSERT_TRUE(run_child({"estimate", study, "--event", "envelope_ratio > 1.2", "--per-level", "50",
                         "--quiet", "--out", d + "/f.h5"},
                        d)
                  .is(0));
  const std::string before = bytes(d + "/f.h5");
  for (const std::vector<std::string>& other :
       {std::vector<std::string>{"--event", "envelope_ratio > 1.3", "--per-level", "50"},
        std::vector<std::string>{"--event", "envelope_ratio > 1.2", "--method", "crude",
                                 "--per-level", "50"}}) {
    std::vector<std::string> a = {"estimate", study, "--resume", "--quiet", "--out", d + "/f.h5"};
    a.insert(a.end(), other.begin(), other.end());
    std::string err;
    const Exit e = run_child(a, d, nullptr, &err);
    EXPECT_TRUE(e.is(2)) << err;
    EXPECT_TRUE(one_line_error(err));
    EXPECT_EQ(bytes(d + "/f.h5"), before);
  }
}

// Issue 24, point 4: `report` of an estimate file says what the file is, p
// with its CoV (or the bound), recomputed from the file by telling its rows
// back to a fresh strategy of the file's options: the same JSON as the
// estimate printed when it wrote the file (subset, crude, and a subset cut
// by its budget), and no share of the chosen runs.
TEST(Estimate, ReportStatesTheFilesEstimate) {
  const std::string d = dir_for("report");
  const std::string study = write_file(d + "/est.ini", kStudy);
  for (const std::vector<std::string>& opts : {std::vector<std::string>{"--per-level", "100"},
                                               {"--method", "crude", "--per-level", "150"},
                                               {"--per-level", "50", "--budget", "120"}}) {
    const std::string out = d + "/r.h5";
    std::vector<std::string> args = {"estimate", study,   "--event", "bound_ratio > 0.6",
                                     "--json",   "--out", out,       "--force"};
    args.insert(args.end(), opts.begin(), opts.end());
    const std::string js = json_of(args, d);
    std::string rep, err;
    ASSERT_TRUE(run_child({"report", out, "--json"}, d, &rep, &err).is(0)) << err;
    const auto at = rep.find("\"estimate\": ");
    ASSERT_NE(at, std::string::npos) << rep;
    const std::string member = rep.substr(at + 12);
    EXPECT_EQ(member.substr(0, member.find(", \"out\"")), js) << opts[1];
    std::string text;
    ASSERT_TRUE(run_child({"report", out}, d, &text, &err).is(0)) << err;
    const bool crude = opts[1] == "crude";
    EXPECT_EQ(text.rfind(crude ? "estimate (crude): P(bound_ratio > 0.6"
                               : "estimate (subset): P(bound_ratio > 0.6",
                         0),
              0u)
        << text;
    // Subset simulation's runs are chosen (no share of them is stated);
    // crude Monte Carlo's are independent draws, a sample.
    EXPECT_EQ(text.find("Not a sample: estimate (subset) chose these") != std::string::npos, !crude)
        << text;
  }
}
