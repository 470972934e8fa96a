#include "slipbench/run/estimate.hpp"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <sstream>

#include "run/engine.hpp"
#include "run/falsify_internal.hpp"
#include "search/subset.hpp"
#include "slipbench/report/report.hpp"
#include "slipbench/run/falsify.hpp"
#include "slipbench/study/rng.hpp"
#include "util/text.hpp"

namespace slipbench {

namespace {

constexpr long kMaxStrata = 256;
constexpr int kMaxLevels = 40;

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

std::string fmt17(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

}  // namespace

void check_estimate(const Study& study, EstimateOptions& o) {
  // --event 'METRIC > X' (>=, <, <= too).
  const std::string e = o.event;
  std::size_t at = std::string::npos, len = 1;
  for (const char* op : {">=", "<=", ">", "<"}) {
    const auto p = e.find(op);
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
  o.metric = trim(e.substr(0, at));
  const std::string num = trim(e.substr(at + len));
  if (!parse_finite_number(num, o.threshold))
    throw InputError("--event '" + e + "': the threshold '" + num + "' is not a finite number");
  const RowSchema& s = RowSchema::standard();
  const int f = s.find(o.metric);
  if (f < 0 || s.fields()[f].kind == RowField::Kind::kStr || o.metric == "index")
    throw InputError("--event '" + e + "': '" + o.metric +
                     "' is not a numeric /runs metric (e.g. envelope_ratio, bound_ratio, "
                     "d_ult, u_max)");
  if (o.method != "subset" && o.method != "crude")
    throw InputError("--method '" + o.method + "': expected subset or crude");
  if (!(o.p0 > 0 && o.p0 <= 0.5))
    throw InputError("--p0 " + fmt6(o.p0) + ": expected a number in (0, 0.5]");
  if (o.per_level < 10 || o.per_level > 10000000)
    throw InputError("--per-level " + std::to_string(o.per_level) +
                     ": expected an integer in [10, 1e7]");
  if (o.method == "subset" && o.per_level * o.p0 < 2)
    throw InputError("--per-level " + std::to_string(o.per_level) + " with --p0 " + fmt6(o.p0) +
                     ": N·p0 must be at least 2 (chains to grow)");
  if (study.sampler == "grid")
    throw InputError(study.file.source +
                     ": estimate integrates over the study's distributions; grid(...) keys "
                     "need sampler = grid, use choice(...) instead");
  if (study.dimensions() == 0)
    throw InputError(study.file.source +
                     ": no key has a distribution: there is no probability to estimate");
  long strata = 1;
  for (const ChoiceDim& c : choice_dims(study)) {
    strata *= static_cast<long>(c.options);
    if (o.method == "subset" && strata > kMaxStrata)
      throw InputError(study.file.source +
                       ": the choice(...) keys make more than 256 strata for subset simulation; "
                       "fix some of them (or use --method crude)");
  }
}

std::string estimate_strategy(const EstimateOptions& o) {
  std::ostringstream os;
  os << "estimate method=" << o.method << " metric=" << o.metric
     << " op=" << (o.greater ? ">" : "<") << " threshold=" << fmt17(o.threshold)
     << " require=" << (o.require_lemma1 ? "lemma1" : "none") << " p0=" << fmt17(o.p0)
     << " per_level=" << o.per_level;
  return os.str();
}

EstimateResult estimate(const Study& study, EstimateOptions o, const RunOptions& ro,
                        RunSummary* run_summary) {
  check_estimate(study, o);
  if (ro.shard_n != 1) throw InputError("estimate: --shard is for `run` only");
  const std::vector<ChoiceDim> choices = choice_dims(study);
  long n_strata = 1;
  if (o.method == "subset")
    for (const ChoiceDim& c : choices) n_strata *= static_cast<long>(c.options);
  const long planned =
      o.method == "crude" ? o.per_level : n_strata * o.per_level * static_cast<long>(kMaxLevels);
  Engine engine(study, ro, estimate_strategy(o), {"stratum", "level", "chain", "weight"}, planned);
  const RowSchema& schema = engine.schema();
  const std::size_t rs = schema.row_size();
  const int f_metric = schema.find(o.metric);

  // A finished file is re-read: the same algorithm replays on its rows.
  std::map<long, std::vector<unsigned char>> stored;
  if (engine.complete_already()) {
    const ResultsReader r(ro.out);
    std::vector<unsigned char> buf;
    for (long first = 0; first < r.rows(); first += 4096) {
      const long n = std::min<long>(4096, r.rows() - first);
      r.read(first, n, buf);
      for (long j = 0; j < n; ++j)
        stored[r.schema().index(buf.data() + j * rs)].assign(buf.begin() + j * rs,
                                                             buf.begin() + (j + 1) * rs);
    }
  }
  auto evaluate = [&](long n, const std::function<bool(long, Proposal&)>& propose,
                      std::vector<unsigned char>& rows) {
    if (!engine.complete_already()) return engine.evaluate(n, propose, &rows);
    rows.assign(static_cast<std::size_t>(n) * rs, 0);
    Proposal p;
    for (long k = 0; k < n; ++k) {
      propose(k, p);
      const auto it = stored.find(p.index);
      if (it == stored.end())
        throw InputError(ro.out + ": run " + std::to_string(p.index) +
                         " of the estimation is missing (damaged file)");
      std::memcpy(rows.data() + static_cast<std::size_t>(k) * rs, it->second.data(), rs);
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
  std::vector<unsigned char> rows;
  if (o.method == "crude") {
    long hits = 0;
    while (used < o.per_level && !stopped) {
      const long n = std::min<long>(4096, o.per_level - used);
      stopped = !evaluate(
          n,
          [&](long k, Proposal& p) {
            p.index = used + k;
            Stream s(stream_seed(study.seed, static_cast<std::uint64_t>(p.index), 16));
            p.u.assign(dim, 0);
            for (double& x : p.u) x = s.uniform();
            p.columns = {0, 0, -1, 1.0 / static_cast<double>(o.per_level)};
            return true;
          },
          rows);
      for (long k = 0; k < n && !stopped; ++k) hits += g_of(rows.data() + k * rs) > b;
      used += n;
    }
    const long n = o.per_level;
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
    for (long s = 0; s < n_strata && !stopped; ++s) {
      // The stratum's options, the last choice key varying fastest.
      std::vector<std::size_t> opt(choices.size());
      EstimateStratum st;
      {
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
      }
      SubsetSimulation::Options so;
      so.p0 = o.p0;
      so.n = o.per_level;
      so.threshold = b;
      so.max_levels = kMaxLevels;
      SubsetSimulation ss(dim, stream_seed(study.seed, static_cast<std::uint64_t>(s), 15), so);
      while (!ss.done()) {
        const auto pts = ss.ask();
        if (ss.done()) break;
        const double level = ss.level();
        const std::vector<long> chains = ss.asked_chains();
        // The probability a point of this level stands for.
        double weight = st.weight / static_cast<double>(o.per_level);
        for (const auto& l : ss.result().levels) weight *= l.p;
        const long n = static_cast<long>(pts.size());
        if (!evaluate(
                n,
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
                rows)) {
          stopped = true;
          break;
        }
        std::vector<double> g(n);
        for (long k = 0; k < n; ++k) g[k] = g_of(rows.data() + k * rs);
        ss.tell(g);
        used += n;
      }
      if (stopped) break;
      const SubsetSimulation::Result r = ss.result();
      st.reached = r.reached;
      st.p = r.p;
      st.cov = r.cov;
      st.upper = r.upper;
      st.simulations = r.simulations;
      st.levels = static_cast<int>(r.levels.size());
      st.stalled = r.stalled;
      st.max_value = o.greater ? r.max_g : -r.max_g;
      for (std::size_t j = 0; j < r.levels.size(); ++j) {
        const auto& l = r.levels[j];
        levels_table.insert(levels_table.end(), {static_cast<double>(s), static_cast<double>(j),
                                                 o.greater ? l.threshold : -l.threshold, l.p,
                                                 static_cast<double>(l.above), l.gamma, l.cov});
      }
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
      res.upper += st.weight * (o.method == "crude" ? st.upper : st.p * (1 + 2 * st.cov));
    } else {
      res.reached = false;
      res.upper += st.weight * st.upper;
    }
  }
  res.cov = res.p > 0 ? std::sqrt(var) / res.p : 0;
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
