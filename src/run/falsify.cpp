#include "slipbench/run/falsify.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>

#include "run/engine.hpp"
#include "run/falsify_internal.hpp"
#include "search/cmaes.hpp"
#include "slipbench/study/rng.hpp"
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

/// Accumulates the summary and /search, evaluation by evaluation.
struct Tracker {
  const FalsifyOptions& o;
  FalsifySummary s;
  std::vector<double> table;  // /search rows
  int f_obj = -1, f_tr = -1;
  explicit Tracker(const FalsifyOptions& opt, const RowSchema& schema) : o(opt) {
    s.objective = o.objective;
    s.minimize = o.minimize;
    s.require_lemma1 = o.require_lemma1;
    s.method = o.method;
    s.budget = o.budget;
    s.threshold = effective_threshold(o);
    f_obj = schema.find(o.objective);
    f_tr = schema.find("transient_ratio");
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
    table.insert(table.end(), {static_cast<double>(k), static_cast<double>(s.best_index),
                               s.best_value, v, held ? 1.0 : 0.0});
  }
};

}  // namespace

bool lemma1_requirements_held(const RowSchema& s, const unsigned char* row) {
  static const int f_a1 = RowSchema::standard().find("assumption1_held");
  static const int f_a4 = RowSchema::standard().find("assumption4_held");
  static const int f_sat = RowSchema::standard().find("sat_fraction");
  return s.ok(row) && s.number(row, f_a1) == 1 && s.number(row, f_a4) == 1 &&
         s.number(row, f_sat) == 0;
}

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

FalsifySummary falsify(const Study& study, const FalsifyOptions& o, const RunOptions& ro,
                       RunSummary* run_summary) {
  check_falsify(study, o);
  const FalsifyMethod method = falsify_method(o.method);
  if (ro.shard_n != 1) throw InputError("falsify: --shard is for `run` only");
  Engine engine(study, ro, falsify_strategy(o), {"restart", "generation"}, o.budget);
  if (engine.complete_already()) {
    const RunSummary sum = engine.finish(true);
    if (run_summary) *run_summary = sum;
    return summarize_falsify(ResultsReader(ro.out));
  }
  const int n = static_cast<int>(study.dimensions());
  const std::uint64_t seed = stream_seed(study.seed, 0, 11);
  Tracker track(o, engine.schema());
  // Evaluation k's own uniform point (the random method, and CMA-ES's
  // space-filling start): the same points whatever the batches.
  auto uniform_point = [&](long k) {
    Stream s(stream_seed(study.seed, static_cast<std::uint64_t>(k), 12));
    std::vector<double> u(n);
    for (double& x : u) x = s.uniform();
    return u;
  };
  // CMA-ES starts after an exploration of a tenth of the budget (at least
  // two populations), from its best point: the corners of the box first (as
  // Breach's falsification seeds its search), then uniform points. A plateau
  // of the objective gives a search started blind no direction to follow,
  // and envelope_ratio is flat (about 0.97, set at the first output point)
  // over most of a space, with its worst in a corner (highest speed, least
  // fillet). Corners sit at quantiles 0.0005 and 0.9995, so a normal()
  // key's corner is 3.3 sigma out, not at the clamp.
  const int lambda0 = 4 + static_cast<int>(std::floor(3.0 * std::log(n)));
  const long n_init = method == FalsifyMethod::kCmaes
                          ? std::min(o.budget, std::max<long>(2 * lambda0, o.budget / 10))
                          : 0;
  const long n_corners = std::min<long>(n < 62 ? (1L << n) : n_init, n_init / 2);
  auto explore_point = [&](long k) {
    if (k >= n_corners) return uniform_point(k);
    std::vector<double> u(n);
    if (n < 62 && (1L << n) <= n_init / 2) {
      for (int d = 0; d < n; ++d) u[d] = (k >> d) & 1 ? 0.9995 : 0.0005;  // every corner
    } else {
      Stream s(stream_seed(study.seed, static_cast<std::uint64_t>(k), 13));  // a random one
      for (int d = 0; d < n; ++d) u[d] = s.next() >> 63 ? 0.9995 : 0.0005;
    }
    return u;
  };
  std::unique_ptr<Cmaes> es;
  std::vector<double> best_u;
  double best_key = std::numeric_limits<double>::infinity();
  long used = 0, batch_no = 0;
  bool stopped = false;
  while (used < o.budget) {
    // This batch's points, made as the engine asks for them: the
    // exploration of a large budget is never held whole (a budget of 1e8
    // explores 1e7 points: 20 GB of points and rows before the first
    // simulation, issue 21 point 2). A point is a pure function of its
    // evaluation index (or of the generation CMA-ES asked), so making it
    // twice gives it bit for bit.
    std::vector<std::vector<double>> pts;
    double restart = 0, generation = 0;
    long m = 0;
    const bool exploring = method == FalsifyMethod::kRandom || used < n_init;
    if (exploring) {
      generation = static_cast<double>(batch_no);
      restart = -1;  // the uniform phase
      m = method == FalsifyMethod::kRandom ? kRandomBatch : n_init - used;
    } else {
      if (!es) {
        Cmaes::Options co;
        co.sigma0 = 0.2;
        co.mean0 = best_u;
        es = std::make_unique<Cmaes>(n, seed, co);
      }
      restart = es->restarts();
      generation = static_cast<double>(es->generation());
      pts = es->ask();
      m = static_cast<long>(pts.size());
    }
    const long first = used;
    auto point = [&](long k) {
      if (!exploring) return pts[k];
      return method == FalsifyMethod::kRandom ? uniform_point(first + k) : explore_point(first + k);
    };
    const long take = std::min<long>(m, o.budget - used);
    std::vector<double> keys;
    if (es) keys.reserve(static_cast<std::size_t>(take));
    const bool whole = engine.evaluate_blocks(
        take,
        [&](long k, Proposal& p) {
          p.index = first + k;
          p.u = point(k);
          p.columns = {restart, generation};
          return true;
        },
        [&](long k, const unsigned char* row) {
          track.add(engine.schema(), row);
          const double v = engine.schema().number(row, track.f_obj);
          const double key =
              search_key(o, v, !o.require_lemma1 || lemma1_requirements_held(engine.schema(), row));
          if (es) keys.push_back(key);
          if (key < best_key || best_u.empty()) {
            best_key = key;
            best_u = point(k);
          }
        });
    if (!whole) {
      stopped = true;
      break;
    }
    if (es && take == static_cast<long>(pts.size())) es->tell(keys);
    used += take;
    ++batch_no;
  }
  // The best runs' trajectories (at least three), in value order.
  std::vector<std::pair<double, long>> ranked;
  for (std::size_t r = 0; r < track.table.size(); r += 5)
    if (track.table[r + 4] == 1 && !std::isnan(track.table[r + 3]))
      ranked.push_back({o.minimize ? track.table[r + 3] : -track.table[r + 3],
                        static_cast<long>(track.table[r])});
  std::sort(ranked.begin(), ranked.end());
  std::vector<long> keep;
  const std::size_t want = static_cast<std::size_t>(std::max<long>(3, study.trajectories));
  for (std::size_t j = 0; j < ranked.size() && j < want; ++j) keep.push_back(ranked[j].second);
  const FalsifySummary sum = track.s;
  const RunSummary rs_sum = engine.finish(
      !stopped,
      [&](ResultsWriter& w) {
        w.add_table("search",
                    {"evaluation", "best_index", "best_value", "value", "requirements_held"},
                    track.table,
                    {{"objective", o.objective},
                     {"direction", o.minimize ? "min" : "max"},
                     {"require", o.require_lemma1 ? "lemma1" : "none"},
                     {"method", o.method}});
      },
      &keep);
  if (run_summary) *run_summary = rs_sum;
  return sum;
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
  Tracker track(o, s);
  in.for_each_row([&](const unsigned char* row, long) { track.add(s, row); });
  return track.s;
}

}  // namespace slipbench
