#include "run/stored_runs.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include "slipbench/run/falsify.hpp"

namespace slipbench {

namespace {

/// The words `key=value` of an estimate's strategy text (estimate_strategy).
bool parse_estimate_words(const std::string& text, std::string& metric, bool& greater,
                          bool& require) {
  std::istringstream is(text);
  std::string word;
  if (!(is >> word) || word != "estimate") return false;
  while (is >> word) {
    const auto eq = word.find('=');
    if (eq == std::string::npos) continue;
    const std::string k = word.substr(0, eq), v = word.substr(eq + 1);
    if (k == "metric") metric = v;
    if (k == "op") greater = v == ">";
    if (k == "require") require = v == "lemma1";
  }
  return !metric.empty();
}

}  // namespace

RankRule rank_rule_for(const std::string& strategy, const RowSchema& s) {
  RankRule r = lemma1_rule(s);
  FalsifyOptions fo;
  std::string metric;
  bool greater = true, require = true;
  if (parse_falsify_strategy(strategy, fo) && s.find(fo.objective) >= 0) {
    r.kind = RankRule::Kind::kObjective;
    r.field = s.find(fo.objective);
    r.larger_first = !fo.minimize;
    r.require_lemma1 = fo.require_lemma1;
  } else if (parse_estimate_words(strategy, metric, greater, require) && s.find(metric) >= 0) {
    r.kind = RankRule::Kind::kEvent;
    r.field = s.find(metric);
    r.larger_first = greater;
    r.require_lemma1 = require;
  }
  return r;
}

PointSpace::PointSpace(const Study& study) {
  for (const Distribution& d : study.dists) {
    if (d.kind == Distribution::Kind::kFixed || d.kind == Distribution::Kind::kGrid) continue;
    options_.push_back(d.kind == Distribution::Kind::kChoice ? d.options.size() : 0);
  }
  if (study.is_grid()) grid_runs_ = study.runs;
}

bool PointSpace::near(long ia, const std::vector<double>& ua, long ib,
                      const std::vector<double>& ub) const {
  if (grid_runs_ > 0 && ia / grid_runs_ != ib / grid_runs_) return false;
  if (ua.size() != ub.size()) return false;
  for (std::size_t d = 0; d < ua.size(); ++d) {
    if (!(std::fabs(ua[d] - ub[d]) < kStoredRunTolerance)) return false;  // NaN: not near
    const std::size_t n = d < options_.size() ? options_[d] : 0;
    if (n > 0 &&
        std::floor(ua[d] * static_cast<double>(n)) != std::floor(ub[d] * static_cast<double>(n)))
      return false;
  }
  return true;
}

std::vector<std::size_t> choose_stored(
    const std::vector<RunRank>& ranks, long count, const PointSpace& space,
    const std::function<std::vector<double>(std::size_t)>& u_of) {
  std::vector<std::size_t> order(ranks.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(),
            [&](std::size_t x, std::size_t y) { return ranks_worse(ranks[x], ranks[y]); });
  std::vector<std::size_t> chosen;
  std::vector<std::vector<double>> us;
  for (const std::size_t j : order) {
    if (static_cast<long>(chosen.size()) >= count || ranks[j].group >= kNeverStored) break;
    std::vector<double> u = u_of(j);
    bool dup = false;
    for (std::size_t c = 0; c < chosen.size() && !dup; ++c)
      dup = space.near(ranks[chosen[c]].index, us[c], ranks[j].index, u);
    if (dup) continue;
    chosen.push_back(j);
    us.push_back(std::move(u));
  }
  return chosen;
}

}  // namespace slipbench
