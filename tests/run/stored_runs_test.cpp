// Which runs a results file stores (issue 24, point 2; docs/INTERFACE.md
// 4.4): the choice is checked against a brute force written here from the
// documented rule, on the file's own rows (rank every run, walk down the
// ranking skipping runs within the tolerance of one taken), and must be the
// same on 1 and 2 threads and for shards merged; a converged falsify stores
// no near-duplicates; the default study stores its ok runs outside the ball
// before its chattering sharp rhombi.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "../support/files.hpp"
#include "../support/proc.hpp"
#include "slipbench/io/results_file.hpp"

using namespace slipbench;
using namespace slipbench::test;

namespace {

constexpr double kTol = 0.01;  // docs/INTERFACE.md 4.4

struct Row {
  long index;
  std::string outcome;
  double br, env, metric;
  bool held;
  std::vector<double> u;
  std::vector<std::string> u_names;
};

std::vector<Row> rows_of(const std::string& file, const std::string& metric = "") {
  const ResultsReader r(file);
  const RowSchema& s = r.schema();
  std::vector<int> fu;
  std::vector<std::string> names;
  for (std::size_t i = 0; i < s.fields().size(); ++i)
    if (s.fields()[i].name.rfind("u.", 0) == 0) {
      fu.push_back(static_cast<int>(i));
      names.push_back(s.fields()[i].name.substr(2));
    }
  std::vector<Row> v;
  r.for_each_row([&](const unsigned char* row, long) {
    Row x;
    x.index = s.index(row);
    x.outcome = s.text(row, s.find("outcome"));
    x.br = s.number(row, s.find("bound_ratio"));
    x.env = s.number(row, s.find("envelope_ratio"));
    x.metric = metric.empty() ? NAN : s.number(row, s.find(metric));
    // Lemma 1's requirements (docs/INTERFACE.md falsify --require lemma1).
    x.held = x.outcome == "ok" && s.number(row, s.find("assumption1_held")) == 1 &&
             s.number(row, s.find("assumption4_held")) == 1 &&
             s.number(row, s.find("sat_fraction")) == 0;
    for (int f : fu) x.u.push_back(s.number(row, f));
    x.u_names = names;
    v.push_back(x);
  });
  return v;
}

// Larger first, NaN after every number: as a sortable number.
double desc(double x) {
  return std::isnan(x) ? INFINITY : -x;
}

// The lemma1 rule as docs/INTERFACE.md 4.4 words it.
std::vector<Row> lemma1_ranking(std::vector<Row> v) {
  const std::vector<std::string> severity = {"left_tube",        "diverged",   "nonfinite",
                                             "singular_command", "chattering", "integrator_failure",
                                             "step_limit",       "time_limit", "invalid_scenario"};
  auto key = [&](const Row& x) {
    if (x.outcome != "ok") {
      const long sev = std::find(severity.begin(), severity.end(), x.outcome) - severity.begin();
      return std::make_tuple(1 + sev, 0.0, 0.0, x.index);
    }
    const bool outside = !(x.br <= 1) || x.env > 1;
    if (outside) return std::make_tuple(0L, desc(x.env), desc(x.br), x.index);
    return std::make_tuple(100L, desc(x.br), 0.0, x.index);
  };
  std::sort(v.begin(), v.end(), [&](const Row& a, const Row& b) { return key(a) < key(b); });
  return v;
}

// A metric rule: held (if required) and not NaN first by the metric in its
// direction; the others after (never, for falsify).
std::vector<Row> metric_ranking(std::vector<Row> v, bool larger, bool require, bool drop_others) {
  auto key = [&](const Row& x) {
    const bool in = (!require || x.held) && !std::isnan(x.metric);
    return std::make_tuple(in ? 0 : 1, desc(larger ? x.metric : -x.metric), x.index);
  };
  std::sort(v.begin(), v.end(), [&](const Row& a, const Row& b) { return key(a) < key(b); });
  if (drop_others)
    v.erase(
        std::remove_if(v.begin(), v.end(),
                       [&](const Row& x) { return (require && !x.held) || std::isnan(x.metric); }),
        v.end());
  return v;
}

// Near-duplicates: every |Δu| < kTol and the same option of every choice key
// (`options`: the choice keys' option counts, from the test's study text).
bool near(const Row& a, const Row& b, const std::map<std::string, int>& options) {
  for (std::size_t d = 0; d < a.u.size(); ++d) {
    if (!(std::fabs(a.u[d] - b.u[d]) < kTol)) return false;
    const auto it = options.find(a.u_names[d]);
    if (it != options.end() && std::floor(a.u[d] * it->second) != std::floor(b.u[d] * it->second))
      return false;
  }
  return true;
}

std::vector<long> greedy(const std::vector<Row>& ranked, long count,
                         const std::map<std::string, int>& options) {
  std::vector<const Row*> chosen;
  for (const Row& x : ranked) {
    if (static_cast<long>(chosen.size()) >= count) break;
    if (std::none_of(chosen.begin(), chosen.end(),
                     [&](const Row* c) { return near(*c, x, options); }))
      chosen.push_back(&x);
  }
  std::vector<long> out;
  for (const Row* c : chosen) out.push_back(c->index);
  return out;
}

std::vector<long> sorted(std::vector<long> v) {
  std::sort(v.begin(), v.end());
  return v;
}

// The file's order is the brute force's, and lists exactly its stored runs.
void expect_stored(const std::string& file, const std::vector<long>& expected,
                   const std::string& rule) {
  const ResultsReader r(file);
  EXPECT_EQ(r.trajectory_order(), expected) << file;
  EXPECT_EQ(sorted(r.trajectory_indices()), sorted(expected)) << file;
  EXPECT_EQ(r.trajectory_rule(), rule) << file;
}

bool any_near_pair(const std::vector<Row>& v, std::size_t n,
                   const std::map<std::string, int>& options) {
  for (std::size_t i = 0; i < n && i < v.size(); ++i)
    for (std::size_t j = i + 1; j < n && j < v.size(); ++j)
      if (near(v[i], v[j], options)) return true;
  return false;
}

}  // namespace

TEST(StoredRuns, DefaultStudyStoresOkRunsOutsideBeforeChatteringSameOnThreadsAndShards) {
  const std::string d = fresh_dir("stored_", "default");
  std::string out, err;
  const std::string study = std::string(SLIPBENCH_SOURCE_DIR) + "/studies/default.ini";
  const std::vector<std::string> common = {"--runs", "160", "--quiet", "--force"};
  auto run = [&](std::vector<std::string> a) {
    a.insert(a.end(), common.begin(), common.end());
    return run_child(a, d, &out, &err);
  };
  ASSERT_TRUE(ran(run({"run", study, "--threads", "1", "--out", d + "/t1.h5"}))) << err;
  ASSERT_TRUE(ran(run({"run", study, "--threads", "2", "--out", d + "/t2.h5"}))) << err;
  ASSERT_TRUE(ran(run({"run", study, "--shard", "0/2", "--out", d + "/s0.h5"}))) << err;
  ASSERT_TRUE(ran(run({"run", study, "--shard", "1/2", "--out", d + "/s1.h5"}))) << err;
  ASSERT_TRUE(run_child({"merge", d + "/m.h5", d + "/s0.h5", d + "/s1.h5"}, d, &out, &err).is(0))
      << err;

  const std::vector<Row> rows = rows_of(d + "/t1.h5");
  const std::vector<Row> ranked = lemma1_ranking(rows);
  // contact.eps, path.kind and path.fillet are the default study's choices.
  const std::map<std::string, int> options = {
      {"contact.eps", 4}, {"path.kind", 4}, {"path.fillet", 3}};
  const std::vector<long> expected = greedy(ranked, 5, options);  // study.trajectories = 5
  ASSERT_EQ(expected.size(), 5u);
  for (const char* f : {"/t1.h5", "/t2.h5", "/m.h5"}) expect_stored(d + f, expected, "lemma1");

  // The issue's case: the sample holds chattering sharp rhombi and ok runs
  // outside the ball; the ok run outside ranks (and is stored) first.
  const bool chatter =
      std::any_of(rows.begin(), rows.end(), [](const Row& x) { return x.outcome == "chattering"; });
  ASSERT_TRUE(chatter) << "the sample should hold chattering runs";
  const Row& first = ranked.front();
  EXPECT_EQ(first.outcome, "ok");
  EXPECT_TRUE(!(first.br <= 1) || first.env > 1);
  EXPECT_EQ(expected.front(), first.index);
  // The report's per-stratum "worst runs" follow the same rule: each list
  // is in the brute force's order.
  ASSERT_TRUE(run_child({"report", d + "/t1.h5", "--json"}, d, &out, &err).is(0)) << err;
  std::map<long, std::size_t> place;
  for (std::size_t i = 0; i < ranked.size(); ++i) place[ranked[i].index] = i;
  int lists = 0;
  for (std::size_t at = out.find("\"worst\": ["); at != std::string::npos;
       at = out.find("\"worst\": [", at + 1)) {
    const std::size_t b = out.find('[', at) + 1, e = out.find(']', b);
    std::vector<std::size_t> pos;
    for (std::size_t k = b; k < e;) {
      std::size_t used = 0;
      pos.push_back(place.at(std::stol(out.substr(k, e - k), &used)));
      k += used;
      while (k < e && (out[k] == ',' || out[k] == ' ')) ++k;
    }
    EXPECT_TRUE(std::is_sorted(pos.begin(), pos.end())) << out.substr(at, e - at);
    ++lists;
  }
  EXPECT_GT(lists, 3);
}

TEST(StoredRuns, DenseOneDimensionalStudySkipsNearDuplicates) {
  // One random key, 400 runs: neighbours are 1/400 apart in u, so the worst
  // runs (highest speed) crowd together and the tolerance must space them.
  // The robot starts 0.1 m off the path, so bound_ratio grows smoothly with
  // v* (0.46 at the top); started on the path every metric was rounding
  // noise (bound_ratio ~1e-15), and which runs crowded changed with the
  // solver's rounding.
  const std::string d = fresh_dir("stored_", "dense");
  const std::string study = write_file(d + "/dense.ini", R"([study]
name = dense
runs = 400
seed = 5
trajectories = 4
[controller]
v_star = uniform(0.02, 0.1)
R = 0.2
[path]
kind = rhombus
fillet = 0.3
[initial]
d0 = 0.1
[sim]
t_end = 10
output_dt = 0.5
)");
  std::string out, err;
  ASSERT_TRUE(ran(run_child({"run", study, "--quiet", "--out", d + "/r.h5"}, d, &out, &err)))
      << err;
  const std::vector<Row> ranked = lemma1_ranking(rows_of(d + "/r.h5"));
  ASSERT_TRUE(any_near_pair(ranked, 4, {})) << "the top 4 should crowd (else this tests nothing)";
  const std::vector<long> expected = greedy(ranked, 4, {});
  ASSERT_EQ(expected.size(), 4u);
  expect_stored(d + "/r.h5", expected, "lemma1");
}

TEST(StoredRuns, ConvergedFalsifyStoresNoTwoRunsWithinTheTolerance) {
  // Two dimensions, 300 evaluations: CMA-ES converges onto one point.
  const std::string d = fresh_dir("stored_", "falsify");
  const std::string study = write_file(d + "/fz.ini", R"([study]
name = fz2
seed = 3
[controller]
v_star = uniform(0.02, 0.1)
R = 0.2
[path]
kind = rhombus
fillet = uniform(0.25, 1)
[sim]
t_end = 20
output_dt = 0.5
)");
  std::string out, err;
  ASSERT_TRUE(ran(run_child({"falsify", study, "--budget", "300", "--quiet", "--out", d + "/f.h5"},
                            d, &out, &err)))
      << err;
  const std::vector<Row> rows = rows_of(d + "/f.h5", "envelope_ratio");
  const std::vector<Row> ranked = metric_ranking(rows, true, true, true);
  ASSERT_TRUE(any_near_pair(ranked, 3, {})) << "the search should have converged";
  const std::vector<long> expected = greedy(ranked, 3, {});  // at least 3 (trajectories = 3)
  ASSERT_EQ(expected.size(), 3u);
  expect_stored(d + "/f.h5", expected, "objective");
  const ResultsReader r(d + "/f.h5");
  std::map<long, const Row*> by;
  for (const Row& x : rows) by[x.index] = &x;
  const std::vector<long> st = r.trajectory_order();
  for (std::size_t i = 0; i < st.size(); ++i)
    for (std::size_t j = i + 1; j < st.size(); ++j)
      EXPECT_FALSE(near(*by[st[i]], *by[st[j]], {})) << st[i] << " and " << st[j];
}

TEST(StoredRuns, EstimateStoresTheRunsDeepestInTheEvent) {
  const std::string d = fresh_dir("stored_", "estimate");
  const std::string study = write_file(d + "/e.ini", R"([study]
name = est
seed = 2
trajectories = 3
[controller]
v_star = uniform(0.02, 0.1)
R = 0.2
[path]
kind = rhombus
fillet = uniform(0.25, 1)
[sim]
t_end = 10
output_dt = 0.5
)");
  std::string out, err;
  ASSERT_TRUE(ran(run_child({"estimate", study, "--event", "envelope_ratio > 0.5", "--method",
                             "crude", "--per-level", "200", "--quiet", "--out", d + "/e.h5"},
                            d, &out, &err)))
      << err;
  const std::vector<Row> ranked =
      metric_ranking(rows_of(d + "/e.h5", "envelope_ratio"), true, true, false);
  expect_stored(d + "/e.h5", greedy(ranked, 3, {}), "event");
}
