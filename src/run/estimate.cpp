#include "slipbench/run/estimate.hpp"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

#include "run/engine.hpp"
#include "run/falsify_internal.hpp"
#include "run/summary_text.hpp"
#include "search/subset.hpp"
#include "slipbench/run/falsify.hpp"
#include "slipbench/run/replay.hpp"
#include "slipbench/run/strategy.hpp"
#include "slipbench/stats/statistics.hpp"
#include "slipbench/util/rng.hpp"
#include "util/text.hpp"

namespace slipbench {

namespace {

constexpr long kMaxStrata = 256;
constexpr int kMaxLevels = 40;
constexpr long kMaxSubsetPerLevel = 1000000;
constexpr long kMaxCrudePoints = 10000000;

using text::trim;

/// A choice key's dimension: its position among the random keys and options.
struct ChoiceDim {
  std::size_t dim;
  std::size_t options;
  std::string key;
  std::vector<std::string> labels;
};

std::vector<ChoiceDim> choice_dims(const Study& st) {
  std::vector<ChoiceDim> v;
  std::size_t d = 0;
  for (std::size_t j = 0; j < st.keys.size(); ++j) {
    const Distribution::Kind k = st.dists[j].kind;
    if (k == Distribution::Kind::kFixed || k == Distribution::Kind::kGrid) continue;
    if (k == Distribution::Kind::kChoice)
      v.push_back({d, st.dists[j].options.size(), st.keys[j], st.dists[j].options});
    ++d;
  }
  return v;
}

double phi(double z) {
  static const boost::math::normal_distribution<double> n01(0.0, 1.0);
  if (z < -38) return 1e-300;
  const double u = boost::math::cdf(n01, z);
  return std::clamp(u, 1e-300, 1.0 - 0x1.0p-53);
}

std::string fmt6(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}

}  // namespace

EstimateMethod estimate_method(const std::string& word) {
  if (word == "subset") return EstimateMethod::kSubset;
  if (word == "crude") return EstimateMethod::kCrude;
  throw InputError("--method '" + text::excerpt(word) + "': expected subset or crude");
}

void check_estimate(const Study& study, EstimateOptions& o) {
  if (o.event.empty()) throw InputError("estimate: --event 'METRIC > X' is required");
  // --event 'METRIC > X' (>=, <, <= too). Messages quote an excerpt of it.
  const std::string e = text::excerpt(o.event);
  std::size_t at = std::string::npos, len = 1;
  for (const char* op : {">=", "<=", ">", "<"}) {
    const auto p = o.event.find(op);
    if (p != std::string::npos) {
      at = p;
      len = std::strlen(op);
      o.greater = op[0] == '>';
      break;
    }
  }
  if (at == std::string::npos)
    throw InputError("--event '" + e +
                     "': expected 'METRIC > THRESHOLD' or 'METRIC < THRESHOLD', e.g. "
                     "'envelope_ratio > 1.5'");
  o.metric = trim(o.event.substr(0, at));
  const std::string num = trim(o.event.substr(at + len));
  if (!parse_finite_number(num, o.threshold))
    throw InputError("--event '" + e + "': the threshold '" + text::excerpt(num) +
                     "' is not a finite number");
  const RowSchema& s = RowSchema::standard();
  const int f = s.find(o.metric);
  if (f < 0 || s.fields()[f].kind == RowField::Kind::kStr || o.metric == "index")
    throw InputError("--event '" + e + "': '" + text::excerpt(o.metric) +
                     "' is not a numeric /runs metric (e.g. envelope_ratio, bound_ratio, "
                     "d_ult, u_max)");
  if (RowSchema::is_timing(o.metric))
    throw InputError("--event '" + e + "': '" + o.metric +
                     "' is the run's CPU time, which depends on the machine: an estimate of it "
                     "would not replay or resume; choose a metric of the run");
  const EstimateMethod method = estimate_method(o.method);
  if (!(o.p0 > 0 && o.p0 <= 0.5))
    throw InputError("--p0 " + fmt6(o.p0) + ": expected a number in (0, 0.5]");
  // A subset level's N points are held in memory (its chains' states), about
  // 100 + 24·dim bytes each; crude Monte Carlo streams its points.
  const long max_n = method == EstimateMethod::kSubset ? kMaxSubsetPerLevel : kMaxCrudePoints;
  if (o.per_level < 10 || o.per_level > max_n)
    throw InputError("--per-level " + std::to_string(o.per_level) +
                     ": expected an integer in [10, " +
                     (method == EstimateMethod::kSubset ? "1e6] with --method subset"
                                                        : "1e7] with --method crude"));
  if (o.budget < 0)
    throw InputError("--budget " + std::to_string(o.budget) +
                     ": expected an integer >= 1 (simulations in all; 0 or none: no limit)");
  if (method == EstimateMethod::kSubset && o.per_level * o.p0 < 2)
    throw InputError("--per-level " + std::to_string(o.per_level) + " with --p0 " + fmt6(o.p0) +
                     ": N·p0 must be at least 2 (chains to grow)");
  if (study.is_grid())
    throw InputError(study.file.source +
                     ": estimate integrates over the study's distributions; grid(...) keys "
                     "need sampler = grid, use choice(...) instead");
  if (study.dimensions() == 0)
    throw InputError(study.file.source +
                     ": no key has a distribution: there is no probability to estimate");
  long strata = 1;
  for (const ChoiceDim& c : choice_dims(study)) {
    strata *= static_cast<long>(c.options);
    if (method == EstimateMethod::kSubset && strata > kMaxStrata)
      throw InputError(study.file.source +
                       ": the choice(...) keys make more than 256 strata for subset simulation; "
                       "fix some of them (or use --method crude)");
  }
}

std::string estimate_strategy(const EstimateOptions& o) {
  std::ostringstream os;
  os << "estimate method=" << o.method << " metric=" << o.metric
     << " op=" << (o.greater ? ">" : "<") << " threshold=" << text::exact(o.threshold)
     << " require=" << (o.require_lemma1 ? "lemma1" : "none") << " p0=" << text::exact(o.p0)
     << " per_level=" << o.per_level;
  // Only when set: the strategy texts of files written before --budget
  // existed stay the same, so they resume.
  if (o.budget > 0) os << " budget=" << o.budget;
  return os.str();
}

namespace {

/// What subset and crude share: the options (checked), the event's g, the
/// strata found, /levels, the result combined and its words.
class EstimateStrategy : public Strategy {
 public:
  EstimateStrategy(const Study& study, const EstimateOptions& o, const RunOptions& run)
      : study_(study), o_(checked(study, o, run)), method_(estimate_method(o_.method)) {
    res_.options = o_;
    f_metric_ = RowSchema::standard().find(o_.metric);
    b_ = o_.greater ? o_.threshold : -o_.threshold;
    dim_ = static_cast<int>(study.dimensions());
  }

  std::string identity() const override { return estimate_strategy(o_); }
  std::vector<std::string> columns() const override {
    return {"stratum", "level", "chain", "weight"};
  }
  std::string status() const override { return status_; }

  void extra(ResultsWriter& w) const override {
    w.add_table(
        "levels", {"stratum", "level", "threshold", "p", "above", "gamma", "cov"}, levels_table_,
        {{"event", o_.event}, {"method", o_.method}, {"require", require_name(o_.require_lemma1)}});
  }

  /// The strata combined: Σ w p, Var = Σ w² (p cov)²; a stratum without the
  /// event adds its bound to the upper bound only.
  EstimateResult result() const {
    EstimateResult res = res_;
    res.simulations = used_;
    double var = 0;
    res.reached = !res.strata.empty();
    for (const EstimateStratum& st : res.strata) {
      if (st.reached) {
        res.p += st.weight * st.p;
        var += std::pow(st.weight * st.p * st.cov, 2);
        res.upper += st.weight * (method_ == EstimateMethod::kCrude ? st.upper
                                  : st.not_rare                     ? st.ci_hi
                                                                    : st.p * (1 + 2 * st.cov));
      } else {
        res.reached = false;
        res.upper += st.weight * st.upper;
      }
    }
    res.cov = res.p > 0 ? std::sqrt(var) / res.p : 0;
    res.not_rare = !res.strata.empty() && method_ == EstimateMethod::kSubset;
    for (const EstimateStratum& st : res.strata) res.not_rare = res.not_rare && st.not_rare;
    if (res.not_rare && res.strata.size() == 1) {
      res.ci_lo = res.strata[0].ci_lo;
      res.ci_hi = res.strata[0].ci_hi;
    }
    return res;
  }

  std::string summary_text(const RunSummary& sum) const override {
    if (sum.interrupted)
      return "  interrupted after " + std::to_string(sum.written) + " simulations";
    return "  " + std::to_string(used_) + " simulations (" + std::to_string(sum.computed) +
           " now), " + fmt(sum.wall_seconds, "%.1f") + " s wall\n" + estimate_words(result());
  }
  std::string summary_json(const RunSummary& sum, const std::string& out) const override {
    return estimate_json(result(), sum, out);
  }

 protected:
  /// The event's function g: its metric (negated for '<'), −inf where the
  /// requirements are broken or the metric is NaN; the event is g > b_.
  double g_of(const RowSchema& schema, const unsigned char* row) const {
    const double v = schema.number(row, f_metric_);
    if (std::isnan(v) || (o_.require_lemma1 && !lemma1_requirements_held(schema, row)))
      return -std::numeric_limits<double>::infinity();
    return o_.greater ? v : -v;
  }

  const Study& study_;
  const EstimateOptions o_;
  const EstimateMethod method_;
  int f_metric_ = -1, dim_ = 0;
  double b_ = 0;
  EstimateResult res_;
  std::vector<double> levels_table_;  // /levels rows
  long used_ = 0;
  std::string status_;

 private:
  static EstimateOptions checked(const Study& study, EstimateOptions o, const RunOptions& run) {
    check_estimate(study, o);
    if (run.shard_n != 1) throw InputError("estimate: --shard is for `run` only");
    return o;
  }
};

/// crude: --per-level uniform points (fewer within the budget), one batch;
/// p = k/N with its Clopper–Pearson interval.
class CrudeStrategy final : public EstimateStrategy {
 public:
  CrudeStrategy(const Study& study, const EstimateOptions& o, const RunOptions& run)
      : EstimateStrategy(study, o, run),
        n_(o_.budget > 0 ? std::min(o_.per_level, o_.budget) : o_.per_level) {
    status_ = "crude Monte Carlo, " + std::to_string(n_) + " points";
  }
  long planned() const override { return n_; }
  long ask() override {
    if (asked_) return 0;
    asked_ = true;
    return n_;
  }
  bool propose(long k, Proposal& p) const override {
    p.index = k;
    Stream s(stream_seed(study_.seed, static_cast<std::uint64_t>(p.index), 16));
    p.u.assign(dim_, 0);
    for (double& x : p.u) x = s.uniform();
    p.columns = {0, 0, -1, 1.0 / static_cast<double>(n_)};
    return true;
  }
  void tell(const RowBlock& rows) override {
    for (long k = 0; k < rows.count; ++k) hits_ += g_of(rows.schema, rows.row(k)) > b_;
    used_ += rows.count;
    if (!rows.last) return;
    res_.budget_exhausted = o_.budget > 0 && o_.budget < o_.per_level;
    const ClopperPearson ci = clopper_pearson(hits_, n_);
    res_.ci_lo = ci.lo;
    res_.ci_hi = ci.hi;
    EstimateStratum st;
    st.label = "all";
    st.simulations = used_;
    st.reached = hits_ > 0;
    st.p = static_cast<double>(hits_) / static_cast<double>(n_);
    st.cov = hits_ > 0 ? std::sqrt((1 - st.p) / (static_cast<double>(n_) * st.p)) : 0;
    st.upper = hits_ > 0 ? ci.hi : 1 - std::pow(0.05, 1.0 / static_cast<double>(n_));
    res_.strata.push_back(st);
    levels_table_.insert(levels_table_.end(),
                         {0, 0, b_, st.p, static_cast<double>(hits_), 0, st.cov});
  }

 private:
  const long n_;
  bool asked_ = false;
  long hits_ = 0;
};

/// subset: subset simulation (search/subset.hpp) in the standard normal
/// space, one per stratum of the choice keys' options, a level per batch.
class SubsetStrategy final : public EstimateStrategy {
 public:
  SubsetStrategy(const Study& study, const EstimateOptions& o, const RunOptions& run)
      : EstimateStrategy(study, o, run), choices_(choice_dims(study)) {
    for (const ChoiceDim& c : choices_) n_strata_ *= static_cast<long>(c.options);
  }
  long planned() const override { return n_strata_ * o_.per_level * static_cast<long>(kMaxLevels); }

  long ask() override {
    for (;;) {
      if (done_) return 0;
      if (!ss_) {
        if (s_ >= n_strata_) return 0;
        st_ = stratum(s_, opt_);
        SubsetSimulation::Options so;
        so.p0 = o_.p0;
        so.n = o_.per_level;
        so.threshold = b_;
        so.max_levels = kMaxLevels;
        ss_ = std::make_unique<SubsetSimulation>(
            dim_, stream_seed(study_.seed, static_cast<std::uint64_t>(s_), 15), so);
      }
      if (o_.budget > 0 && used_ >= o_.budget) {
        end_stratum(true);
        return 0;
      }
      pts_ = &ss_->ask();
      if (ss_->done()) {
        end_stratum(false);
        continue;
      }
      level_ = ss_->level();
      chains_ = ss_->asked_chains();
      // The probability a point of this level stands for.
      weight_ = st_.weight / static_cast<double>(o_.per_level);
      for (const auto& l : ss_->result().levels) weight_ *= l.p;
      n_ = static_cast<long>(pts_->size());
      // Within the budget: its last simulations are made and recorded, the
      // level is left unfinished.
      take_ = o_.budget > 0 ? std::min(n_, o_.budget - used_) : n_;
      status_ = (n_strata_ > 1
                     ? "stratum " + std::to_string(s_ + 1) + "/" + std::to_string(n_strata_) + ", "
                     : std::string()) +
                "level " + std::to_string(level_);
      g_.assign(static_cast<std::size_t>(take_), 0);
      return take_;
    }
  }

  bool propose(long k, Proposal& p) const override {
    p.index = used_ + k;
    p.u.resize(dim_);
    for (int d = 0; d < dim_; ++d) p.u[d] = phi((*pts_)[k][d]);
    // A choice key draws inside its stratum's option.
    for (std::size_t c = 0; c < choices_.size(); ++c) {
      const double nopt = static_cast<double>(choices_[c].options);
      double u = (static_cast<double>(opt_[c]) + p.u[choices_[c].dim]) / nopt;
      while (u > 0 && static_cast<std::size_t>(std::floor(u * nopt)) > opt_[c])
        u = std::nextafter(u, 0.0);
      p.u[choices_[c].dim] = u;
    }
    p.columns = {static_cast<double>(s_), static_cast<double>(level_),
                 static_cast<double>(chains_[k]), weight_};
    return true;
  }

  void tell(const RowBlock& rows) override {
    for (long k = 0; k < rows.count; ++k) g_[rows.first + k] = g_of(rows.schema, rows.row(k));
    if (!rows.last) return;
    used_ += take_;
    if (take_ < n_)
      end_stratum(true);
    else
      ss_->tell(g_);
  }

 private:
  /// Stratum s: its options (the last choice key varying fastest), label
  /// and probability.
  EstimateStratum stratum(long s, std::vector<std::size_t>& opt) const {
    opt.assign(choices_.size(), 0);
    EstimateStratum st;
    long r = s;
    for (std::size_t c = choices_.size(); c-- > 0;) {
      opt[c] = static_cast<std::size_t>(r % static_cast<long>(choices_[c].options));
      r /= static_cast<long>(choices_[c].options);
    }
    st.weight = 1;
    for (std::size_t c = 0; c < choices_.size(); ++c) {
      st.weight /= static_cast<double>(choices_[c].options);
      st.label += (c ? ", " : "") + choices_[c].key + "=" + choices_[c].labels[opt[c]];
    }
    if (st.label.empty()) st.label = "all";
    return st;
  }

  /// The stratum under way is done (`cut`: the budget ran out in it, and
  /// the estimate ends, the strata not started known only to be <= 1).
  void end_stratum(bool cut) {
    const SubsetSimulation::Result r = ss_->result();
    st_.simulations = r.simulations;
    st_.levels = static_cast<int>(r.levels.size());
    st_.max_value = o_.greater ? r.max_g : -r.max_g;
    if (cut) {
      // Not an estimate: the bound of the levels finished (1 before the first).
      st_.finished = false;
      st_.upper = ss_->upper_bound();
      res_.budget_exhausted = true;
    } else {
      st_.reached = r.reached;
      st_.p = r.p;
      st_.cov = r.cov;
      st_.upper = r.upper;
      st_.stalled = r.stalled;
      // Ended at level 0 with the event reached: at least N·p0 of N
      // independent points are in it, so this is crude Monte Carlo.
      if (r.reached && r.levels.size() == 1) {
        st_.not_rare = true;
        const ClopperPearson ci = clopper_pearson(r.levels[0].above, o_.per_level);
        st_.ci_lo = ci.lo;
        st_.ci_hi = ci.hi;
        st_.upper = ci.hi;
      }
    }
    for (std::size_t j = 0; j < r.levels.size(); ++j) {
      const auto& l = r.levels[j];
      levels_table_.insert(levels_table_.end(), {static_cast<double>(s_), static_cast<double>(j),
                                                 o_.greater ? l.threshold : -l.threshold, l.p,
                                                 static_cast<double>(l.above), l.gamma, l.cov});
    }
    res_.strata.push_back(st_);
    ss_.reset();
    ++s_;
    if (!cut) return;
    done_ = true;
    // Strata the budget left unstarted: nothing known of them.
    for (long s = s_; s < n_strata_; ++s) {
      std::vector<std::size_t> opt;
      EstimateStratum st = stratum(s, opt);
      st.finished = false;
      st.upper = 1;
      res_.strata.push_back(st);
    }
  }

  const std::vector<ChoiceDim> choices_;
  long n_strata_ = 1;
  // The stratum under way.
  long s_ = 0;
  std::vector<std::size_t> opt_;
  EstimateStratum st_;
  std::unique_ptr<SubsetSimulation> ss_;
  bool done_ = false;
  // The level under way (set by ask, read by propose on the engine's threads).
  const std::vector<std::vector<double>>* pts_ = nullptr;
  int level_ = 0;
  std::vector<long> chains_;
  double weight_ = 0;
  long n_ = 0, take_ = 0;
  std::vector<double> g_;
};

template <class S>
std::unique_ptr<Strategy> make(const Study& study, const std::any& options, const RunOptions& run) {
  return std::make_unique<S>(study, std::any_cast<const EstimateOptions&>(options), run);
}

}  // namespace

std::optional<EstimateResult> summarize_estimate(const ResultsReader& r, const std::string& path) {
  const ResultsMeta& m = r.meta();
  if (m.strategy.rfind("estimate ", 0) != 0 || !m.complete) return std::nullopt;
  // "estimate method=M metric=X op=> threshold=T require=R p0=P per_level=N [budget=B]"
  std::map<std::string, std::string> kv;
  std::istringstream words(m.strategy.substr(9));
  for (std::string w; words >> w;)
    if (const auto eq = w.find('='); eq != std::string::npos)
      kv[w.substr(0, eq)] = w.substr(eq + 1);
  auto need = [&](const char* k) -> const std::string& {
    const auto it = kv.find(k);
    if (it == kv.end())
      throw InputError(path + ": strategy '" + text::excerpt(m.strategy) + "' lacks " + k);
    return it->second;
  };
  EstimateOptions o;
  o.method = need("method");
  o.event = need("metric") + " " + need("op") + " " + need("threshold");
  o.require_lemma1 = need("require") == "lemma1";
  auto number = [&](const char* k) {
    double x = 0;
    if (!parse_finite_number(need(k), x))
      throw InputError(path + ": strategy '" + text::excerpt(m.strategy) + "': " + k +
                       " is not a number");
    return x;
  };
  o.p0 = number("p0");
  o.per_level = static_cast<long>(number("per_level"));
  if (kv.count("budget")) o.budget = static_cast<long>(number("budget"));
  const Study study = study_from_results(r, path);
  RunOptions run;
  std::unique_ptr<EstimateStrategy> s;
  if (estimate_method(o.method) == EstimateMethod::kSubset)
    s = std::make_unique<SubsetStrategy>(study, o, run);
  else
    s = std::make_unique<CrudeStrategy>(study, o, run);
  retell_finished(r, path, *s);
  return s->result();
}

const StrategyInfo& subset_strategy() {
  static const StrategyInfo info{"subset", "estimate", ".estimate.h5", &make<SubsetStrategy>};
  return info;
}
const StrategyInfo& crude_strategy() {
  static const StrategyInfo info{"crude", "estimate", ".estimate.h5", &make<CrudeStrategy>};
  return info;
}

EstimateResult estimate(const Study& study, EstimateOptions o, const RunOptions& ro,
                        RunSummary* run_summary) {
  check_estimate(study, o);
  std::unique_ptr<EstimateStrategy> s;
  if (estimate_method(o.method) == EstimateMethod::kCrude)
    s = std::make_unique<CrudeStrategy>(study, o, ro);
  else
    s = std::make_unique<SubsetStrategy>(study, o, ro);
  const RunSummary sum = drive(study, ro, *s);
  if (run_summary) *run_summary = sum;
  return s->result();
}

}  // namespace slipbench
