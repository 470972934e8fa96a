// `slipbench falsify` end to end (issue "Adaptive studies" 2 and 4): the same
// search on 1 and 2 threads, kill -9 / SIGINT and --resume give the identical
// search, the budget is never exceeded, the best run replays, and bad
// options are refused with one line and nothing written.
#include "slipbench/run/falsify.hpp"

#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "../support/files.hpp"
#include "../support/proc.hpp"
#include "run/falsify_internal.hpp"

using namespace slipbench;
using namespace slipbench::test;
namespace fs = std::filesystem;

namespace {

// Filleted rhombi, 20 s each; the envelope's worst is in a corner of the box
// (highest speed, least fillet). About 25 ms per run.
const char* kStudy = R"([study]
name = fz
seed = 3
[controller]
v_star = uniform(0.02, 0.1)
R = 0.2
[path]
kind = rhombus
fillet = uniform(0.25, 1)
diag1 = uniform(5, 8)
[initial]
d0 = uniform(-0.1, 0.1)
alpha0 = uniform(-0.2, 0.2)
[sim]
t_end = 20
output_dt = 0.5
)";

std::string dir_for(const std::string& name) {
  return fresh_dir("falsify_", name);
}

std::vector<std::string> search_table(const std::string& file) {
  // /search through the reader's file: compared as the rows' bytes.
  H5::H5File f(file, H5F_ACC_RDONLY);
  H5::DataSet ds = f.openDataSet("search");
  hsize_t n = 0;
  ds.getSpace().getSimpleExtentDims(&n);
  std::vector<double> v(5 * n);
  if (n) ds.read(v.data(), ds.getCompType());
  std::vector<std::string> rows;
  for (hsize_t i = 0; i < n; ++i)
    rows.emplace_back(reinterpret_cast<const char*>(v.data() + 5 * i), 40);
  return rows;
}

}  // namespace

TEST(Falsify, SameSearchOnOneAndTwoThreadsAndBudgetKept) {
  const std::string d = dir_for("threads");
  const std::string study = write_file(d + "/fz.ini", kStudy);
  for (const char* method : {"cmaes", "random"}) {
    std::string err;
    // 77: not a multiple of any population size or batch.
    for (const char* t : {"1", "2"}) {
      const Exit e = run_child({"falsify", study, "--budget", "77", "--method", method, "--threads",
                                t, "--quiet", "--out", d + "/" + method + t + ".h5"},
                               d, nullptr, &err);
      ASSERT_TRUE(e.is(0)) << method << " " << t << ": " << err;
    }
    const std::string a = d + "/" + method + "1.h5", b = d + "/" + method + "2.h5";
    EXPECT_EQ(ResultsReader(a).rows(), 77) << method;
    EXPECT_TRUE(rows_without_timing(a) == rows_without_timing(b)) << method;
    EXPECT_TRUE(search_table(a) == search_table(b)) << method;
    EXPECT_EQ(search_table(a).size(), 77u);
  }
  // The methods search differently.
  EXPECT_FALSE(rows_without_timing(d + "/cmaes1.h5") == rows_without_timing(d + "/random1.h5"));
}

// kill -9 at random moments, then --resume until done: every chain ends with
// the uninterrupted search, evaluation for evaluation.
TEST(Falsify, KillNineAndResumeGiveTheIdenticalSearch) {
  const std::string d = dir_for("kill");
  const std::string study = write_file(d + "/fz.ini", kStudy);
  const std::string ref = d + "/ref.h5", out = d + "/out.h5";
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(run_child({"falsify", study, "--budget", "120", "--quiet", "--out", ref}, d).is(0));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto want = rows_without_timing(ref);
  const auto want_search = search_table(ref);
  std::mt19937_64 g(5);
  int kills = 0;
  const int trials = kSanitized ? 2 : 6;
  for (int t = 0; t < trials; ++t) {
    fs::remove(out);
    fs::remove(out + ".journal");
    kills += kill_until_done(
        {"falsify", study, "--budget", "120", "--resume", "--quiet", "--out", out}, d, wall, g);
    EXPECT_TRUE(rows_without_timing(out) == want) << "trial " << t;
    EXPECT_TRUE(search_table(out) == want_search) << "trial " << t;
  }
  std::printf("[figures] falsify kill -9: %d trials, %d kills, every search identical\n", trials,
              kills);
  EXPECT_GE(kills, 1);
#if defined(__SANITIZE_THREAD__)
  // Not under ThreadSanitizer: it defers a signal that lands on a thread
  // blocked in a call it does not intercept (a TBB worker or the journal
  // writer asleep in libtbb's futex wait) until that thread wakes, so the
  // stop can come after the last evaluation (exit 0; 2 of 6 trials under
  // load). The release and ASan builds run this part.
  return;
#endif
  // SIGINT: exit 130 with the evaluations done written, then --resume.
  fs::remove(out);
  Child c({"falsify", study, "--budget", "120", "--threads", "1", "--quiet", "--out", out},
          d + "/o", d + "/e");
  std::error_code ec;
  while (c.running() && !(fs::file_size(out + ".journal", ec) > 30000 && !ec))
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  c.signal(SIGINT);
  const Exit e = c.wait();
  ASSERT_TRUE(e.is(130)) << c.err();
  EXPECT_FALSE(ResultsReader(out).meta().complete);
  ASSERT_TRUE(
      run_child({"falsify", study, "--budget", "120", "--resume", "--quiet", "--out", out}, d)
          .is(0));
  EXPECT_TRUE(rows_without_timing(out) == want);
}

TEST(Falsify, BestRunReplaysAndReportShowsTheSearch) {
  const std::string d = dir_for("replay");
  const std::string study = write_file(d + "/fz.ini", kStudy);
  std::string out, err;
  ASSERT_TRUE(
      run_child({"falsify", study, "--budget", "60", "--json", "--out", d + "/f.h5"}, d, &out, &err)
          .is(0))
      << err;
  const ResultsReader r(d + "/f.h5");
  const FalsifySummary s = summarize_falsify(r);
  ASSERT_GE(s.best_index, 0);
  EXPECT_NE(out.find("\"run\": " + std::to_string(s.best_index)), std::string::npos) << out;
  EXPECT_NE(out.find("\"evaluations\": 60"), std::string::npos) << out;
  // The best value is the maximum of envelope_ratio over the runs that keep
  // Lemma 1's requirements (recomputed here from the rows).
  std::vector<unsigned char> buf;
  r.read(0, r.rows(), buf);
  const RowSchema& sc = r.schema();
  double best = -1;
  for (long i = 0; i < r.rows(); ++i) {
    const unsigned char* row = buf.data() + i * sc.row_size();
    if (lemma1_requirements_held(sc, row))
      best = std::max(best, sc.number(row, sc.find("envelope_ratio")));
  }
  EXPECT_EQ(best, s.best_value);
  EXPECT_GE(r.trajectory_indices().size(), 3u);
  ASSERT_TRUE(ran(run_child(
      {"replay", d + "/f.h5", "--run", std::to_string(s.best_index), "--out", d + "/best.h5"}, d,
      &out, &err)))
      << err;
  EXPECT_NE(out.find("(identical to the stored row)"), std::string::npos) << out;
  ASSERT_TRUE(run_child({"report", d + "/f.h5"}, d, &out, &err).is(0)) << err;
  EXPECT_NE(out.find("falsify (cmaes): max envelope_ratio = "), std::string::npos) << out;
  EXPECT_NE(out.find("at run " + std::to_string(s.best_index) + " (replay it) after 60"),
            std::string::npos)
      << out;
  ASSERT_TRUE(run_child({"report", d + "/f.h5", "--json"}, d, &out, &err).is(0)) << err;
  EXPECT_NE(out.find("\"falsify\": {"), std::string::npos) << out;
}

TEST(Falsify, BadOptionsAreRefusedWithNothingWritten) {
  const std::string d = dir_for("bad");
  const std::string study = write_file(d + "/fz.ini", kStudy);
  const std::string fixed = write_file(d + "/fixed.ini", "[path]\nkind = circle\n");
  struct Case {
    std::vector<std::string> args;
    std::string says;
  };
  const std::vector<Case> cases = {
      {{"falsify", study, "--objective", "outcome"}, "--objective 'outcome'"},
      {{"falsify", study, "--objective", "speed"}, "--objective 'speed'"},
      {{"falsify", study, "--budget", "0"}, "--budget 0"},
      {{"falsify", study, "--budget", "-5"}, "--budget -5"},
      {{"falsify", study, "--method", "annealing"}, "--method 'annealing'"},
      {{"falsify", study, "--require", "lemma2"}, "--require 'lemma2'"},
      {{"falsify", fixed}, "nothing to search"},
      {{"falsify", study, "--threshold", "nan"}, "--threshold"},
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
  // --resume with another method or budget: refused, the file unchanged.
  ASSERT_TRUE(
      run_child({"falsify", study, "--budget", "20", "--quiet", "--out", d + "/f.h5"}, d).is(0));
  const std::string before = bytes(d + "/f.h5");
  for (const std::vector<std::string>& other :
       {std::vector<std::string>{"--method", "random", "--budget", "20"},
        std::vector<std::string>{"--budget", "30"},
        std::vector<std::string>{"--budget", "20", "--objective", "bound_ratio"}}) {
    std::vector<std::string> a = {"falsify", study, "--resume", "--quiet", "--out", d + "/f.h5"};
    a.insert(a.end(), other.begin(), other.end());
    std::string err;
    const Exit e = run_child(a, d, nullptr, &err);
    EXPECT_TRUE(e.is(2)) << other[1] << ": " << err;
    EXPECT_TRUE(one_line_error(err));
    EXPECT_NE(err.find("--resume"), std::string::npos) << err;
    EXPECT_EQ(bytes(d + "/f.h5"), before);
    EXPECT_FALSE(fs::exists(d + "/f.h5.journal"));
  }
}

// The default threshold 1 belongs to the fields declared ratios to a bound
// (RowSchema::is_bound_ratio), not to names that happen to end in _ratio:
// every /runs field so named is declared, and no other numeric field is.
TEST(Falsify, BoundRatiosAreDeclaredNotGuessedFromTheName) {
  int declared = 0;
  const RowSchema schema = RowSchema::standard();
  for (const RowField& f : schema.fields()) {
    const bool named = f.name.size() > 6 && f.name.compare(f.name.size() - 6, 6, "_ratio") == 0;
    EXPECT_EQ(RowSchema::is_bound_ratio(f.name), named) << f.name;
    declared += RowSchema::is_bound_ratio(f.name);
  }
  EXPECT_EQ(declared, 4);
  EXPECT_EQ(falsify_method("cmaes"), FalsifyMethod::kCmaes);
  EXPECT_EQ(falsify_method("random"), FalsifyMethod::kRandom);
  EXPECT_THROW(falsify_method("CMAES"), InputError);
}
