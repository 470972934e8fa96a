// Distributions over study keys, the four samplers and the map run index →
// Scenario (sampling.hpp). Every random number comes from rng.hpp's Stream
// or from Boost.Random's Sobol engine, whose outputs are fully specified, so
// run i is the same on every machine and standard library.
#include "slipbench/study/sampling.hpp"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <boost/random/sobol.hpp>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "slipbench/util/rng.hpp"
#include "study/sampling_internal.hpp"
#include "util/text.hpp"

namespace slipbench {

namespace {

using Kind = Distribution::Kind;
using sampling_detail::fail;
using sampling_detail::is_random;

// u is clamped into this range before a normal quantile so that the result
// stays finite (the quantile of 0 or 1 is infinite).
constexpr double kUMin = 1e-300;
constexpr double kUMax = 1.0 - 1e-16;  // 1 - 2^-53, the largest double below 1

const char* kAllowedDistributions =
    "uniform(a, b), loguniform(a, b), normal(mu, sigma), truncnormal(mu, sigma, a, b), "
    "choice(x, y, ...), grid(x, y, ...)";

using text::trim;
const auto& prefix = text::where_prefix;

bool parse_finite(const std::string& text, double& out) {
  return parse_finite_number(text, out);
}

// Splits at the commas outside parentheses (choice options may be distributions).
std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  int depth = 0;
  for (char c : s) {
    if (c == '(') ++depth;
    if (c == ')') --depth;
    if (c == ',' && depth == 0) {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(trim(cur));
  return out;
}

bool balanced(const std::string& s) {
  int depth = 0;
  for (char c : s) {
    depth += c == '(' ? 1 : c == ')' ? -1 : 0;
    if (depth < 0) return false;
  }
  return depth == 0;
}

const boost::math::normal_distribution<double>& standard_normal() {
  static const boost::math::normal_distribution<double> n01(0.0, 1.0);
  return n01;
}

// Standardized truncation bounds, reflected (z -> -z) when the interval lies
// mostly above the mean so that its CDF values are computed in the lower tail,
// where they keep full relative precision.
struct TruncFrame {
  double za, zb;  // standardized bounds in the (possibly reflected) frame, za < zb
  double pa, pb;  // Φ(za), Φ(zb)
  bool flip;
};

TruncFrame trunc_frame(double mu, double sigma, double a, double b) {
  TruncFrame f{};
  f.za = (a - mu) / sigma;
  f.zb = (b - mu) / sigma;
  f.flip = f.za + f.zb > 0;
  if (f.flip) {
    const double za = -f.zb, zb = -f.za;
    f.za = za;
    f.zb = zb;
  }
  f.pa = boost::math::cdf(standard_normal(), f.za);
  f.pb = boost::math::cdf(standard_normal(), f.zb);
  return f;
}

double trunc_normal_quantile(double mu, double sigma, double a, double b, double u) {
  const TruncFrame f = trunc_frame(mu, sigma, a, b);
  const double uu = f.flip ? 1.0 - u : u;
  const double p = std::clamp(f.pa + uu * (f.pb - f.pa), kUMin, kUMax);
  const double z = std::clamp(boost::math::quantile(standard_normal(), p), f.za, f.zb);
  return std::clamp(mu + sigma * (f.flip ? -z : z), a, b);
}

// Recognizes `name(inner)`, whitespace tolerant. Returns false for a fixed value.
bool split_call(const std::string& t, std::string& name, std::string& inner, bool& closed) {
  const auto p = t.find('(');
  if (p == std::string::npos) return false;
  name = trim(t.substr(0, p));
  if (name.empty()) return false;
  for (char c : name)
    if (!std::isalpha(static_cast<unsigned char>(c))) return false;
  closed = t.back() == ')';
  inner = closed ? t.substr(p + 1, t.size() - p - 2) : "";
  return true;
}

struct Spec {
  const char* name;
  Kind kind;
  int arity;  // -1: a list of options
  const char* signature;
};
constexpr Spec kSpecs[] = {
    {"uniform", Kind::kUniform, 2, "uniform(a, b)"},
    {"loguniform", Kind::kLogUniform, 2, "loguniform(a, b)"},
    {"normal", Kind::kNormal, 2, "normal(mu, sigma)"},
    {"truncnormal", Kind::kTruncNormal, 4, "truncnormal(mu, sigma, a, b)"},
    {"choice", Kind::kChoice, -1, "choice(x, y, ...)"},
    {"grid", Kind::kGrid, -1, "grid(x, y, ...)"},
};
const Spec* find_spec(const std::string& name) {
  for (const Spec& s : kSpecs)
    if (name == s.name) return &s;
  return nullptr;
}

// The parameters of a continuous distribution (key-independent checks).
// Returns "" on success, else what is wrong.
std::string parse_continuous(const Spec& spec, const std::vector<std::string>& parts,
                             Distribution& dist) {
  dist.kind = spec.kind;
  dist.params.clear();
  dist.options.clear();
  if (static_cast<int>(parts.size()) != spec.arity)
    return std::string(spec.signature) + " takes " + std::to_string(spec.arity) +
           " parameters, got " + std::to_string(parts.size());
  for (std::size_t j = 0; j < parts.size(); ++j) {
    double v = 0;
    if (!parse_finite(parts[j], v))
      return "parameter " + std::to_string(j + 1) + " of " + spec.signature + " ('" + parts[j] +
             "') is not a finite number";
    dist.params.push_back(v);
  }
  const auto& p = dist.params;
  switch (dist.kind) {
    case Kind::kUniform:
      if (!(p[0] < p[1])) return "uniform(a, b) needs a < b";
      if (!std::isfinite(p[1] - p[0])) return "uniform(a, b) needs a finite b - a";
      break;
    case Kind::kLogUniform:
      if (!(p[0] > 0)) return "loguniform(a, b) needs a > 0";
      if (!(p[0] < p[1])) return "loguniform(a, b) needs a < b";
      break;
    case Kind::kNormal:
      if (!(p[1] > 0)) return "normal(mu, sigma) needs sigma > 0";
      break;
    case Kind::kTruncNormal: {
      if (!(p[1] > 0)) return "truncnormal(mu, sigma, a, b) needs sigma > 0";
      if (!(p[2] < p[3])) return "truncnormal(mu, sigma, a, b) needs a < b";
      const TruncFrame f = trunc_frame(p[0], p[1], p[2], p[3]);
      if (!(f.pb - f.pa > 0))
        return "truncnormal(mu, sigma, a, b): the interval [a, b] lies too far in the tail to "
               "carry any probability (numerically); move it within ~37 sigma of mu";
      break;
    }
    default:
      break;
  }
  return "";
}

// True if a choice option is itself a distribution (a mixture component);
// then `out` is it, or `error` says what is wrong with it.
bool nested_distribution(const std::string& opt, Distribution& out, std::string& error) {
  std::string name, inner;
  bool closed = false;
  if (!split_call(opt, name, inner, closed)) return false;
  const Spec* spec = find_spec(name);
  if (!spec)
    error = "unknown distribution '" + name + "': allowed are " + kAllowedDistributions;
  else if (spec->arity < 0)
    error = std::string(spec->name) +
            "(...) cannot be nested; inside choice(...) use numbers, words, uniform, loguniform, "
            "normal or truncnormal";
  else if (!closed || !balanced(inner))
    error = "unbalanced parentheses";
  else
    error = parse_continuous(
        *spec, trim(inner).empty() ? std::vector<std::string>{} : split_commas(inner), out);
  return true;
}

// Quantiles of the Sobol point of run i, one per random key. Run i is point i
// of the Sobol sequence in its usual indexing, whose point 0 is the origin.
// Boost.Random's engine omits the origin: its k-th output vector (k = 0, 1,
// ...; reached directly by seed(k)) is point k + 1. Keeping the origin makes
// the first 2^m runs a (t, m, s)-net: one point per interval
// [j/2^m, (j+1)/2^m) of every coordinate. Each coordinate is then XORed with
// the study's digital shift (a bijection of those intervals, so the net
// property is kept), which moves point 0 off the origin, where a normal()
// key would take its -37 sigma quantile, and makes the design depend on the
// seed (randomized QMC).
void sobol_point(long i, const std::vector<std::uint64_t>& shift, std::vector<double>& u) {
  const std::size_t dim = shift.size();
  u.assign(dim, 0.0);
  if (dim == 0) return;
  using Word = boost::random::sobol::result_type;
  static_assert(std::numeric_limits<Word>::digits == 64);
  std::vector<Word> bits(dim, 0);  // point 0: the origin
  if (i > 0) {
    boost::random::sobol engine(dim);
    engine.seed(static_cast<Word>(i - 1));
    for (std::size_t d = 0; d < dim; ++d) bits[d] = engine();
  }
  for (std::size_t d = 0; d < dim; ++d)
    u[d] = static_cast<double>((bits[d] ^ shift[d]) >> 11) * 0x1.0p-53;  // top 53 bits, < 1
}

}  // namespace

std::string Distribution::at(double u) const {
  if (!(u >= 0)) u = 0;  // also NaN
  if (!(u < 1)) u = kUMax;
  switch (kind) {
    case Kind::kFixed:
      return options.empty() ? std::string() : options.front();
    case Kind::kUniform: {
      const double a = params[0], b = params[1];
      return text::exact(std::clamp(a + (b - a) * u, a, b));
    }
    case Kind::kLogUniform: {
      const double a = params[0], b = params[1];
      const double la = std::log(a), lb = std::log(b);
      return text::exact(std::clamp(std::exp(la + u * (lb - la)), a, b));
    }
    case Kind::kNormal: {
      const boost::math::normal_distribution<double> n(params[0], params[1]);
      return text::exact(boost::math::quantile(n, std::clamp(u, kUMin, kUMax)));
    }
    case Kind::kTruncNormal:
      return text::exact(trunc_normal_quantile(params[0], params[1], params[2], params[3], u));
    case Kind::kChoice:
    case Kind::kGrid: {
      if (options.empty()) return std::string();
      const auto n = static_cast<long>(options.size());
      const long k =
          std::clamp(static_cast<long>(std::floor(u * static_cast<double>(n))), 0L, n - 1);
      const std::string& opt = options[static_cast<std::size_t>(k)];
      if (kind == Kind::kChoice && nested.size() == options.size()) {
        const Distribution& sub = nested[static_cast<std::size_t>(k)];
        // A mixture component: its quantile within the chosen option's
        // stratum [k/n, (k+1)/n) of u.
        if (sub.kind != Kind::kFixed)
          return sub.at(u * static_cast<double>(n) - static_cast<double>(k));
      }
      return opt;
    }
  }
  return std::string();
}

double Distribution::value(double u) const {
  if (!(u >= 0)) u = 0;  // also NaN
  if (!(u < 1)) u = kUMax;
  switch (kind) {
    case Kind::kFixed:
      return numbers.empty() ? NAN : numbers.front();
    case Kind::kUniform: {
      const double a = params[0], b = params[1];
      return std::clamp(a + (b - a) * u, a, b);
    }
    case Kind::kLogUniform: {
      const double a = params[0], b = params[1];
      const double la = std::log(a), lb = std::log(b);
      return std::clamp(std::exp(la + u * (lb - la)), a, b);
    }
    case Kind::kNormal: {
      const boost::math::normal_distribution<double> n(params[0], params[1]);
      return boost::math::quantile(n, std::clamp(u, kUMin, kUMax));
    }
    case Kind::kTruncNormal:
      return trunc_normal_quantile(params[0], params[1], params[2], params[3], u);
    case Kind::kChoice:
    case Kind::kGrid: {
      const auto n = static_cast<long>(numbers.size());
      if (n == 0) return NAN;
      const long k =
          std::clamp(static_cast<long>(std::floor(u * static_cast<double>(n))), 0L, n - 1);
      if (kind == Kind::kChoice && nested.size() == numbers.size()) {
        const Distribution& sub = nested[static_cast<std::size_t>(k)];
        // A mixture component: its quantile within the chosen option's
        // stratum [k/n, (k+1)/n) of u (as at()).
        if (sub.kind != Kind::kFixed)
          return sub.value(u * static_cast<double>(n) - static_cast<double>(k));
      }
      return numbers[static_cast<std::size_t>(k)];
    }
  }
  return NAN;
}

const std::string& Distribution::word(double u) const {
  static const std::string none;
  if (options.empty()) return none;
  if (kind == Kind::kFixed) return options.front();
  if (!(u >= 0)) u = 0;
  if (!(u < 1)) u = kUMax;
  const auto n = static_cast<long>(options.size());
  const long k = std::clamp(static_cast<long>(std::floor(u * static_cast<double>(n))), 0L, n - 1);
  return options[static_cast<std::size_t>(k)];
}

Distribution parse_distribution(const std::string& key, const std::string& text,
                                const std::string& where) {
  const KeyInfo* info = find_key(key);
  if (!info) throw InputError(prefix(where) + unknown_key(key));
  const std::string t = trim(text);
  Distribution dist;
  std::string name, inner;
  bool closed = false;
  if (!split_call(t, name, inner, closed)) {
    // A fixed value: validated now, so that make_study reports it.
    Scenario scratch;
    apply_key(scratch, key, text, where);
    dist.kind = Kind::kFixed;
    dist.options = {text};
    if (info->type != KeyType::kWord) dist.numbers = {key_number(key_handle(key), text, where)};
    return dist;
  }
  const bool fixed_only = key.rfind("study.", 0) == 0 || key == "path.waypoints";
  if (fixed_only)
    fail(where, key, text,
         "this key takes a fixed value, not a distribution: expected " + info->allowed);
  const Spec* spec = find_spec(name);
  if (!spec)
    fail(where, key, text,
         "unknown distribution '" + name + "': allowed are " + kAllowedDistributions);
  if (!closed) fail(where, key, text, "missing closing ')' of " + name + "(...)");
  if (!balanced(inner)) fail(where, key, text, "unbalanced parentheses");
  const std::vector<std::string> parts =
      trim(inner).empty() ? std::vector<std::string>{} : split_commas(inner);
  const bool real_key = info->type == KeyType::kReal;

  if (spec->arity < 0) {  // choice / grid
    dist.kind = spec->kind;
    if (parts.empty())
      fail(where, key, text,
           std::string(spec->signature) + " needs at least one option (numbers or words)");
    for (std::size_t j = 0; j < parts.size(); ++j) {
      const std::string& opt = parts[j];
      if (opt.empty())
        fail(where, key, text,
             "option " + std::to_string(j + 1) + " of " + spec->signature + " is empty");
      Distribution sub;
      std::string error;
      if (nested_distribution(opt, sub, error)) {
        // A mixture component: choice(0, loguniform(1e-9, 1e-2)) is 0 or a log-uniform draw.
        if (spec->kind == Kind::kGrid)
          fail(where, key, text,
               "option '" + opt + "': grid(...) options must be numbers or words");
        if (!real_key)
          fail(where, key, text,
               "option '" + opt + "' draws real numbers but this key takes " + info->allowed);
        if (!error.empty()) fail(where, key, text, "option '" + opt + "': " + error);
        if (spec->kind == Kind::kChoice) dist.nested.push_back(std::move(sub));
        dist.numbers.push_back(NAN);  // drawn from the component
      } else {
        if (spec->kind == Kind::kChoice) dist.nested.emplace_back();  // kFixed: the option
        Scenario scratch;
        try {
          apply_key(scratch, key, opt, where);
        } catch (const InputError&) {
          fail(where, key, text, "option '" + opt + "' is not allowed: expected " + info->allowed);
        }
        if (info->type != KeyType::kWord) dist.numbers.push_back(key_number(key_handle(key), opt));
      }
      dist.options.push_back(opt);
    }
    return dist;
  }

  // Continuous distributions: only for real-valued keys.
  if (!real_key)
    fail(where, key, text,
         std::string(spec->name) + "(...) draws real numbers but this key takes " + info->allowed +
             ": use choice(x, y, ...) or grid(x, y, ...)");
  const std::string error = parse_continuous(*spec, parts, dist);
  if (!error.empty()) fail(where, key, text, error);
  return dist;
}

SamplerKind sampler_kind(const std::string& word) {
  if (word == "random") return SamplerKind::kRandom;
  if (word == "sobol") return SamplerKind::kSobol;
  if (word == "lhs") return SamplerKind::kLhs;
  if (word == "grid") return SamplerKind::kGrid;
  throw std::invalid_argument("sampler_kind: '" + word + "' is no sampler");
}

std::size_t Study::dimensions() const {
  std::size_t n = 0;
  for (const Distribution& d : dists) n += is_random(d.kind) ? 1 : 0;
  return n;
}

std::vector<std::string> Study::random_keys() const {
  std::vector<std::string> v;
  for (std::size_t j = 0; j < keys.size(); ++j)
    if (is_random(dists[j].kind)) v.push_back(keys[j]);
  return v;
}

long Study::replicate_of(long i) const {
  return is_grid() && paired_grid ? i % runs : i;
}

std::vector<double> sampler_point(const Study& st, long i) {
  if (i < 0 || i >= st.total_runs())
    throw std::out_of_range("sampler_point: run " + std::to_string(i) + " outside [0, " +
                            std::to_string(st.total_runs()) + ")");
  // A grid point's replicate j takes point j of the replicate sampler, so
  // every grid point sees the same draws (common random numbers).
  const long j = st.replicate_of(i);
  const SamplerKind sampler = st.paired_grid ? st.point_kind() : st.kind;
  const std::size_t n_random = st.dimensions();
  std::vector<double> u(n_random, 0.0);
  if (sampler == SamplerKind::kSobol) {
    if (st.sobol_shift.size() != n_random)
      throw std::logic_error("sampler_point: study not prepared by make_study (sobol shifts)");
    sobol_point(j, st.sobol_shift, u);
    return u;
  }
  Stream s(stream_seed(st.seed, static_cast<std::uint64_t>(j), 1));
  for (std::size_t d = 0; d < n_random; ++d) {
    const double v = s.uniform();
    if (sampler == SamplerKind::kLhs) {
      const long stratum = st.lhs_perm.at(d).at(static_cast<std::size_t>(j % st.runs));
      const double n = static_cast<double>(st.runs);
      double x = (static_cast<double>(stratum) + v) / n;
      // Rounding must not push x into the next stratum (or to 1).
      while (x > 0 && (x >= 1 || static_cast<long>(std::floor(x * n)) > stratum))
        x = std::nextafter(x, 0.0);
      u[d] = x;
    } else {
      u[d] = v;  // random, grid (unpaired, format <= 3)
    }
  }
  return u;
}

Scenario scenario_for(const Study& st, long i) {
  return scenario_at(st, i, sampler_point(st, i));
}

Scenario scenario_at(const Study& st, long i, const std::vector<double>& u) {
  if (u.size() != st.dimensions())
    throw std::logic_error("scenario_at: " + std::to_string(u.size()) + " coordinates for " +
                           std::to_string(st.dimensions()) + " random keys");
  // Grid point p = i / runs, decoded in mixed radix over the grid keys in key
  // order, the last grid key varying fastest.
  std::vector<std::size_t> grid_index;
  if (st.is_grid()) {
    for (const Distribution& d : st.dists)
      if (d.kind == Kind::kGrid) grid_index.push_back(0);
    long p = i / st.runs;
    std::size_t g = grid_index.size();
    for (std::size_t j = st.dists.size(); j-- > 0;) {
      if (st.dists[j].kind != Kind::kGrid) continue;
      const auto n = static_cast<long>(st.dists[j].options.size());
      grid_index[--g] = static_cast<std::size_t>(p % n);
      p /= n;
    }
  }

  // The typed map: the fixed keys are in st.base; the others are set
  // through their handles, as numbers (or a word key's option).
  Scenario sc = st.base;
  std::size_t d = 0, g = 0;
  for (std::size_t j = 0; j < st.keys.size(); ++j) {
    const Distribution& dist = st.dists[j];
    if (dist.kind == Kind::kFixed) continue;
    if (dist.kind == Kind::kGrid) {
      const std::size_t k = grid_index.at(g++);
      if (st.numeric[j])
        set_key_number(sc, st.handles[j], dist.numbers.at(k), st.wheres[j]);
      else
        set_key_word(sc, st.handles[j], dist.options.at(k));
      continue;
    }
    const double x = u[d++];
    if (st.numeric[j])
      set_key_number(sc, st.handles[j], dist.value(x), st.wheres[j]);
    else
      set_key_word(sc, st.handles[j], dist.word(x));
  }
  // The run's own stream (a random spline) is the replicate's too.
  sc.replicate = st.replicate_of(i);
  sc.stream_seed = stream_seed(st.seed, static_cast<std::uint64_t>(sc.replicate), 3);
  sc.sensor_seed = stream_seed(st.seed, static_cast<std::uint64_t>(sc.replicate), kSensorSalt);
  finalize_scenario(sc, st.file.source);
  return sc;
}

}  // namespace slipbench
