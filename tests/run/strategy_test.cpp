// The Strategy seam (include/slipbench/run/strategy.hpp, issue 23 point 1):
// a strategy of this test only, "ladder", is one class and one registration
// line, and the driver gives it everything the built-in ones have: the
// front end by name, the journal, a stop and --resume bit for bit, any
// thread count, its own columns and dataset, the trajectories it keeps, and
// a finished file told back to it.
#include "slipbench/run/strategy.hpp"

#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "../support/files.hpp"
#include "io/results_file_internal.hpp"
#include "run/engine.hpp"
#include "run/front_end.hpp"
#include "util/text.hpp"

using namespace slipbench;
using namespace slipbench::test;

namespace {

// ---- the test strategy: this class and the registration line below ----

/// ladder: evaluation k at u_d = (k + 0.5) / 16 on the cube's diagonal, in
/// batches of 4, until a run's envelope_ratio exceeds `threshold` (then
/// that batch is the last) or 16 runs are made.
struct LadderOptions {
  double threshold = 1;
};

class Ladder final : public Strategy {
 public:
  static constexpr long kRungs = 16, kBatch = 4;
  Ladder(const Study& study, const LadderOptions& o) : dims_(study.dimensions()), o_(o) {}

  std::string identity() const override { return "ladder threshold=" + text::exact(o_.threshold); }
  std::vector<std::string> columns() const override { return {"batch"}; }
  long planned() const override { return kRungs; }
  long ask() override {
    if (found_ >= 0 || used_ >= kRungs) return 0;
    first_ = used_;
    return kBatch;
  }
  bool propose(long k, Proposal& p) const override {
    p.index = first_ + k;
    p.u.assign(dims_, (static_cast<double>(p.index) + 0.5) / kRungs);
    p.columns = {static_cast<double>(first_ / kBatch)};
    return true;
  }
  void tell(const RowBlock& rows) override {
    const int f = rows.schema.find("envelope_ratio");
    for (long k = 0; k < rows.count; ++k) {
      const double v = rows.schema.number(rows.row(k), f);
      values_.push_back(v);
      if (found_ < 0 && v > o_.threshold) found_ = rows.schema.index(rows.row(k));
    }
    if (rows.last) used_ += kBatch;
  }
  std::optional<std::vector<long>> keep() const override {
    return found_ >= 0 ? std::vector<long>{found_} : std::vector<long>{};
  }
  void extra(ResultsWriter& w) const override {
    w.add_table("ladder", {"envelope_ratio"}, values_, {{"threshold", text::exact(o_.threshold)}});
  }
  std::string summary_text(const RunSummary& sum) const override {
    return "  " + std::to_string(sum.written) + " rungs; first above the threshold: run " +
           std::to_string(found_);
  }
  long found() const { return found_; }

 private:
  std::size_t dims_;
  LadderOptions o_;
  long first_ = 0, used_ = 0, found_ = -1;
  std::vector<double> values_;
};

std::unique_ptr<Strategy> make_ladder(const Study& study, const std::any& options,
                                      const RunOptions&) {
  return std::make_unique<Ladder>(study, std::any_cast<const LadderOptions&>(options));
}

SLIPBENCH_REGISTER_STRATEGY(ladder, (StrategyInfo{"ladder", "probe", ".ladder.h5", &make_ladder}));

// ---- the tests ----

// Filleted rhombi of 20 s (about 25 ms a run), three random keys.
const char* kStudy = R"([study]
name = ladder_test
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
t_end = 20
output_dt = 0.5
)";

/// envelope_ratio of rung k, evaluated directly (no strategy, no engine).
double direct(const Study& study, long k) {
  const std::vector<double> u(study.dimensions(), (static_cast<double>(k) + 0.5) / 16);
  for (const auto& [name, v] : evaluate_fields(study, k, u).numbers)
    if (name == "envelope_ratio") return v;
  return NAN;
}

/// A threshold the ladder crosses inside its 16 rungs, and the rows the
/// ladder must then make (batches up to the first crossing), by brute force.
struct Expected {
  double threshold;
  long rows, first;
};
Expected expected(const Study& study) {
  std::vector<double> v;
  for (long k = 0; k < 16; ++k) v.push_back(direct(study, k));
  // Just below the largest value of the second half: crossed at the latest there.
  double top = -INFINITY;
  for (long k = 8; k < 16; ++k) top = std::max(top, v[k]);
  Expected e{std::nextafter(top, -INFINITY), 16, -1};
  for (long k = 0; k < 16 && e.first < 0; ++k)
    if (v[k] > e.threshold) e = {e.threshold, 4 * (k / 4 + 1), k};
  return e;
}

PreparedCommand* prepare(std::unique_ptr<PreparedCommand>& slot, const std::string& out,
                         double threshold, int threads, bool resume = false) {
  CommandRequest r;
  r.command = "probe";
  r.method = "ladder";
  r.options = LadderOptions{threshold};
  r.file = parse_study_text(kStudy, "<ladder study>");
  r.out = out;
  r.threads = threads;
  r.resume = resume;
  slot = std::make_unique<PreparedCommand>(std::move(r));
  return slot.get();
}

/// /runs without the timing fields, as bytes per row.
std::vector<std::string> rows_of(const std::string& file) {
  const ResultsReader r(file);
  std::vector<std::string> v;
  r.for_each_row([&](const unsigned char* row, long) {
    std::string s;
    for (const RowField& f : r.schema().fields())
      if (!RowSchema::is_timing(f.name))
        s.append(reinterpret_cast<const char*>(row + f.offset), f.size);
    v.push_back(s);
  });
  return v;
}

TEST(Strategy, ATestStrategyIsOneClassAndOneRegistrationLine) {
  ASSERT_NE(find_strategy("ladder"), nullptr);
  EXPECT_EQ(method_list("probe"), "ladder");
  EXPECT_EQ(method_list("falsify"), "cmaes or random");
  const Study study = make_study(parse_study_text(kStudy, "<ladder study>"));
  const Expected e = expected(study);
  ASSERT_GE(e.first, 0);
  ASSERT_LT(e.rows, 16) << "the ladder must stop early for this test to mean anything";

  const std::string d = fresh_dir("strategy_", "one");
  std::unique_ptr<PreparedCommand> slot;
  PreparedCommand& pc = *prepare(slot, d + "/l.h5", e.threshold, 2);
  const RunSummary sum = pc.run();
  EXPECT_EQ(sum.written, e.rows);
  EXPECT_EQ(pc.strategy().summary_text(sum), "  " + std::to_string(e.rows) +
                                                 " rungs; first above the threshold: run " +
                                                 std::to_string(e.first));

  const ResultsReader r(d + "/l.h5");
  EXPECT_EQ(r.meta().strategy, "ladder threshold=" + text::exact(e.threshold));
  EXPECT_EQ(r.rows(), e.rows);
  EXPECT_TRUE(r.meta().complete);
  // Its own column, the points it proposed, and the values a direct
  // evaluation gives, bit for bit.
  const RowSchema& s = r.schema();
  const int f_batch = s.find("batch"), f_u = s.find("u.controller.v_star"),
            f_env = s.find("envelope_ratio");
  ASSERT_GE(f_batch, 0);
  ASSERT_GE(f_u, 0);
  r.for_each_row([&](const unsigned char* row, long) {
    const long k = s.index(row);
    EXPECT_EQ(s.number(row, f_batch), static_cast<double>(k / 4));
    EXPECT_EQ(s.number(row, f_u), (static_cast<double>(k) + 0.5) / 16);
    const double want = direct(study, k);
    EXPECT_EQ(std::memcmp(&want, row + s.fields()[f_env].offset, 8), 0) << "run " << k;
  });
  // The trajectory it asked to keep, and its own dataset.
  EXPECT_EQ(r.trajectory_indices(), std::vector<long>{e.first});
  {
    H5::H5File f(d + "/l.h5", H5F_ACC_RDONLY);
    hsize_t n = 0;
    f.openDataSet("ladder").getSpace().getSimpleExtentDims(&n);
    EXPECT_EQ(n, static_cast<hsize_t>(e.rows));
  }

  // Through the front end with another command's method: refused by name.
  CommandRequest bad;
  bad.command = "probe";
  bad.method = "cmaes";
  bad.file = parse_study_text(kStudy, "<ladder study>");
  bad.out = d + "/bad.h5";
  try {
    PreparedCommand refused(std::move(bad));
    FAIL() << "a method of another command was accepted";
  } catch (const InputError& err) {
    EXPECT_STREQ(err.what(), "--method 'cmaes': expected ladder");
  }
  EXPECT_FALSE(std::filesystem::exists(d + "/bad.h5"));
}

TEST(Strategy, TheSameOnAnyThreadCountAcrossAStopAndWhenToldAFinishedFile) {
  const Study study = make_study(parse_study_text(kStudy, "<ladder study>"));
  const Expected e = expected(study);
  const std::string d = fresh_dir("strategy_", "same");
  std::unique_ptr<PreparedCommand> a, b, c, again;
  prepare(a, d + "/t1.h5", e.threshold, 1)->run();
  prepare(b, d + "/t2.h5", e.threshold, 2)->run();
  EXPECT_EQ(rows_of(d + "/t1.h5"), rows_of(d + "/t2.h5"));

  // Stopped after the third run (the stop token, as SIGINT sets it), then
  // resumed: the same file as the run never stopped.
  {
    CommandRequest r;
    r.command = "probe";
    r.method = "ladder";
    r.options = LadderOptions{e.threshold};
    r.file = parse_study_text(kStudy, "<ladder study>");
    r.out = d + "/s.h5";
    r.threads = 1;
    c = std::make_unique<PreparedCommand>(std::move(r));
  }
  RunOptions stopped = c->options();
  long made = 0;
  stopped.before_run = [&](long) {
    if (++made == 3) stopped.stop.request_stop();
  };
  Ladder direct_ladder(study, LadderOptions{e.threshold});
  const RunSummary first = drive(study, stopped, direct_ladder);
  EXPECT_TRUE(first.interrupted);
  EXPECT_LT(first.written, e.rows);
  EXPECT_FALSE(ResultsReader(d + "/s.h5").meta().complete);
  const RunSummary rest = prepare(again, d + "/s.h5", e.threshold, 2, true)->run();
  EXPECT_EQ(rest.already, first.written);
  EXPECT_EQ(rows_of(d + "/s.h5"), rows_of(d + "/t1.h5"));

  // A finished file, resumed: nothing run, the file untouched, and the
  // strategy told its rows reaches the same result.
  const std::string before = bytes(d + "/t1.h5");
  std::unique_ptr<PreparedCommand> told;
  const RunSummary none = prepare(told, d + "/t1.h5", e.threshold, 2, true)->run();
  EXPECT_EQ(none.computed, 0);
  EXPECT_EQ(bytes(d + "/t1.h5"), before);
  EXPECT_EQ(static_cast<const Ladder&>(told->strategy()).found(), e.first);
}

}  // namespace
