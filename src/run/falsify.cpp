#include "slipbench/run/falsify.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>

#include "run/engine.hpp"
#include "run/falsify_internal.hpp"
#include "run/summary_text.hpp"
#include "search/cmaes.hpp"
#include "slipbench/run/strategy.hpp"
#include "slipbench/util/rng.hpp"
#include "util/text.hpp"

namespace slipbench {

namespace {

// Batch of the random baseline (independent of the thread count, so the
// evaluations do not depend on it).
constexpr long kRandomBatch = 64;
constexpr double kUnconverged = 0.01;  // transient_ratio above which a run is unconverged

double effective_threshold(const FalsifyOptions& o) {
  if (!std::isnan(o.threshold)) return o.threshold;
  return !o.minimize && RowSchema::is_bound_ratio(o.objective) ? 1.0 : NAN;
}

/// The value CMA-ES minimizes: requirements broken or NaN rank last.
double search_key(const FalsifyOptions& o, double value, bool held) {
  if (!held || std::isnan(value)) return std::numeric_limits<double>::infinity();
  return o.minimize ? value : -value;
}

bool beyond(const FalsifyOptions& o, double value, double threshold) {
  return !std::isnan(threshold) && (o.minimize ? value < threshold : value > threshold);
}

bool better(const FalsifyOptions& o, double a, double b) {
  return o.minimize ? a < b : a > b;
}

/// One row of /search: after evaluation k, the best value so far (keeping
/// the requirements), its run, the value of k and whether k kept them.
struct SearchRow {
  double evaluation, best_index, best_value, value, held;
};

/// Accumulates the summary and /search, evaluation by evaluation.
struct Tracker {
  const FalsifyOptions& o;
  FalsifySummary s;
  std::vector<SearchRow> table;
  // Positions in RowSchema::standard(), which every /runs schema starts with.
  int f_obj = -1, f_tr = -1;
  explicit Tracker(const FalsifyOptions& opt) : o(opt) {
    s.objective = o.objective;
    s.minimize = o.minimize;
    s.require_lemma1 = o.require_lemma1;
    s.method = o.method;
    s.budget = o.budget;
    s.threshold = effective_threshold(o);
    f_obj = RowSchema::standard().find(o.objective);
    f_tr = RowSchema::standard().find("transient_ratio");
  }
  void add(const RowSchema& schema, const unsigned char* row) {
    const long k = s.evaluations++;
    const double v = schema.number(row, f_obj);
    const bool held = !o.require_lemma1 || lemma1_requirements_held(schema, row);
    if (held && !std::isnan(v)) {
      ++s.kept;
      if (s.best_index < 0 || better(o, v, s.best_value)) {
        s.best_value = v;
        s.best_index = schema.index(row);
        s.best_unconverged = f_tr >= 0 && schema.number(row, f_tr) > kUnconverged;
      }
      if (beyond(o, v, s.threshold)) {
        ++s.counterexamples;
        if (s.first_counterexample < 0) s.first_counterexample = k + 1;
        if (f_tr >= 0 && schema.number(row, f_tr) > kUnconverged) ++s.unconverged;
      }
    }
    table.push_back({static_cast<double>(k), static_cast<double>(s.best_index), s.best_value, v,
                     held ? 1.0 : 0.0});
  }
};

}  // namespace

std::string falsify_strategy(const FalsifyOptions& o) {
  std::ostringstream os;
  os << "falsify method=" << o.method << " objective=" << o.objective
     << " direction=" << (o.minimize ? "min" : "max")
     << " require=" << (o.require_lemma1 ? "lemma1" : "none") << " budget=" << o.budget
     << " threshold="
     << (std::isnan(o.threshold) ? std::string("default") : text::exact(o.threshold));
  return os.str();
}

bool parse_falsify_strategy(const std::string& text, FalsifyOptions& o) {
  std::istringstream is(text);
  std::string word;
  if (!(is >> word) || word != "falsify") return false;
  while (is >> word) {
    const auto eq = word.find('=');
    if (eq == std::string::npos) return false;
    const std::string k = word.substr(0, eq), v = word.substr(eq + 1);
    if (k == "method")
      o.method = v;
    else if (k == "objective")
      o.objective = v;
    else if (k == "direction")
      o.minimize = v == "min";
    else if (k == "require")
      o.require_lemma1 = v == "lemma1";
    else if (k == "budget")
      o.budget = std::atol(v.c_str());
    else if (k == "threshold")
      o.threshold = v == "default" ? NAN : std::strtod(v.c_str(), nullptr);
  }
  return true;
}

FalsifyMethod falsify_method(const std::string& word) {
  if (word == "cmaes") return FalsifyMethod::kCmaes;
  if (word == "random") return FalsifyMethod::kRandom;
  throw InputError("--method '" + text::excerpt(word) + "': expected cmaes or random");
}

void check_falsify(const Study& study, const FalsifyOptions& o) {
  const RowSchema& s = RowSchema::standard();
  const int f = s.find(o.objective);
  if (f < 0 || s.fields()[f].kind == RowField::Kind::kStr || o.objective == "index" ||
      o.objective.rfind("u.", 0) == 0) {
    std::string names;
    for (const char* n : {"envelope_ratio", "bound_ratio", "e_ult", "d_ult", "d_max", "corner_dev",
                          "u_max", "sat_fraction", "alpha_ult", "speed_err_ult"})
      names += std::string(names.empty() ? "" : ", ") + n;
    throw InputError("--objective '" + text::excerpt(o.objective) +
                     "': not a numeric /runs metric; allowed are the record's numeric fields, "
                     "e.g. " +
                     names);
  }
  if (RowSchema::is_timing(o.objective))
    throw InputError("--objective '" + o.objective +
                     "': the run's CPU time depends on the machine, so a search driven by it "
                     "would not replay or resume; choose a metric of the run");
  if (!std::isnan(o.threshold) && !std::isfinite(o.threshold))
    throw InputError("--threshold: expected a finite number");
  if (o.budget <= 0)
    throw InputError("--budget " + std::to_string(o.budget) + ": expected an integer >= 1");
  if (o.budget > 100000000)
    throw InputError("--budget " + std::to_string(o.budget) + ": at most 1e8 simulations");
  falsify_method(o.method);
  if (study.is_grid())
    throw InputError(study.file.source +
                     ": falsify searches the study's distributions; grid(...) keys need "
                     "sampler = grid, use choice(...) instead");
  if (study.dimensions() == 0)
    throw InputError(study.file.source +
                     ": no key has a distribution, so there is nothing to search; give the "
                     "keys to search a range, e.g. controller.v_star = uniform(0.02, 0.1)");
}

namespace {

/// falsify as a strategy (strategy.hpp): the exploration, then CMA-ES with
/// IPOP restarts (cmaes), or uniform batches (random). Evaluation k is run k.
class FalsifyStrategy final : public Strategy {
 public:
  FalsifyStrategy(const Study& study, const FalsifyOptions& o, const RunOptions& run)
      : study_(study), o_(checked(study, o, run)), method_(falsify_method(o.method)), track_(o_) {
    n_ = static_cast<int>(study.dimensions());
    seed_ = stream_seed(study.seed, 0, 11);
    // CMA-ES starts after an exploration of a tenth of the budget (at least
    // two populations), from its best point: the corners of the box first
    // (as Breach's falsification seeds its search), then uniform points. A
    // plateau of the objective gives a search started blind no direction to
    // follow, and envelope_ratio is flat (about 0.97, set at the first
    // output point) over most of a space, with its worst in a corner
    // (highest speed, least fillet). Corners sit at quantiles 0.0005 and
    // 0.9995, so a normal() key's corner is 3.3 sigma out, not at the clamp.
    const int lambda0 = 4 + static_cast<int>(std::floor(3.0 * std::log(n_)));
    n_init_ = method_ == FalsifyMethod::kCmaes
                  ? std::min(o_.budget, std::max<long>(2 * lambda0, o_.budget / 10))
                  : 0;
    n_corners_ = std::min<long>(n_ < 62 ? (1L << n_) : n_init_, n_init_ / 2);
  }

  std::string identity() const override { return falsify_strategy(o_); }
  std::vector<std::string> columns() const override { return {"restart", "generation"}; }
  long planned() const override { return o_.budget; }

  long ask() override {
    if (used_ >= o_.budget) return 0;
    // This batch's points are made as the engine asks for them: the
    // exploration of a large budget is never held whole (a budget of 1e8
    // explores 1e7 points: 20 GB of points and rows before the first
    // simulation, issue 21 point 2). A point is a pure function of its
    // evaluation index (or of the generation CMA-ES asked), so making it
    // twice gives it bit for bit.
    long m = 0;
    exploring_ = method_ == FalsifyMethod::kRandom || used_ < n_init_;
    pts_.clear();
    if (exploring_) {
      generation_ = static_cast<double>(batch_no_);
      restart_ = -1;  // the uniform phase
      m = method_ == FalsifyMethod::kRandom ? kRandomBatch : n_init_ - used_;
    } else {
      if (!es_) {
        Cmaes::Options co;
        co.sigma0 = 0.2;
        co.mean0 = best_u_;
        es_ = std::make_unique<Cmaes>(n_, seed_, co);
      }
      restart_ = es_->restarts();
      generation_ = static_cast<double>(es_->generation());
      pts_ = es_->ask();
      m = static_cast<long>(pts_.size());
    }
    first_ = used_;
    take_ = std::min<long>(m, o_.budget - used_);
    keys_.clear();
    return take_;
  }

  bool propose(long k, Proposal& p) const override {
    p.index = first_ + k;
    p.u = point(k);
    p.columns = {restart_, generation_};
    return true;
  }

  void tell(const RowBlock& rows) override {
    for (long j = 0; j < rows.count; ++j) {
      const unsigned char* row = rows.row(j);
      track_.add(rows.schema, row);
      const double v = rows.schema.number(row, track_.f_obj);
      const double key =
          search_key(o_, v, !o_.require_lemma1 || lemma1_requirements_held(rows.schema, row));
      if (es_) keys_.push_back(key);
      if (key < best_key_ || best_u_.empty()) {
        best_key_ = key;
        best_u_ = point(rows.first + j);
      }
    }
    if (!rows.last) return;
    // A generation cut by the budget is not told (CMA-ES needs all of it).
    if (es_ && take_ == static_cast<long>(pts_.size())) es_->tell(keys_);
    used_ += take_;
    ++batch_no_;
  }

  // The best runs by the objective (the file's rule "objective"), at least
  // three, never two near-duplicates (run/stored_runs.hpp).
  long stored_count() const override { return std::max<long>(3, study_.trajectories); }

  void extra(ResultsWriter& w) const override {
    std::vector<double> flat;
    flat.reserve(5 * track_.table.size());
    for (const SearchRow& r : track_.table)
      flat.insert(flat.end(), {r.evaluation, r.best_index, r.best_value, r.value, r.held});
    w.add_table("search", {"evaluation", "best_index", "best_value", "value", "requirements_held"},
                flat,
                {{"objective", o_.objective},
                 {"direction", o_.minimize ? "min" : "max"},
                 {"require", require_name(o_.require_lemma1)},
                 {"method", o_.method}});
  }

  std::string summary_text(const RunSummary& sum) const override {
    std::ostringstream os;
    os << "  " << sum.written << " evaluations (" << sum.computed << " now, " << sum.already
       << " from before), " << fmt(sum.wall_seconds, "%.1f") << " s wall\n"
       << falsify_line(track_.s);
    return os.str();
  }
  std::string summary_json(const RunSummary& sum, const std::string& out) const override {
    // (A stream, not std::string's operator+: GCC 12 warns falsely on that.)
    std::ostringstream os;
    os << "{" << falsify_json(track_.s) << ", \"out\": " << text::json_str(out)
       << ", \"interrupted\": " << (sum.interrupted ? "true" : "false")
       << ", \"wall_seconds\": " << fmt(sum.wall_seconds, "%.3f") << "}";
    return os.str();
  }

  const FalsifySummary& summary() const { return track_.s; }

 private:
  static const FalsifyOptions& checked(const Study& study, const FalsifyOptions& o,
                                       const RunOptions& run) {
    check_falsify(study, o);
    if (run.shard_n != 1) throw InputError("falsify: --shard is for `run` only");
    return o;
  }

  /// Evaluation k's own uniform point (the random method, and CMA-ES's
  /// space-filling start): the same points whatever the batches.
  std::vector<double> uniform_point(long k) const {
    Stream s(stream_seed(study_.seed, static_cast<std::uint64_t>(k), 12));
    std::vector<double> u(n_);
    for (double& x : u) x = s.uniform();
    return u;
  }
  std::vector<double> explore_point(long k) const {
    if (k >= n_corners_) return uniform_point(k);
    std::vector<double> u(n_);
    if (n_ < 62 && (1L << n_) <= n_init_ / 2) {
      for (int d = 0; d < n_; ++d) u[d] = (k >> d) & 1 ? 0.9995 : 0.0005;  // every corner
    } else {
      Stream s(stream_seed(study_.seed, static_cast<std::uint64_t>(k), 13));  // a random one
      for (int d = 0; d < n_; ++d) u[d] = s.next() >> 63 ? 0.9995 : 0.0005;
    }
    return u;
  }
  /// Position k of the batch under way.
  std::vector<double> point(long k) const {
    if (!exploring_) return pts_[k];
    return method_ == FalsifyMethod::kRandom ? uniform_point(first_ + k)
                                             : explore_point(first_ + k);
  }

  const Study& study_;
  const FalsifyOptions o_;
  const FalsifyMethod method_;
  Tracker track_;
  int n_ = 0;
  std::uint64_t seed_ = 0;
  long n_init_ = 0, n_corners_ = 0;
  std::unique_ptr<Cmaes> es_;
  std::vector<double> best_u_;
  double best_key_ = std::numeric_limits<double>::infinity();
  long used_ = 0, batch_no_ = 0;
  // The batch under way (set by ask, read by propose on the engine's threads).
  bool exploring_ = true;
  std::vector<std::vector<double>> pts_;
  double restart_ = 0, generation_ = 0;
  long first_ = 0, take_ = 0;
  std::vector<double> keys_;
};

std::unique_ptr<Strategy> make_falsify(const Study& study, const std::any& options,
                                       const RunOptions& run) {
  return std::make_unique<FalsifyStrategy>(study, std::any_cast<const FalsifyOptions&>(options),
                                           run);
}

}  // namespace

const StrategyInfo& cmaes_strategy() {
  static const StrategyInfo info{"cmaes", "falsify", ".falsify.h5", &make_falsify};
  return info;
}
const StrategyInfo& random_strategy() {
  static const StrategyInfo info{"random", "falsify", ".falsify.h5", &make_falsify};
  return info;
}

FalsifySummary falsify(const Study& study, const FalsifyOptions& o, const RunOptions& ro,
                       RunSummary* run_summary) {
  FalsifyStrategy s(study, o, ro);
  const RunSummary sum = drive(study, ro, s);
  if (run_summary) *run_summary = sum;
  return s.summary();
}

bool parse_require(const std::string& value, const std::string& option) {
  if (value != "lemma1" && value != "none")
    throw InputError(option + " '" + value + "': expected lemma1 or none");
  return value == "lemma1";
}

FalsifySummary summarize_falsify(const ResultsReader& in) {
  FalsifyOptions o;
  if (!parse_falsify_strategy(in.meta().strategy, o))
    throw InputError("not the results of slipbench falsify (strategy '" + in.meta().strategy +
                     "')");
  const RowSchema& s = in.schema();
  if (s.find(o.objective) < 0)
    throw InputError("the file has no field '" + o.objective + "' (damaged file)");
  Tracker track(o);
  in.for_each_row([&](const unsigned char* row, long) { track.add(s, row); });
  return track.s;
}

}  // namespace slipbench
