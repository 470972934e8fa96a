// The "sample" strategy: `slipbench run`'s fixed plan (the study's sampler,
// sampling.hpp), one batch of the runs of this shard. It learns nothing from
// its rows, so the driver hands none back and a finished file is left as it
// is. runner.hpp's algorithm.
#include <memory>

#include "run/engine.hpp"
#include "run/runner_internal.hpp"
#include "run/summary_text.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/run/strategy.hpp"
#include "slipbench/sim/simulation.hpp"

namespace slipbench {

namespace {

class SampleStrategy final : public Strategy {
 public:
  SampleStrategy(const Study& study, const RunOptions& run)
      : study_(study), shard_i_(run.shard_i), shard_n_(run.shard_n) {}

  // "sample" keeps the journals and files of the releases before strategies.
  std::string identity() const override { return "sample"; }
  long planned() const override { return study_.total_runs(); }
  bool learns() const override { return false; }

  long ask() override {
    if (asked_) return 0;
    asked_ = true;
    // The plan is streamed, never stored: position p of this shard is run
    // shard_i + p·shard_n, at the sampler's point.
    const long total = study_.total_runs();
    return total > shard_i_ ? (total - shard_i_ + shard_n_ - 1) / shard_n_ : 0;
  }
  std::string summary_text(const RunSummary& sum) const override {
    // One line, so that the output fits 100 columns (the report does too).
    return "  " + std::to_string(sum.written) + " of " + std::to_string(sum.planned) + " runs (" +
           std::to_string(sum.computed) + " now, " + std::to_string(sum.already) +
           " from before), " + std::to_string(sum.failed) + " not ok, " +
           fmt(sum.wall_seconds, "%.1f") + " s wall";
  }

  bool propose(long p, Proposal& pr) const override {
    pr.index = shard_i_ + p * shard_n_;
    pr.u = sampler_point(study_, pr.index);
    return true;
  }

 private:
  const Study& study_;
  long shard_i_, shard_n_;
  bool asked_ = false;
};

std::unique_ptr<Strategy> make_sample(const Study& study, const std::any&, const RunOptions& run) {
  return std::make_unique<SampleStrategy>(study, run);
}

}  // namespace

const StrategyInfo& sample_strategy() {
  static const StrategyInfo info{"sample", "run", ".h5", &make_sample};
  return info;
}

RunSummary run_study(const Study& study, const RunOptions& opt) {
  SampleStrategy s(study, opt);
  return drive(study, opt, s);
}

void compute_row(const Study& study, long i, const RowSchema& schema, unsigned char* row,
                 Trajectory* traj) {
  schema.pack(evaluate_fields(study, i, sampler_point(study, i), traj), row);
}

}  // namespace slipbench
