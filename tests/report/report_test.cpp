// The report layer (report.hpp): Clopper–Pearson against published values,
// type-7 quantiles, the worst-run ranking, and write_report's figures on a
// small hand-made results file, checked against numbers worked out by hand
// below (not by the code under test).
#include "slipbench/report/report.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>
#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "io/results_file_internal.hpp"
#include "io/row_schema_internal.hpp"
#include "io/run_ranking.hpp"
#include "slipbench/io/results_file.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/scenario.hpp"
#include "stats/paired_stats.hpp"

using namespace slipbench;
using boost::property_tree::ptree;

namespace {

constexpr double kNaN = NAN;

// One hand-made run.
struct Row {
  std::string kind;
  double fillet, eps, v_star;
  Outcome outcome;
  double bound_ratio, d_ult;
  bool a1;
  double envelope_ratio = kNaN;  // not recorded unless given
};

// The synthetic study. Strata with the default keys (path.kind, eps decade,
// v_star bin; v_star spans [0.02, 0.04], bins of width 0.005):
//   A  circle,               rigid, [0.02, 0.025)   indices 0–7
//   C  rhombus, fillet 0.5,  1e-06, [0.02, 0.025)   indices 8–13 (eps 3e-6)
//   B  rhombus, fillet 0,    1e-06, [0.035, 0.04]   indices 14–19 (eps 1e-6)
const Outcome kOk = Outcome::kOk;
const std::vector<Row> kRows = {
    // A
    {"circle", 0, 0, 0.02, kOk, 0.5, 0.01, true},                                // 0
    {"circle", 0, 0, 0.02, kOk, 0.9, 0.02, true},                                // 1
    {"circle", 0, 0, 0.02, kOk, 1.2, 0.05, true},                                // 2
    {"circle", 0, 0, 0.02, kOk, 0.3, 0.03, false},                               // 3
    {"circle", 0, 0, 0.02, kOk, 1.0, 0.04, true},                                // 4 (on the ball)
    {"circle", 0, 0, 0.02, Outcome::kLeftTube, kNaN, kNaN, true},                // 5
    {"circle", 0, 0, 0.02, kOk, 0.7, 0.02, true},                                // 6
    {"circle", 0, 0, 0.02, kOk, 1.5, 0.06, true},                                // 7
                                                                                 // C
    {"rhombus", 0.5, 3e-6, 0.02, kOk, 0.2, 0.1, true},                           // 8
    {"rhombus", 0.5, 3e-6, 0.02, kOk, 0.8, 0.2, true},                           // 9
    {"rhombus", 0.5, 3e-6, 0.02, Outcome::kDiverged, kNaN, kNaN, false},         // 10
    {"rhombus", 0.5, 3e-6, 0.02, kOk, 0.8, 0.3, true},                           // 11
    {"rhombus", 0.5, 3e-6, 0.02, kOk, 2.0, 0.4, false},                          // 12
    {"rhombus", 0.5, 3e-6, 0.02, Outcome::kNonFinite, 5.0, kNaN, true},          // 13
                                                                                 // B
    {"rhombus", 0, 1e-6, 0.04, kOk, 0.6, 0.05, true},                            // 14
    {"rhombus", 0, 1e-6, 0.04, kOk, 1.1, 0.07, true},                            // 15
    {"rhombus", 0, 1e-6, 0.04, kOk, 1.1, 0.09, true},                            // 16
    {"rhombus", 0, 1e-6, 0.04, Outcome::kIntegratorFailure, kNaN, kNaN, false},  // 17
    {"rhombus", 0, 1e-6, 0.04, kOk, 0.4, 0.01, true},                            // 18
    {"rhombus", 0, 1e-6, 0.04, kOk, kNaN, kNaN, true},  // 19 (ok, no ratio)
};

class TempFile {
 public:
  explicit TempFile(const std::string& tag)
      : path_((std::filesystem::temp_directory_path() /
               ("report_test_" + tag + "_" + std::to_string(getpid()) + ".h5"))
                  .string()) {}
  ~TempFile() { std::filesystem::remove(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

void write_rows(const std::string& path, const std::vector<Row>& rows,
                const std::string& study_text = "x", const std::string& strategy = "sample") {
  const RowSchema schema = RowSchema::standard();
  ResultsMeta meta;
  meta.study_text = study_text;
  meta.strategy = strategy;
  meta.seed = 1;
  meta.runs_planned = static_cast<long>(rows.size());
  meta.complete = true;
  std::vector<unsigned char> buf(schema.row_size() * rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    Scenario sc;
    // A kind the key table does not know (the JSON escaping test) is written
    // into the row's text directly, as a foreign file might hold it.
    const bool known = find_key("path.kind") && (r.kind == "rhombus" || r.kind == "circle" ||
                                                 r.kind == "spline" || r.kind == "line");
    if (known) apply_key(sc, "path.kind", r.kind);
    sc.path.fillet = r.fillet;
    sc.contact.eps = r.eps;
    sc.controller.v_star = r.v_star;
    RunRecord rec;
    rec.outcome = r.outcome;
    rec.bound_ratio = r.bound_ratio;
    rec.d_ult = r.d_ult;
    rec.assumption1_held = r.a1;
    rec.envelope_ratio = r.envelope_ratio;
    // The smoothness class is the Path's own (simulate records it).
    if (known && r.kind != "spline") {
      std::string why;
      rec.path_smoothness = build_path(sc, why)->smoothness();
    }
    RunFields f = run_fields(static_cast<long>(i), sc, rec);
    for (auto& [name, text] : f.texts)
      if (name == "path.kind") text = r.kind;
    schema.pack(f, buf.data() + i * schema.row_size());
  }
  ResultsWriter w(path, meta, schema, true);
  w.append(buf.data(), rows.size());
  w.commit();
}

std::string report_of(const std::string& path, std::vector<std::string> by, bool json,
                      bool full = false) {
  const ResultsReader in(path);
  std::ostringstream os;
  ReportOptions ro;
  ro.by = std::move(by);
  ro.json = json;
  ro.full = full;
  write_report(os, in, ro);
  return os.str();
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> v;
  std::istringstream is(text);
  for (std::string l; std::getline(is, l);) v.push_back(l);
  return v;
}

ptree parse(const std::string& json) {
  std::istringstream is(json);
  ptree t;
  boost::property_tree::read_json(is, t);
  return t;
}

// Field names contain '.', so look children up one level at a time.
const ptree& at(const ptree& t, const std::string& key) {
  const auto it = t.find(key);
  if (it == t.not_found()) throw std::runtime_error("no JSON key " + key);
  return it->second;
}
double num(const ptree& t, const std::string& key) {
  const std::string s = at(t, key).data();
  return s == "null" ? kNaN : std::stod(s);
}
std::vector<std::string> list(const ptree& t, const std::string& key) {
  std::vector<std::string> v;
  for (const auto& kv : at(t, key)) v.push_back(kv.second.data());
  return v;
}
// Pointers into `t`: keep it alive while they are used.
std::vector<const ptree*> strata(const ptree& t) {
  std::vector<const ptree*> v;
  for (const auto& kv : at(t, "strata")) v.push_back(&kv.second);
  return v;
}

}  // namespace

TEST(ClopperPearson, PublishedValues) {
  struct Case {
    long k, n;
    double lo, hi;
  };
  // Exact 95% intervals as tabulated (e.g. Clopper & Pearson 1934; R binom.test).
  for (const Case& c : {Case{0, 10, 0.0, 0.30850}, Case{5, 10, 0.18709, 0.81291},
                        Case{10, 10, 0.69150, 1.0}, Case{1, 20, 0.001265, 0.24873}}) {
    const ClopperPearson ci = clopper_pearson(c.k, c.n);
    EXPECT_NEAR(ci.lo, c.lo, 1e-4) << c.k << "/" << c.n;
    EXPECT_NEAR(ci.hi, c.hi, 1e-4) << c.k << "/" << c.n;
  }
  EXPECT_EQ(clopper_pearson(0, 10).lo, 0.0);
  EXPECT_EQ(clopper_pearson(10, 10).hi, 1.0);
  // Closed forms at the edges: k = 0 → hi = 1 − (α/2)^(1/n); k = 1 → lo = 1 − (1 − α/2)^(1/n).
  EXPECT_NEAR(clopper_pearson(0, 7).hi, 1 - std::pow(0.025, 1.0 / 7), 1e-12);
  EXPECT_NEAR(clopper_pearson(1, 7).lo, 1 - std::pow(0.975, 1.0 / 7), 1e-12);
  const ClopperPearson none = clopper_pearson(0, 0);
  EXPECT_TRUE(std::isnan(none.lo) && std::isnan(none.hi));
  EXPECT_THROW(clopper_pearson(3, 2), std::invalid_argument);
  EXPECT_THROW(clopper_pearson(1, 2, 1.0), std::invalid_argument);
}

TEST(Quantile, Type7) {
  // x = 1 2 3 4 (m = 4): h = 3p. p = 0.5: h = 1.5 → 2 + 0.5·1 = 2.5;
  // p = 0.95: h = 2.85 → 3 + 0.85·1 = 3.85; p = 0.1: h = 0.3 → 1.3.
  const std::vector<double> x = {4, 1, 3, 2};
  EXPECT_DOUBLE_EQ(quantile(x, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile(x, 0.95), 3.85);
  EXPECT_DOUBLE_EQ(quantile(x, 0.1), 1.3);
  EXPECT_DOUBLE_EQ(quantile(x, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(quantile(x, 1.0), 4.0);
  EXPECT_DOUBLE_EQ(quantile({7.0}, 0.95), 7.0);
  EXPECT_DOUBLE_EQ(quantile({kNaN, 2.0, kNaN, 4.0}, 0.5), 3.0);  // NaN ignored
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
  EXPECT_TRUE(std::isnan(quantile({kNaN}, 0.5)));
  EXPECT_THROW(quantile(x, 1.5), std::invalid_argument);
}

TEST(Ranking, Lemma1OutsideFirstThenFailuresBySeverityThenInside) {
  const Outcome ok = Outcome::kOk;
  // index, outcome, bound_ratio, envelope_ratio
  std::vector<RunRank> v = {
      lemma1_rank(0, ok, 0.5, 0.9),                      // inside
      lemma1_rank(1, ok, kNaN, 0.8),                     // outside (NaN ratio), env 0.8
      lemma1_rank(2, Outcome::kChattering, kNaN, kNaN),  // failed
      lemma1_rank(3, ok, 2.0, 3.0),                      // outside, env 3
      lemma1_rank(4, Outcome::kLeftTube, 9.0, 9.0),      // failed, most severe
      lemma1_rank(5, ok, 0.9, 1.5),                      // outside the envelope only
      lemma1_rank(6, Outcome::kChattering, 1.0, 1.0),    // failed, same outcome as 2
      lemma1_rank(7, ok, 0.95, kNaN),                    // inside (NaN envelope is not outside)
      lemma1_rank(8, Outcome::kInvalidScenario, kNaN, kNaN),  // least severe
      lemma1_rank(9, ok, 3.0, kNaN),                          // outside, envelope unknown
  };
  std::sort(v.begin(), v.end(), ranks_worse);
  std::vector<long> order;
  for (const RunRank& r : v) order.push_back(r.index);
  // Outside by envelope_ratio (3, 1.5, 0.8, then NaN), then left_tube,
  // chattering by index, invalid_scenario, then inside by bound_ratio.
  EXPECT_EQ(order, (std::vector<long>{3, 5, 1, 9, 4, 2, 6, 8, 7, 0}));
}

TEST(Report, DefaultStrataJson) {
  TempFile f("default");
  write_rows(f.path(), kRows);
  const ptree t = parse(report_of(f.path(), {}, true));

  EXPECT_EQ(num(t, "runs"), 20);
  EXPECT_EQ(num(t, "runs_planned"), 20);
  const ptree& out = at(t, "outcomes");
  EXPECT_EQ(num(out, "ok"), 16);  // 7 (A) + 4 (C) + 5 (B)
  EXPECT_EQ(num(out, "left_tube"), 1);
  EXPECT_EQ(num(out, "diverged"), 1);
  EXPECT_EQ(num(out, "nonfinite"), 1);
  EXPECT_EQ(num(out, "integrator_failure"), 1);
  EXPECT_EQ(out.size(), 5u);  // only the outcomes that occur

  // Headline: smooth = A (circle); C (rhombus with fillet, curvature jumps)
  // apart; B (sharp) in neither.
  // ok with Assumption 1 held: A 0,1,2,4,6,7 (6) of which inside 0,1,4,6 (4);
  // C 8,9,11 (3), all inside.
  const ptree& h = at(t, "headline");
  EXPECT_EQ(num(h, "inside"), 4);
  EXPECT_EQ(num(h, "n"), 6);
  EXPECT_DOUBLE_EQ(num(h, "fraction"), 4.0 / 6);
  const std::vector<std::string> hci = list(h, "ci");
  EXPECT_NEAR(std::stod(hci[0]), clopper_pearson(4, 6).lo, 1e-12);
  EXPECT_NEAR(std::stod(hci[1]), clopper_pearson(4, 6).hi, 1e-12);
  const ptree& hf = at(t, "headline_filleted");
  EXPECT_EQ(num(hf, "inside"), 3);
  EXPECT_EQ(num(hf, "n"), 3);
  EXPECT_NEAR(std::stod(list(hf, "ci")[0]), clopper_pearson(3, 3).lo, 1e-12);

  EXPECT_EQ(list(t, "by"), (std::vector<std::string>{"path.kind", "eps decade", "v_star bin"}));
  const auto s = strata(t);
  ASSERT_EQ(s.size(), 3u);
  // Sorted: circle < rhombus; then v_star bin [0.02, …) < [0.035, …].
  const ptree& A = *s[0];
  const ptree& C = *s[1];
  const ptree& B = *s[2];
  EXPECT_EQ(at(at(A, "key"), "path.kind").data(), "circle");
  EXPECT_EQ(at(at(A, "key"), "eps decade").data(), "rigid");
  EXPECT_EQ(at(at(A, "key"), "v_star bin").data(), "[0.02, 0.025)");
  EXPECT_EQ(at(at(C, "key"), "eps decade").data(), "1e-06");  // 3e-6 ∈ [1e-6, 1e-5)
  EXPECT_EQ(at(at(C, "key"), "v_star bin").data(), "[0.02, 0.025)");
  EXPECT_EQ(at(at(B, "key"), "path.kind").data(), "rhombus");
  EXPECT_EQ(at(at(B, "key"), "eps decade").data(), "1e-06");
  EXPECT_EQ(at(at(B, "key"), "v_star bin").data(), "[0.035, 0.04]");  // last bin holds max

  // A: ok 0,1,2,3,4,6,7 (7); inside ≤ 1: 0.5, 0.9, 0.3, 1.0, 0.7 → 5/7.
  // Sorted ratios 0.3 0.5 0.7 0.9 1.0 1.2 1.5 (m = 7, h = 6p):
  //   p50: h = 3 → 0.9;  p95: h = 5.7 → 1.2 + 0.7·0.3 = 1.41;
  //   p99: h = 5.94 → 1.2 + 0.94·0.3 = 1.482;  max 1.5.
  // d_ult 0.01 0.02 0.02 0.03 0.04 0.05 0.06: p95 → 0.05 + 0.7·0.01 = 0.057.
  // A1 held among ok: all but 3 → 6/7. Worst (lemma1_rank; no envelope_ratio
  // here, so NaN): the ok runs outside the ball by bound_ratio, 7 (1.5) and
  // 2 (1.2), then 5 (left_tube).
  EXPECT_EQ(num(A, "runs"), 8);
  EXPECT_EQ(num(at(A, "outcomes"), "ok"), 7);
  EXPECT_EQ(num(at(A, "outcomes"), "left_tube"), 1);
  EXPECT_EQ(num(at(A, "outcomes"), "diverged"), 0);
  EXPECT_EQ(num(A, "ok"), 7);
  EXPECT_EQ(num(A, "inside"), 5);
  EXPECT_DOUBLE_EQ(num(A, "inside_fraction"), 5.0 / 7);
  EXPECT_NEAR(std::stod(list(A, "inside_ci")[0]), clopper_pearson(5, 7).lo, 1e-12);
  EXPECT_NEAR(num(at(A, "bound_ratio"), "p50"), 0.9, 1e-12);
  EXPECT_NEAR(num(at(A, "bound_ratio"), "p95"), 1.41, 1e-12);
  EXPECT_NEAR(num(at(A, "bound_ratio"), "p99"), 1.482, 1e-12);
  EXPECT_NEAR(num(at(A, "bound_ratio"), "max"), 1.5, 1e-12);
  EXPECT_NEAR(num(A, "d_ult_p95"), 0.057, 1e-12);
  EXPECT_DOUBLE_EQ(num(A, "assumption1_held_fraction"), 6.0 / 7);
  EXPECT_EQ(list(A, "worst"), (std::vector<std::string>{"7", "2", "5"}));

  // C: ok 8,9,11,12 (4); inside 0.2, 0.8, 0.8 → 3/4; CI hi = 0.975^(1/4) (k = n−1).
  // Sorted 0.2 0.8 0.8 2.0 (h = 3p): p50: h = 1.5 → 0.8; p95: h = 2.85 →
  //   0.8 + 0.85·1.2 = 1.82; p99: h = 2.97 → 0.8 + 0.97·1.2 = 1.964; max 2.0.
  // d_ult 0.1 0.2 0.3 0.4: p95 → 0.3 + 0.85·0.1 = 0.385. A1: 8, 9, 11 → 3/4.
  // Worst: 12 (ok, outside: 2.0), then not ok by severity, 10 (diverged)
  // before 13 (nonfinite).
  EXPECT_EQ(num(C, "runs"), 6);
  EXPECT_EQ(num(C, "inside"), 3);
  EXPECT_DOUBLE_EQ(num(C, "inside_fraction"), 0.75);
  EXPECT_NEAR(std::stod(list(C, "inside_ci")[1]), std::pow(0.975, 0.25), 1e-9);
  EXPECT_NEAR(num(at(C, "bound_ratio"), "p50"), 0.8, 1e-12);
  EXPECT_NEAR(num(at(C, "bound_ratio"), "p95"), 1.82, 1e-12);
  EXPECT_NEAR(num(at(C, "bound_ratio"), "p99"), 1.964, 1e-12);
  EXPECT_NEAR(num(at(C, "bound_ratio"), "max"), 2.0, 1e-12);
  EXPECT_NEAR(num(C, "d_ult_p95"), 0.385, 1e-12);
  EXPECT_DOUBLE_EQ(num(C, "assumption1_held_fraction"), 0.75);
  EXPECT_EQ(list(C, "worst"), (std::vector<std::string>{"12", "10", "13"}));

  // B: ok 14,15,16,18,19 (5); inside 0.6, 0.4 → 2/5 (19's NaN is not inside).
  // Ratios without NaN 0.4 0.6 1.1 1.1: p50: h = 1.5 → 0.6 + 0.5·0.5 = 0.85;
  //   p95, p99, max: 1.1. d_ult 0.01 0.05 0.07 0.09: p95 → 0.07 + 0.85·0.02 = 0.087.
  // A1: 5/5. Worst: the ok runs outside, the tie 1.1 → 15 before 16, then
  // 19 (NaN bound_ratio: outside, unknown how far); 17 (not ok) after them.
  EXPECT_EQ(num(B, "runs"), 6);
  EXPECT_EQ(num(B, "ok"), 5);
  EXPECT_EQ(num(B, "inside"), 2);
  EXPECT_DOUBLE_EQ(num(B, "inside_fraction"), 0.4);
  EXPECT_NEAR(num(at(B, "bound_ratio"), "p50"), 0.85, 1e-12);
  EXPECT_NEAR(num(at(B, "bound_ratio"), "p95"), 1.1, 1e-12);
  EXPECT_NEAR(num(at(B, "bound_ratio"), "max"), 1.1, 1e-12);
  EXPECT_NEAR(num(B, "d_ult_p95"), 0.087, 1e-12);
  EXPECT_DOUBLE_EQ(num(B, "assumption1_held_fraction"), 1.0);
  EXPECT_EQ(list(B, "worst"), (std::vector<std::string>{"15", "16", "19"}));
}

TEST(Report, CustomKeys) {
  TempFile f("custom");
  write_rows(f.path(), kRows);
  // path.kind, contact.eps: C (3e-6) and B (1e-6) share the decade 1e-06.
  const ptree t = parse(report_of(f.path(), {"path.kind", " contact.eps"}, true));
  EXPECT_EQ(list(t, "by"), (std::vector<std::string>{"path.kind", "contact.eps"}));
  const auto s = strata(t);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(at(at(*s[0], "key"), "contact.eps").data(), "rigid");
  const ptree& R = *s[1];
  EXPECT_EQ(at(at(R, "key"), "path.kind").data(), "rhombus");
  EXPECT_EQ(at(at(R, "key"), "contact.eps").data(), "1e-06");
  // 12 runs, ok 4 + 5 = 9, inside 3 + 2 = 5. Ratios 0.2 0.4 0.6 0.8 0.8 1.1 1.1 2.0
  // (m = 8, h = 7p): p50: h = 3.5 → 0.8; p95: h = 6.65 → 1.1 + 0.65·0.9 = 1.685.
  // Worst: the ok runs outside, 12 (2.0), then 15 and 16 (1.1, by index).
  EXPECT_EQ(num(R, "runs"), 12);
  EXPECT_EQ(num(R, "ok"), 9);
  EXPECT_EQ(num(R, "inside"), 5);
  EXPECT_NEAR(num(at(R, "bound_ratio"), "p50"), 0.8, 1e-12);
  EXPECT_NEAR(num(at(R, "bound_ratio"), "p95"), 1.685, 1e-12);
  EXPECT_EQ(list(R, "worst"), (std::vector<std::string>{"12", "15", "16"}));

  // A numeric field with two values: one stratum each ("0" before "1").
  // Not held: 3, 10, 12, 17 → 4 runs; held: 16.
  const ptree t_a1 = parse(report_of(f.path(), {"assumption1_held"}, true));
  const auto a1 = strata(t_a1);
  ASSERT_EQ(a1.size(), 2u);
  EXPECT_EQ(at(at(*a1[0], "key"), "assumption1_held").data(), "0");
  EXPECT_EQ(num(*a1[0], "runs"), 4);
  EXPECT_EQ(num(*a1[1], "runs"), 16);

  // More than 8 distinct values: bins over [0, 19]; a quarter of the range
  // is 4.75, rounded up to the step 5 → [0, 5) ... [15, 20], 5 runs each.
  const ptree t_ix = parse(report_of(f.path(), {"index"}, true));
  const auto ix = strata(t_ix);
  ASSERT_EQ(ix.size(), 4u);
  EXPECT_EQ(at(at(*ix[0], "key"), "index").data(), "[0, 5)");
  EXPECT_EQ(at(at(*ix[1], "key"), "index").data(), "[5, 10)");
  EXPECT_EQ(at(at(*ix[3], "key"), "index").data(), "[15, 20]");
  for (const ptree* p : ix) EXPECT_EQ(num(*p, "runs"), 5);

  // A text field other than path.kind: the outcome itself.
  const ptree t_oc = parse(report_of(f.path(), {"outcome"}, true));
  const auto oc = strata(t_oc);
  ASSERT_EQ(oc.size(), 5u);
  EXPECT_EQ(at(at(*oc[0], "key"), "outcome").data(), "diverged");  // alphabetical
}

TEST(Report, EpsDecadesSortNumerically) {
  TempFile f("decades");
  std::vector<Row> rows;
  // Decade boundaries as written: 1e-9 and 9.99e-9 → 1e-09; 1e-8 → 1e-08.
  for (const double eps : {1e-8, 0.0, 1e-9, 9.99e-9, 1e-10, 5e-3})
    rows.push_back({"line", 0, eps, 0.03, kOk, 0.5, 0.01, true});
  write_rows(f.path(), rows);
  const ptree t = parse(report_of(f.path(), {"contact.eps"}, true));
  std::vector<std::string> labels;
  std::vector<double> counts;
  for (const ptree* p : strata(t)) {
    labels.push_back(at(at(*p, "key"), "contact.eps").data());
    counts.push_back(num(*p, "runs"));
  }
  // "1e-10" sorts before "1e-09" by value, not by text.
  EXPECT_EQ(labels, (std::vector<std::string>{"rigid", "1e-10", "1e-09", "1e-08", "1e-03"}));
  EXPECT_EQ(counts, (std::vector<double>{1, 1, 2, 1, 1}));
  // All v_star equal: one closed bin. A line is smooth: 6 of 6 in the headline.
  const ptree d = parse(report_of(f.path(), {}, true));
  EXPECT_EQ(at(at(*strata(d)[0], "key"), "v_star bin").data(), "[0.03, 0.03]");
  EXPECT_EQ(num(at(d, "headline"), "inside"), 6);
  EXPECT_EQ(num(at(d, "headline"), "n"), 6);
  EXPECT_DOUBLE_EQ(std::stod(list(at(d, "headline"), "ci")[1]), 1.0);
}

TEST(Report, UnknownKeyIsInputError) {
  TempFile f("unknown");
  write_rows(f.path(), kRows);
  try {
    report_of(f.path(), {"path.knd"}, false);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'path.knd'"), std::string::npos) << m;
    EXPECT_NE(m.find("path.kind"), std::string::npos) << m;  // the section's fields
  }
  try {
    report_of(f.path(), {"speed"}, true);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'speed'"), std::string::npos) << m;
    EXPECT_NE(m.find("bound_ratio"), std::string::npos) << m;
  }
}

TEST(Report, TextOutput) {
  TempFile f("text");
  write_rows(f.path(), kRows);
  const std::string s = report_of(f.path(), {}, false);
  const std::vector<std::string> l = lines_of(s);
  ASSERT_GE(l.size(), 6u) << s;
  // 4/6 = 66.67%; CI bounds from the same interval as the JSON. The
  // headline is broken into lines that fit 100 columns.
  EXPECT_EQ(l[0].rfind("Lemma 1 holds in 4 of 6 runs (66.67%, 95% CI [", 0), 0u) << l[0];
  EXPECT_NE(l[0].find("on smooth paths"), std::string::npos) << l[0];
  EXPECT_EQ(l[1], "  (circle, spline, line) with Assumption 1 held and outcome ok");
  EXPECT_EQ(l[2].rfind("  and in 3 of 3 runs (100%, 95% CI [", 0), 0u) << l[2];
  EXPECT_NE(l[2].find("on filleted rhombi"), std::string::npos) << l[2];
  EXPECT_EQ(l[3], "  (curvature jumps at the tangent points)");
  EXPECT_EQ(l[4],
            "20 runs (20 planned): ok 16, left_tube 1, diverged 1, nonfinite 1, "
            "integrator_failure 1");
  // The envelope after the counts (these rows have no envelope_ratio: NaN
  // counts as not kept, as a NaN bound_ratio counts as outside).
  EXPECT_EQ(l[5].rfind("Lemma 1's envelope (envelope_ratio <= 1) is kept in 0 of 6 runs", 0), 0u)
      << l[5];
  // Every stratum fails here (A: 2 out of the ball, C: 1, B: 3 with the NaN
  // one), so the compact table has all three.
  EXPECT_NE(s.find("[0.035, 0.04]"), std::string::npos);
  EXPECT_NE(s.find("7, 2, 5"), std::string::npos);  // A's worst runs
  for (const std::string& line : l) EXPECT_LE(line.size(), 100u) << line;
}

// ------------------------------------------------ the compact text report

namespace {

// 60 strata: 3 path kinds x 5 ε decades x 4 v_star bins, in the report's
// stratum order (kinds alphabetical, decades and bins ascending), with the
// labels the report must print worked out here.
const std::vector<std::string> kKinds = {"circle", "line", "rhombus"};
const std::vector<std::pair<double, std::string>> kEps = {
    {0, "rigid"}, {2e-8, "1e-08"}, {3e-6, "1e-06"}, {4e-4, "1e-04"}, {5e-2, "1e-02"}};
// v_star over [0.02, 0.1]: four bins of width 0.02, no value on an inner edge.
const std::vector<std::pair<double, int>> kVstar = {
    {0.02, 0}, {0.03, 0}, {0.05, 1}, {0.07, 2}, {0.1, 3}};
const std::vector<std::string> kBins = {"[0.02, 0.04)", "[0.04, 0.06)", "[0.06, 0.08)",
                                        "[0.08, 0.1]"};

struct Key {
  int kind, eps, bin;
  auto operator<=>(const Key&) const = default;
};
struct Tally {
  long runs = 0, ok = 0, out_ball = 0, out_env = 0;
  long not_ok() const { return runs - ok; }
};

// Random failures on rhombi (the faster and the softer, the more), and
// rhombus / 1e-06 / [0.08, 0.1] made the stratum with the most ok runs
// outside the ball: four extra runs there, all outside.
std::vector<Row> many_strata(std::map<Key, Tally>* tally) {
  std::vector<Row> rows;
  std::vector<Key> keys;
  std::mt19937_64 g(7);
  std::uniform_real_distribution<double> U(0, 1);
  for (int k = 0; k < 3; ++k)
    for (int e = 0; e < 5; ++e)
      for (const auto& [v, bin] : kVstar)
        for (int rep = 0; rep < 3 + (k == 2 && e == 2 && bin == 3 ? 4 : 0); ++rep) {
          const bool rhombus = k == 2;
          const bool forced = rep >= 3;
          const bool fails = rhombus && v >= 0.07 && (forced || U(g) < 0.3);
          const bool lost = rhombus && e >= 3 && v >= 0.05 && !forced && U(g) < 0.4;
          const double br = fails ? 1 + U(g) : 0.9 * U(g);
          const double env = rhombus && U(g) < 0.2 ? 1.2 : 0.5;
          rows.push_back({kKinds[k], rhombus ? 0.5 : 0, kEps[e].first, v,
                          lost ? Outcome::kLeftTube : kOk, lost ? kNaN : br, 0.01, U(g) > 0.1,
                          env});
          keys.push_back({k, e, bin});
        }
  for (std::size_t i = 0; i < rows.size(); ++i) {
    Tally& t = (*tally)[keys[i]];
    const Row& r = rows[i];
    ++t.runs;
    if (r.outcome != kOk) continue;
    ++t.ok;
    t.out_ball += !(r.bound_ratio <= 1);
    t.out_env += !(r.envelope_ratio <= 1);
  }
  return rows;
}

// A row of the compact table: the stratum its labels name and the figures
// after them (runs, not ok, out ball, out env, br max, worst runs...).
bool parse_row(const std::string& l, Key* key, std::vector<std::string>* rest) {
  std::istringstream is(l);
  std::string kind, eps;
  is >> kind >> eps;
  const auto k = std::find(kKinds.begin(), kKinds.end(), kind);
  auto e = std::find_if(kEps.begin(), kEps.end(), [&](const auto& p) { return p.second == eps; });
  const auto open = l.find('['), close = l.find_first_of(")]", open);
  if (k == kKinds.end() || e == kEps.end() || open == std::string::npos ||
      close == std::string::npos)
    return false;
  const auto b = std::find(kBins.begin(), kBins.end(), l.substr(open, close - open + 1));
  if (b == kBins.end()) return false;
  *key = {static_cast<int>(k - kKinds.begin()), static_cast<int>(e - kEps.begin()),
          static_cast<int>(b - kBins.begin())};
  rest->clear();
  std::istringstream r(l.substr(close + 1));
  for (std::string t; r >> t;) rest->push_back(t);
  return true;
}

}  // namespace

// The default text fits a terminal and names the strata that fail most:
// which those are is worked out here from the rows, by the rule of
// report.hpp (the top 4 by each count, ties to fewer runs, then the order).
TEST(Report, CompactTextFitsATerminalAndShowsTheStrataThatFailMost) {
  TempFile f("compact");
  std::map<Key, Tally> tally;
  const std::vector<Row> rows = many_strata(&tally);
  write_rows(f.path(), rows);
  ASSERT_EQ(tally.size(), 60u);

  // The expected strata.
  std::vector<std::pair<Key, Tally>> all(tally.begin(), tally.end());  // the report's order
  std::set<Key> expected;
  auto top = [&](long (*count)(const Tally&), long (*of)(const Tally&)) {
    std::vector<std::pair<Key, Tally>> v;
    for (const auto& kt : all)
      if (count(kt.second) > 0) v.push_back(kt);
    std::stable_sort(v.begin(), v.end(), [&](const auto& a, const auto& b) {
      if (count(a.second) != count(b.second)) return count(a.second) > count(b.second);
      return of(a.second) < of(b.second);
    });
    for (std::size_t i = 0; i < std::min<std::size_t>(4, v.size()); ++i)
      expected.insert(v[i].first);
  };
  auto ok = [](const Tally& t) { return t.ok; };
  top([](const Tally& t) { return t.out_ball; }, ok);
  top([](const Tally& t) { return t.out_env; }, ok);
  top([](const Tally& t) { return t.not_ok(); }, [](const Tally& t) { return t.runs; });
  ASSERT_GT(expected.size(), 4u);
  long failing = 0;
  for (const auto& kt : all)
    failing += kt.second.out_ball + kt.second.out_env + kt.second.not_ok() > 0;
  ASSERT_GT(failing, static_cast<long>(expected.size()));  // so the cap is exercised
  // The stratum with the most ok runs outside the ball, alone at the top.
  Key worst{};
  long most = -1, second = -1;
  for (const auto& [k, t] : all) {
    if (t.out_ball > most)
      second = most, most = t.out_ball, worst = k;
    else
      second = std::max(second, t.out_ball);
  }
  ASSERT_GT(most, second);
  EXPECT_EQ(worst, (Key{2, 2, 3}));

  // The headline and the counts, from the rows: smooth = circle and line.
  long head_k = 0, head_n = 0, fil_k = 0, fil_n = 0, n_ok = 0;
  for (const Row& r : rows) {
    n_ok += r.outcome == kOk;
    if (r.outcome != kOk || !r.a1) continue;
    (r.kind == "rhombus" ? fil_n : head_n) += 1;
    (r.kind == "rhombus" ? fil_k : head_k) += r.bound_ratio <= 1;
  }
  const std::string text = report_of(f.path(), {}, false);
  const std::vector<std::string> l = lines_of(text);
  EXPECT_LE(l.size(), 40u) << text;
  for (const std::string& line : l) EXPECT_LE(line.size(), 100u) << line;
  ASSERT_GE(l.size(), 5u);
  EXPECT_EQ(l[0].rfind("Lemma 1 holds in " + std::to_string(head_k) + " of " +
                           std::to_string(head_n) + " runs (",
                       0),
            0u)
      << l[0];
  EXPECT_EQ(
      l[2].rfind("  and in " + std::to_string(fil_k) + " of " + std::to_string(fil_n) + " runs (",
                 0),
      0u)
      << l[2];
  const std::string n = std::to_string(rows.size());
  EXPECT_EQ(l[4], n + " runs (" + n + " planned): ok " + std::to_string(n_ok) + ", left_tube " +
                      std::to_string(static_cast<long>(rows.size()) - n_ok));

  // The table: the expected strata, the worst first, with their counts.
  const auto rule = std::find_if(l.begin(), l.end(), [](const std::string& x) {
    return !x.empty() && x.find_first_not_of('-') == std::string::npos;
  });
  ASSERT_NE(rule, l.end()) << text;
  std::set<Key> shown;
  bool first = true;
  for (auto it = rule + 1; it != l.end(); ++it) {
    Key k{};
    std::vector<std::string> rest;
    if (!parse_row(*it, &k, &rest)) break;
    ASSERT_GE(rest.size(), 6u) << *it;
    const Tally& t = tally.at(k);
    EXPECT_EQ(rest[0], std::to_string(t.runs)) << *it;
    EXPECT_EQ(rest[1], std::to_string(t.not_ok())) << *it;
    EXPECT_EQ(rest[2], std::to_string(t.out_ball)) << *it;
    EXPECT_EQ(rest[3], std::to_string(t.out_env)) << *it;
    if (first) {
      EXPECT_EQ(k, worst) << "the most outside the ball first: " << *it;
    }
    first = false;
    shown.insert(k);
  }
  EXPECT_EQ(shown, expected) << text;
  const std::string omitted = std::to_string(60 - expected.size()) +
                              " strata not shown (--full "
                              "lists all 60); figures: "
                              "slipbench plot RESULTS.h5 "
                              "OUTDIR";
  EXPECT_NE(std::find(l.begin(), l.end(), omitted), l.end()) << text;
  EXPECT_NE(text.find("Replay a worst run: slipbench replay RESULTS.h5 --run "), std::string::npos);
}

// --full: every stratum, each once, counted here from the rows.
TEST(Report, FullTextListsEveryStratum) {
  TempFile f("full");
  std::map<Key, Tally> tally;
  write_rows(f.path(), many_strata(&tally));
  const std::string text = report_of(f.path(), {}, false, true);
  std::map<Key, int> seen;
  for (const std::string& line : lines_of(text)) {
    Key k{};
    std::vector<std::string> rest;
    if (parse_row(line, &k, &rest)) {
      ++seen[k];
      EXPECT_EQ(rest.at(0), std::to_string(tally.at(k).runs)) << line;
    }
  }
  EXPECT_EQ(seen.size(), tally.size()) << text;
  for (const auto& [k, t] : tally) EXPECT_EQ(seen[k], 1) << k.kind << " " << k.eps << " " << k.bin;
  EXPECT_EQ(text.find("strata not shown"), std::string::npos);
}

// --full changes the text only: the JSON has every stratum either way.
TEST(Report, JsonIsTheSameWithAndWithoutFull) {
  TempFile a("json_full_a"), b("json_full_b");
  std::map<Key, Tally> tally;
  write_rows(a.path(), kRows);
  write_rows(b.path(), many_strata(&tally));
  for (const std::string* p : {&a.path(), &b.path()}) {
    const std::string compact = report_of(*p, {}, true, false),
                      full = report_of(*p, {}, true, true);
    EXPECT_EQ(compact, full);
    EXPECT_EQ(parse(compact).get_child("strata").size(), p == &a.path() ? 3u : tally.size());
  }
}

// Any study: long labels, many keys, a long preface and a long file name
// stay within 100 columns (labels cut, commands with a placeholder file).
TEST(Report, CompactTextCutsWhatIsTooWide) {
  TempFile f("wide");
  std::vector<Row> rows;
  for (int i = 0; i < 40; ++i) {
    std::string kind = "a-path-kind-with-a-long-name-" + std::to_string(10 + i % 7);  // 31 chars
    rows.push_back({kind, 0, i % 3 ? 1e-6 * i : 0, 0.02 + 0.001 * i,
                    i % 5 ? kOk : Outcome::kDiverged, i % 4 ? 0.5 : 1.5, 0.01 * i, i % 6 != 0,
                    0.5});
  }
  write_rows(f.path(), rows);
  const ResultsReader in(f.path());
  ReportOptions ro;
  ro.by = {"path.kind", "outcome", "contact.eps", "controller.v_star"};
  std::string preface = "falsify (cmaes):";
  for (int i = 0; i < 12; ++i) preface += " max envelope_ratio = " + std::to_string(i);
  ro.preface = {preface + "\nsecond line"};
  ro.file = "/" + std::string(120, 'd') + "/results.h5";
  for (const bool full : {false, true}) {
    ro.full = full;
    std::ostringstream os;
    write_report(os, in, ro);
    const std::vector<std::string> l = lines_of(os.str());
    // The preface first, broken into lines (each piece's words in order).
    const auto second = std::find(l.begin(), l.end(), "second line");
    ASSERT_NE(second, l.end()) << os.str();
    std::string joined;
    for (auto it = l.begin(); it != second; ++it) {
      if (!joined.empty()) joined += ' ';
      joined += it->substr(it->find_first_not_of(' '));
    }
    EXPECT_EQ(joined, preface);
    EXPECT_EQ((second + 1)->rfind("Lemma 1 holds in ", 0), 0u) << *(second + 1);
    if (full) continue;  // --full's table may be wide
    EXPECT_LE(l.size(), 40u) << os.str();
    for (const std::string& line : l) EXPECT_LE(line.size(), 100u) << line;
    // The kinds' labels cut (ending in ".."), never printed whole.
    EXPECT_NE(os.str().find("\na-path-k"), std::string::npos) << os.str();
    EXPECT_EQ(os.str().find("a-path-kind-with-a-long-name-"), std::string::npos) << os.str();
    EXPECT_NE(os.str().find("Replay a worst run: slipbench replay RESULTS.h5 --run "),
              std::string::npos)
        << os.str();
  }
}

// A study where nothing fails says so, and still points to --full.
TEST(Report, CompactTextWhenNothingFails) {
  TempFile f("fine");
  std::vector<Row> rows;
  for (const double v : {0.02, 0.03, 0.04})
    rows.push_back({"circle", 0, 0, v, kOk, 0.5, 0.01, true, 0.5});
  write_rows(f.path(), rows);
  const std::string text = report_of(f.path(), {}, false);
  EXPECT_NE(text.find("\nNo stratum has runs not ok, or ok runs outside the ball or the "
                      "envelope.\n3 strata not shown (--full lists all 3)"),
            std::string::npos)
      << text;
}

TEST(Report, JsonEscapesAndNulls) {
  TempFile f("json");
  // A stratum without ok runs: its figures are null, and a quoted kind is escaped.
  write_rows(f.path(), {{"we\"ird\\", 0, 0, 0.02, Outcome::kStepLimit, kNaN, kNaN, false}});
  const std::string js = report_of(f.path(), {"path.kind"}, true);
  const ptree t = parse(js);
  const ptree& s = *strata(t).at(0);
  EXPECT_EQ(at(at(s, "key"), "path.kind").data(), "we\"ird\\");
  EXPECT_TRUE(std::isnan(num(s, "inside_fraction")));
  EXPECT_TRUE(std::isnan(num(at(s, "bound_ratio"), "p95")));
  EXPECT_EQ(list(s, "worst"), (std::vector<std::string>{"0"}));
  EXPECT_EQ(num(at(t, "headline"), "n"), 0);
  EXPECT_NE(js.find("\"fraction\": null"), std::string::npos);
}

// ---------------------------------------------------------------- --compare

namespace {

// A paired study written by hand: law = grid(pena2014, samson), kv =
// grid(0, 1), 40 replicates; every (replicate, kv) group holds one run per
// law. Outcomes and d_ult from a seeded generator; the test counts the
// discordant pairs and the ratios itself.
struct PRow {
  long index, replicate;
  std::string law;
  double kv;
  bool ok;
  double d_ult;
};

std::vector<PRow> paired_rows() {
  std::vector<PRow> v;
  std::mt19937_64 g(11);
  std::uniform_real_distribution<double> U(0, 1);
  long i = 0;
  for (const char* law : {"pena2014", "samson"})
    for (double kv : {0.0, 1.0})
      for (long j = 0; j < 40; ++j) {
        const bool samson = std::string(law) == "samson";
        const bool ok = U(g) < (samson ? 0.7 : 0.9);
        // d_* = 1: d_ult is d_bound_ratio; samson's larger by 1.5x plus noise.
        const double d =
            (0.5 + 0.1 * static_cast<double>(j % 7)) * (samson ? 1.5 : 1.0) * (0.8 + 0.4 * U(g));
        // A failed run may still have a finite d_ult (a tube exit late in the
        // ultimate window): it must not enter the paired ratio.
        v.push_back({i++, j, law, kv, ok, ok ? d : (j % 2 ? 4.99 : kNaN)});
      }
  return v;
}

void write_paired(const std::string& path, const std::vector<PRow>& rows, bool drop_last) {
  const RowSchema schema = RowSchema::standard();
  ResultsMeta meta;
  meta.study_text =
      "[study]\nruns = 40\nsampler = grid\n[controller]\nlaw = grid(pena2014, samson)\nkv = "
      "grid(0, 1)\n";
  meta.seed = 1;
  meta.runs_planned = static_cast<long>(rows.size());
  meta.complete = !drop_last;
  const std::size_t n = rows.size() - (drop_last ? 1 : 0);
  std::vector<unsigned char> buf(schema.row_size() * n);
  for (std::size_t i = 0; i < n; ++i) {
    const PRow& r = rows[i];
    Scenario sc;
    apply_key(sc, "controller.law", r.law);
    sc.controller.kv = r.kv;
    sc.replicate = r.replicate;
    apply_key(sc, "path.kind", "circle");
    RunRecord rec;
    rec.outcome = r.ok ? Outcome::kOk : Outcome::kLeftTube;
    rec.d_ult = r.d_ult;
    rec.d_star = 1.0;
    rec.d_bound_ratio = r.d_ult;
    rec.envelope_ratio = 0.5;
    rec.bound_ratio = 0.5;
    rec.assumption1_held = true;
    rec.cpu_seconds = 1e-3;
    schema.pack(run_fields(r.index, sc, rec), buf.data() + i * schema.row_size());
  }
  ResultsWriter w(path, meta, schema, true);
  w.append(buf.data(), n);
  w.commit();
}

}  // namespace

// The pairing, counts and tests of report --compare against a count made
// here from the rows: b/c per binary outcome over (replicate, kv) groups,
// the median paired ratio of d_ult, and the exact p-values of
// paired_stats.hpp (tested on their own in paired_stats_test).
TEST(Compare, PairsByReplicateAndTheOtherGridKeys) {
  const TempFile f("compare");
  const std::vector<PRow> rows = paired_rows();
  write_paired(f.path(), rows, true);  // the last run lost: its pair drops out
  std::map<std::pair<long, double>, std::pair<const PRow*, const PRow*>> groups;
  for (std::size_t i = 0; i + 1 < rows.size(); ++i) {
    auto& gp = groups[{rows[i].replicate, rows[i].kv}];
    (rows[i].law == "pena2014" ? gp.first : gp.second) = &rows[i];
  }
  long pairs = 0, b_ok = 0, c_ok = 0, b_in = 0, c_in = 0, above = 0, below = 0;
  std::vector<double> ratios;
  for (const auto& [k, ab] : groups) {
    if (!ab.first || !ab.second) continue;
    ++pairs;
    const PRow &a = *ab.first, &b = *ab.second;
    b_ok += a.ok && !b.ok;
    c_ok += !a.ok && b.ok;
    const bool ia = a.ok && a.d_ult <= 1, ib = b.ok && b.d_ult <= 1;
    b_in += ia && !ib;
    c_in += !ia && ib;
    if (a.ok && b.ok) {
      ratios.push_back(b.d_ult / a.d_ult);
      above += b.d_ult > a.d_ult;
      below += b.d_ult < a.d_ult;
    }
  }
  ASSERT_EQ(pairs, 79);
  ASSERT_GT(b_ok + c_ok, 5);
  std::sort(ratios.begin(), ratios.end());
  const double median = ratios.size() % 2
                            ? ratios[ratios.size() / 2]
                            : 0.5 * (ratios[ratios.size() / 2 - 1] + ratios[ratios.size() / 2]);
  const ResultsReader in(f.path());
  CompareOptions co;
  co.keys = {"controller.law"};
  co.json = true;
  std::ostringstream os;
  write_compare(os, in, co);
  const ptree t = parse(os.str());
  EXPECT_EQ(t.get<std::string>("baseline"), "pena2014");
  const ptree& all = t.get_child("strata").front().second;
  EXPECT_EQ(all.get<long>("runs"), static_cast<long>(rows.size()) - 1);
  const ptree& p = all.get_child("paired").front().second;
  EXPECT_EQ(p.get<std::string>("setting"), "samson");
  EXPECT_EQ(p.get<long>("pairs"), pairs);
  EXPECT_EQ(p.get<long>("ok.baseline_only"), b_ok);
  EXPECT_EQ(p.get<long>("ok.setting_only"), c_ok);
  EXPECT_EQ(p.get<long>("inside_d_star.baseline_only"), b_in);
  EXPECT_EQ(p.get<long>("inside_d_star.setting_only"), c_in);
  EXPECT_NEAR(p.get<double>("ok.mcnemar_p"), mcnemar_exact_p(b_ok, c_ok), 1e-15);
  EXPECT_NEAR(p.get<double>("inside_d_star.mcnemar_p"), mcnemar_exact_p(b_in, c_in), 1e-15);
  EXPECT_EQ(p.get<long>("d_ult_ratio.n"), static_cast<long>(ratios.size()));
  EXPECT_DOUBLE_EQ(p.get<double>("d_ult_ratio.median"), median);
  EXPECT_EQ(p.get<long>("d_ult_ratio.above"), above);
  EXPECT_EQ(p.get<long>("d_ult_ratio.below"), below);
  EXPECT_NEAR(p.get<double>("d_ult_ratio.sign_test_p"), sign_test_p(above, below), 1e-15);
  EXPECT_GT(median, 1.2);  // the generator made samson's d_ult 1.5x
  EXPECT_LT(p.get<double>("d_ult_ratio.ci_lo"), median);
  EXPECT_GT(p.get<double>("d_ult_ratio.ci_hi"), median);
  // The baseline may be chosen: the ratio inverts, the counts swap.
  co.baseline = "samson";
  std::ostringstream os2;
  write_compare(os2, in, co);
  const ptree t2 = parse(os2.str());
  const ptree& q = t2.get_child("strata").front().second.get_child("paired").front().second;
  EXPECT_EQ(q.get<long>("ok.baseline_only"), c_ok);
  EXPECT_EQ(q.get<long>("ok.setting_only"), b_ok);
  EXPECT_EQ(q.get<long>("d_ult_ratio.above"), below);
}

// Bad --compare input: one line each (exit 2 through the CLI).
TEST(Compare, RefusesKeysWithoutVariationOrPairs) {
  const TempFile f("compare_bad");
  write_paired(f.path(), paired_rows(), false);
  const ResultsReader in(f.path());
  auto msg = [&](std::vector<std::string> keys, std::string baseline = "") {
    CompareOptions co;
    co.keys = std::move(keys);
    co.baseline = std::move(baseline);
    std::ostringstream os;
    try {
      write_compare(os, in, co);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(msg({"controller.k2"}),
            "report --compare: the results file does not vary 'controller.k2' (every run has 1)");
  EXPECT_EQ(msg({"controller.law"}, "kanayama"),
            "report --compare: --baseline 'kanayama' is not a setting of 'controller.law' "
            "(settings: pena2014, samson)");
  EXPECT_EQ(msg({"nope"}).rfind("report --compare: unknown field 'nope'", 0), 0u);
  // The replicate is unique per run for another key: no pairs.
  EXPECT_EQ(msg({"index"}).rfind("report --compare: no runs of 'index' form pairs", 0), 0u);
  // A stratum key that differs within pairs (the outcome) would split them.
  {
    CompareOptions co;
    co.keys = {"controller.law"};
    co.by = {"outcome"};
    std::ostringstream os;
    try {
      write_compare(os, in, co);
      ADD_FAILURE() << "--by outcome accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(
                    "report --compare: --by 'outcome' differs between the runs of a pair", 0),
                0u)
          << e.what();
    }
  }
  // Both grid keys at once: 4 settings, every group holds all four.
  EXPECT_EQ(msg({"controller.law", "controller.kv"}), "accepted");
}

// Lemma 1 is the paper's law's theorem: the headline counts only its runs
// and says how many runs of other laws it left out.
TEST(Compare, HeadlineCountsOnlyThePapersLaw) {
  const TempFile f("headline_laws");
  const std::vector<PRow> rows = paired_rows();
  write_paired(f.path(), rows, false);
  long pena_ok = 0, others = 0;
  for (const PRow& r : rows) {
    pena_ok += r.law == "pena2014" && r.ok;
    others += r.law != "pena2014";
  }
  const ptree t = parse(report_of(f.path(), {}, true));
  EXPECT_EQ(t.get<long>("headline.n"), pena_ok);
  EXPECT_EQ(t.get<long>("headline.inside"), pena_ok);
  EXPECT_EQ(t.get<long>("headline.other_law_runs"), others);
  EXPECT_NE(report_of(f.path(), {}, false).find("the 80 runs of other laws"), std::string::npos);
}

// Issue 24, point 4: the runs of a search are no sample, so neither the
// headline nor a stratum states a share or an interval of them, in text or
// JSON; the counts stay (the same as the sample's, worked out above for
// DefaultStrataJson). falsify --method random and estimate --method crude
// draw independent uniform points: theirs are samples and keep their shares.
TEST(Report, ASearchFileStatesCountsNotShares) {
  for (const std::string strategy :
       {"falsify method=cmaes objective=bound_ratio direction=max require=lemma1 budget=20",
        "estimate method=subset metric=bound_ratio op=> threshold=1 require=lemma1 p0=0.1 "
        "per_level=10"}) {
    TempFile f("search");
    write_rows(f.path(), kRows, "x", strategy);
    const ptree t = parse(report_of(f.path(), {}, true));
    EXPECT_EQ(at(t, "sample").data(), "false");
    EXPECT_EQ(num(at(t, "headline"), "inside"), 4);
    EXPECT_EQ(num(at(t, "headline"), "n"), 6);
    EXPECT_TRUE(std::isnan(num(at(t, "headline"), "fraction")));
    EXPECT_EQ(at(at(t, "headline"), "ci").data(), "null");
    EXPECT_EQ(at(at(t, "headline_filleted"), "ci").data(), "null");
    for (const ptree* st : strata(t)) {
      EXPECT_TRUE(std::isnan(num(*st, "inside_fraction")));
      EXPECT_EQ(at(*st, "inside_ci").data(), "null");
    }
    const std::string text = report_of(f.path(), {}, false, true);
    const std::string head = text.substr(0, text.find("Per stratum"));
    EXPECT_NE(head.find("Not a sample: " + strategy.substr(0, strategy.find(' '))),
              std::string::npos)
        << head;
    EXPECT_NE(head.find("Lemma 1 holds in 4 of 6 runs on smooth paths"), std::string::npos) << head;
    // No "k of n runs (p%, 95% CI [..])" (the "1% of the ball" of the
    // unconverged line is a threshold, not a share).
    EXPECT_FALSE(std::regex_search(head, std::regex("runs \\([0-9.]+%"))) << head;
    EXPECT_EQ(head.find("CI"), std::string::npos) << head;
  }
  for (const std::string strategy :
       {"sample", "falsify method=random objective=bound_ratio direction=max",
        "estimate method=crude metric=bound_ratio op=> threshold=1"}) {
    TempFile f("sampled");
    write_rows(f.path(), kRows, "x", strategy);
    const ptree t = parse(report_of(f.path(), {}, true));
    EXPECT_EQ(at(t, "sample").data(), "true") << strategy;
    EXPECT_DOUBLE_EQ(num(at(t, "headline"), "fraction"), 4.0 / 6) << strategy;
    EXPECT_NE(report_of(f.path(), {}, false).find("4 of 6 runs (66.67%, 95% CI"), std::string::npos)
        << strategy;
  }
}

// Issue 24, point 5: a key's bins span the study's distribution (the same
// bins for every shard and every sample size), widened to round edges. The
// rows' v_star spans [0.02, 0.04]; the study draws uniform(0.01, 0.05), a
// quarter of which is the step 0.01.
TEST(Report, BinsSpanTheStudysDistributionWithRoundEdges) {
  TempFile f("range");
  write_rows(f.path(), kRows, "[controller]\nv_star = uniform(0.01, 0.05)\n");
  const ptree t = parse(report_of(f.path(), {"controller.v_star"}, true));
  std::vector<std::string> labels;
  std::vector<long> runs;
  for (const ptree* st : strata(t)) {
    labels.push_back(at(at(*st, "key"), "controller.v_star").data());
    runs.push_back(static_cast<long>(num(*st, "runs")));
  }
  // Empty bins are no strata: 0.02 (indices 0-13) and 0.04 (14-19).
  EXPECT_EQ(labels, (std::vector<std::string>{"[0.02, 0.03)", "[0.04, 0.05]"}));
  EXPECT_EQ(runs, (std::vector<long>{14, 6}));
  // Without a readable study: the values' own range [0.02, 0.04], step 0.005.
  TempFile g("norange");
  write_rows(g.path(), kRows);
  const ptree u = parse(report_of(g.path(), {"controller.v_star"}, true));
  EXPECT_EQ(at(at(*strata(u).front(), "key"), "controller.v_star").data(), "[0.02, 0.025)");
  EXPECT_EQ(at(at(*strata(u).back(), "key"), "controller.v_star").data(), "[0.035, 0.04]");
}

// Issue 24, point 3: a grid key's settings are never pooled. Every table
// of a paired file gets a column per grid key --by lacks, and a stratum
// holds the runs of one setting only (counted here from the rows).
TEST(Report, GridKeysAreColumnsOfEveryTable) {
  TempFile f("gridcols");
  const std::vector<PRow> rows = paired_rows();
  write_paired(f.path(), rows, false);
  std::map<std::pair<std::string, double>, long> per;
  for (const PRow& r : rows) ++per[{r.law, r.kv}];
  for (const std::vector<std::string>& by :
       {std::vector<std::string>{}, {"path.kind"}, {"controller.kv"}}) {
    const ptree t = parse(report_of(f.path(), by, true));
    const std::vector<std::string> keys = list(t, "by");
    ASSERT_NE(std::find(keys.begin(), keys.end(), "controller.law"), keys.end());
    ASSERT_NE(std::find(keys.begin(), keys.end(), "controller.kv"), keys.end());
    std::map<std::pair<std::string, double>, long> got;
    for (const ptree* st : strata(t))
      got[{at(at(*st, "key"), "controller.law").data(),
           std::stod(at(at(*st, "key"), "controller.kv").data())}] +=
          static_cast<long>(num(*st, "runs"));
    EXPECT_EQ(got, per);
  }
  // The text tables name both keys (short headers where the table is full).
  const std::string full = report_of(f.path(), {}, false, true);
  EXPECT_NE(full.find("controller.law"), std::string::npos);
  EXPECT_NE(full.find("controller.kv"), std::string::npos);
  // --compare controller.law: its blocks are split by the other grid key.
  const ResultsReader in(f.path());
  CompareOptions co;
  co.keys = {"controller.law"};
  co.json = true;
  std::ostringstream os;
  write_compare(os, in, co);
  const ptree c = parse(os.str());
  const std::vector<std::string> cby = list(c, "by");
  EXPECT_NE(std::find(cby.begin(), cby.end(), "controller.kv"), cby.end());
  std::set<std::string> kvs;
  for (const auto& kv : c.get_child("strata")) {
    const auto k = kv.second.get_child("key").find("controller.kv");
    if (k != kv.second.get_child("key").not_found()) kvs.insert(k->second.data());
  }
  EXPECT_EQ(kvs, (std::set<std::string>{"0", "1"}));
}
