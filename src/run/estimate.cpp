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
#include "search/subset.hpp"
#include "slipbench/run/falsify.hpp"
#include "slipbench/stats/statistics.hpp"
#include "slipbench/study/rng.hpp"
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

EstimateResult estimate(const Study& study, EstimateOptions o, const RunOptions& ro,
                        RunSummary* run_summary) {
  check_estimate(study, o);
  const EstimateMethod method = estimate_method(o.method);
  if (ro.shard_n != 1) throw InputError("estimate: --shard is for `run` only");
  const std::vector<ChoiceDim> choices = choice_dims(study);
  long n_strata = 1;
  if (method == EstimateMethod::kSubset)
    for (const ChoiceDim& c : choices) n_strata *= static_cast<long>(c.options);
  // Crude Monte Carlo's points: per_level, or fewer within the budget.
  const long n_crude = o.budget > 0 ? std::min(o.per_level, o.budget) : o.per_level;
  const long planned = method == EstimateMethod::kCrude
                           ? n_crude
                           : n_strata * o.per_level * static_cast<long>(kMaxLevels);
  Engine engine(study, ro, estimate_strategy(o), {"stratum", "level", "chain", "weight"}, planned);
  const RowSchema& schema = engine.schema();
  const std::size_t rs = schema.row_size();
  const int f_metric = schema.find(o.metric);

  // A finished file is re-read: the same algorithm replays on its rows,
  // read block by block (indices are given out in order, 0, 1, 2, ..., so
  // run i is row i of /runs).
  std::unique_ptr<ResultsReader> stored;
  if (engine.complete_already()) stored = std::make_unique<ResultsReader>(ro.out);
  // Evaluates positions 0..n-1 (in blocks: memory is one block of rows) and
  // hands each row to take(k, row) in order; false if stopped.
  auto evaluate = [&](long n, const std::function<bool(long, Proposal&)>& propose,
                      const std::function<void(long, const unsigned char*)>& take) {
    if (!stored) return engine.evaluate_blocks(n, propose, take);
    std::vector<unsigned char> buf;
    Proposal p;
    for (long first = 0; first < n; first += Engine::kBlockPositions) {
      const long m = std::min(Engine::kBlockPositions, n - first);
      propose(first, p);
      const long i0 = p.index;
      if (i0 < 0 || i0 + m > stored->rows())
        throw InputError(ro.out + ": run " + std::to_string(i0 + m - 1) +
                         " of the estimation is missing (damaged file)");
      stored->read(i0, m, buf);
      for (long k = 0; k < m; ++k) {
        const unsigned char* row = buf.data() + static_cast<std::size_t>(k) * rs;
        if (schema.index(row) != i0 + k)
          throw InputError(ro.out + ": run " + std::to_string(i0 + k) +
                           " of the estimation is missing (damaged file)");
        take(first + k, row);
      }
    }
    return true;
  };
  auto g_of = [&](const unsigned char* row) {
    const double v = schema.number(row, f_metric);
    if (std::isnan(v) || (o.require_lemma1 && !lemma1_requirements_held(schema, row)))
      return -std::numeric_limits<double>::infinity();
    return o.greater ? v : -v;
  };
  const double b = o.greater ? o.threshold : -o.threshold;
  const int dim = static_cast<int>(study.dimensions());

  EstimateResult res;
  res.options = o;
  std::vector<double> levels_table;  // /levels rows
  long used = 0;
  bool stopped = false;
  if (method == EstimateMethod::kCrude) {
    long hits = 0;
    engine.set_status("crude Monte Carlo, " + std::to_string(n_crude) + " points");
    stopped = !evaluate(
        n_crude,
        [&](long k, Proposal& p) {
          p.index = k;
          Stream s(stream_seed(study.seed, static_cast<std::uint64_t>(p.index), 16));
          p.u.assign(dim, 0);
          for (double& x : p.u) x = s.uniform();
          p.columns = {0, 0, -1, 1.0 / static_cast<double>(n_crude)};
          return true;
        },
        [&](long, const unsigned char* row) {
          hits += g_of(row) > b;
          ++used;
        });
    res.budget_exhausted = o.budget > 0 && o.budget < o.per_level;
    const long n = n_crude;
    const ClopperPearson ci = clopper_pearson(hits, n);
    res.simulations = used;
    res.ci_lo = ci.lo;
    res.ci_hi = ci.hi;
    EstimateStratum st;
    st.label = "all";
    st.simulations = used;
    st.reached = hits > 0;
    st.p = static_cast<double>(hits) / static_cast<double>(n);
    st.cov = hits > 0 ? std::sqrt((1 - st.p) / (static_cast<double>(n) * st.p)) : 0;
    st.upper = hits > 0 ? ci.hi : 1 - std::pow(0.05, 1.0 / static_cast<double>(n));
    res.strata.push_back(st);
    levels_table.insert(levels_table.end(), {0, 0, b, st.p, static_cast<double>(hits), 0, st.cov});
  } else {
    // Stratum s: its options (the last choice key varying fastest), label
    // and probability.
    auto stratum = [&](long s, std::vector<std::size_t>& opt) {
      opt.assign(choices.size(), 0);
      EstimateStratum st;
      long r = s;
      for (std::size_t c = choices.size(); c-- > 0;) {
        opt[c] = static_cast<std::size_t>(r % static_cast<long>(choices[c].options));
        r /= static_cast<long>(choices[c].options);
      }
      st.weight = 1;
      for (std::size_t c = 0; c < choices.size(); ++c) {
        st.weight /= static_cast<double>(choices[c].options);
        st.label += (c ? ", " : "") + choices[c].key + "=" + choices[c].labels[opt[c]];
      }
      if (st.label.empty()) st.label = "all";
      return st;
    };
    for (long s = 0; s < n_strata && !stopped; ++s) {
      std::vector<std::size_t> opt;
      EstimateStratum st = stratum(s, opt);
      SubsetSimulation::Options so;
      so.p0 = o.p0;
      so.n = o.per_level;
      so.threshold = b;
      so.max_levels = kMaxLevels;
      SubsetSimulation ss(dim, stream_seed(study.seed, static_cast<std::uint64_t>(s), 15), so);
      bool cut = false;  // the budget ran out inside this stratum
      while (!ss.done()) {
        if (o.budget > 0 && used >= o.budget) {
          cut = true;
          break;
        }
        const auto& pts = ss.ask();
        if (ss.done()) break;
        const double level = ss.level();
        const std::vector<long> chains = ss.asked_chains();
        // The probability a point of this level stands for.
        double weight = st.weight / static_cast<double>(o.per_level);
        for (const auto& l : ss.result().levels) weight *= l.p;
        const long n = static_cast<long>(pts.size());
        // Within the budget: its last simulations are made and recorded, the
        // level is left unfinished.
        const long take = o.budget > 0 ? std::min(n, o.budget - used) : n;
        engine.set_status((n_strata > 1 ? "stratum " + std::to_string(s + 1) + "/" +
                                              std::to_string(n_strata) + ", "
                                        : std::string()) +
                          "level " + std::to_string(ss.level()));
        std::vector<double> g(static_cast<std::size_t>(take));
        if (!evaluate(
                take,
                [&](long k, Proposal& p) {
                  p.index = used + k;
                  p.u.resize(dim);
                  for (int d = 0; d < dim; ++d) p.u[d] = phi(pts[k][d]);
                  // A choice key draws inside its stratum's option.
                  for (std::size_t c = 0; c < choices.size(); ++c) {
                    const double nopt = static_cast<double>(choices[c].options);
                    double u = (static_cast<double>(opt[c]) + p.u[choices[c].dim]) / nopt;
                    while (u > 0 && static_cast<std::size_t>(std::floor(u * nopt)) > opt[c])
                      u = std::nextafter(u, 0.0);
                    p.u[choices[c].dim] = u;
                  }
                  p.columns = {static_cast<double>(s), level, static_cast<double>(chains[k]),
                               weight};
                  return true;
                },
                [&](long k, const unsigned char* row) { g[k] = g_of(row); })) {
          stopped = true;
          break;
        }
        used += take;
        if (take < n) {
          cut = true;
          break;
        }
        ss.tell(g);
      }
      if (stopped) break;
      const SubsetSimulation::Result r = ss.result();
      st.simulations = r.simulations;
      st.levels = static_cast<int>(r.levels.size());
      st.max_value = o.greater ? r.max_g : -r.max_g;
      if (cut) {
        // Not an estimate: the bound of the levels finished (1 before the first).
        st.finished = false;
        st.upper = ss.upper_bound();
        res.budget_exhausted = true;
      } else {
        st.reached = r.reached;
        st.p = r.p;
        st.cov = r.cov;
        st.upper = r.upper;
        st.stalled = r.stalled;
        // Ended at level 0 with the event reached: at least N·p0 of N
        // independent points are in it, so this is crude Monte Carlo.
        if (r.reached && r.levels.size() == 1) {
          st.not_rare = true;
          const ClopperPearson ci = clopper_pearson(r.levels[0].above, o.per_level);
          st.ci_lo = ci.lo;
          st.ci_hi = ci.hi;
          st.upper = ci.hi;
        }
      }
      for (std::size_t j = 0; j < r.levels.size(); ++j) {
        const auto& l = r.levels[j];
        levels_table.insert(levels_table.end(), {static_cast<double>(s), static_cast<double>(j),
                                                 o.greater ? l.threshold : -l.threshold, l.p,
                                                 static_cast<double>(l.above), l.gamma, l.cov});
      }
      res.strata.push_back(st);
      if (cut) break;
    }
    // Strata the budget left unstarted: nothing known of them.
    for (long s = static_cast<long>(res.strata.size()); res.budget_exhausted && s < n_strata; ++s) {
      std::vector<std::size_t> opt;
      EstimateStratum st = stratum(s, opt);
      st.finished = false;
      st.upper = 1;
      res.strata.push_back(st);
    }
    res.simulations = used;
  }
  // Strata combined: Σ w p, Var = Σ w² (p cov)²; a stratum without the
  // event adds its bound to the upper bound only.
  double var = 0;
  res.reached = !res.strata.empty();
  for (const EstimateStratum& st : res.strata) {
    if (st.reached) {
      res.p += st.weight * st.p;
      var += std::pow(st.weight * st.p * st.cov, 2);
      res.upper += st.weight * (method == EstimateMethod::kCrude ? st.upper
                                : st.not_rare                    ? st.ci_hi
                                                                 : st.p * (1 + 2 * st.cov));
    } else {
      res.reached = false;
      res.upper += st.weight * st.upper;
    }
  }
  res.cov = res.p > 0 ? std::sqrt(var) / res.p : 0;
  res.not_rare = !res.strata.empty() && method == EstimateMethod::kSubset;
  for (const EstimateStratum& st : res.strata) res.not_rare = res.not_rare && st.not_rare;
  if (res.not_rare && res.strata.size() == 1) {
    res.ci_lo = res.strata[0].ci_lo;
    res.ci_hi = res.strata[0].ci_hi;
  }
  const bool complete = !stopped;
  const RunSummary sum = engine.finish(complete, [&](ResultsWriter& w) {
    w.add_table("levels", {"stratum", "level", "threshold", "p", "above", "gamma", "cov"},
                levels_table,
                {{"event", o.event},
                 {"method", o.method},
                 {"require", o.require_lemma1 ? "lemma1" : "none"}});
  });
  if (run_summary) *run_summary = sum;
  return res;
}

}  // namespace slipbench
