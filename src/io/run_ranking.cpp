#include "io/run_ranking.hpp"

#include <cmath>

namespace slipbench {

namespace {

/// -1 if x ranks before y (larger first, NaN after every number), 1 after,
/// 0 tied.
int larger_first(double x, double y) {
  const bool xn = std::isnan(x), yn = std::isnan(y);
  if (xn != yn) return xn ? 1 : -1;
  if (xn || x == y) return 0;
  return x > y ? -1 : 1;
}

// The groups of lemma1_rank: the runs outside, then one group per failed
// outcome (kFailedFirst + outcome_severity), then the runs inside.
constexpr int kOutside = 0, kFailedFirst = 1, kInside = 100;

}  // namespace

bool ranks_worse(const RunRank& a, const RunRank& b) {
  if (a.group != b.group) return a.group < b.group;
  if (const int c = larger_first(a.a, b.a)) return c < 0;
  if (const int c = larger_first(a.b, b.b)) return c < 0;
  return a.index < b.index;
}

int outcome_severity(Outcome o) {
  // Most severe first. What the controller did to the robot comes first:
  // it left the tube (the tracking failure Lemma 1 rules out), its speeds
  // ran away (diverged), the state blew up (nonfinite), the law's command
  // was singular. Then chattering: a Filippov sliding mode of the
  // discontinuous loop at a sharp corner, a property of the loop but of a
  // path outside the law's hypotheses (docs/MODEL.md 10.3). Then the
  // integrator's limits, which say nothing of the controller: its failure,
  // the step cap, the CPU cap (machine-dependent: replay may not even
  // reproduce it). Last invalid_scenario: nothing was simulated.
  switch (o) {
    case Outcome::kOk:
      return -1;
    case Outcome::kLeftTube:
      return 0;
    case Outcome::kDiverged:
      return 1;
    case Outcome::kNonFinite:
      return 2;
    case Outcome::kSingularCommand:
      return 3;
    case Outcome::kChattering:
      return 4;
    case Outcome::kIntegratorFailure:
      return 5;
    case Outcome::kStepLimit:
      return 6;
    case Outcome::kTimeLimit:
      return 7;
    case Outcome::kInvalidScenario:
      return 8;
  }
  return 9;
}

RunRank lemma1_rank(long index, Outcome outcome, double bound_ratio, double envelope_ratio) {
  if (outcome != Outcome::kOk) return {index, kFailedFirst + outcome_severity(outcome), NAN, NAN};
  // NaN bound_ratio is outside (as the report counts: not inside); NaN
  // envelope_ratio is not "outside the envelope" by itself (files before
  // the field read it as NaN for every run).
  const bool outside = !(bound_ratio <= 1) || envelope_ratio > 1;
  if (outside) return {index, kOutside, envelope_ratio, bound_ratio};
  return {index, kInside, bound_ratio, NAN};
}

bool lemma1_requirements_held(const RowSchema& s, const unsigned char* row) {
  static const int f_a1 = RowSchema::standard().find("assumption1_held");
  static const int f_a4 = RowSchema::standard().find("assumption4_held");
  static const int f_sat = RowSchema::standard().find("sat_fraction");
  return s.ok(row) && s.number(row, f_a1) == 1 && s.number(row, f_a4) == 1 &&
         s.number(row, f_sat) == 0;
}

const char* RankRule::name() const {
  switch (kind) {
    case Kind::kLemma1:
      return "lemma1";
    case Kind::kObjective:
      return "objective";
    case Kind::kEvent:
      return "event";
  }
  return "lemma1";
}

RankRule lemma1_rule(const RowSchema& s) {
  RankRule r;
  r.f_br = s.find("bound_ratio");
  r.f_env = s.find("envelope_ratio");
  return r;
}

RunRank rank_key(const RankRule& rule, const RowSchema& s, const unsigned char* row) {
  const long index = s.index(row);
  if (rule.kind == RankRule::Kind::kLemma1)
    return lemma1_rank(index, s.outcome(row), rule.f_br >= 0 ? s.number(row, rule.f_br) : NAN,
                       rule.f_env >= 0 ? s.number(row, rule.f_env) : NAN);
  const double v = rule.field >= 0 ? s.number(row, rule.field) : NAN;
  const double a = rule.larger_first ? v : -v;
  const bool held = !rule.require_lemma1 || lemma1_requirements_held(s, row);
  if (held && !std::isnan(v)) return {index, 0, a, NAN};
  // A falsification stores the runs its search counts (requirements kept,
  // a value): the others are no counter-examples. An estimate's other runs
  // are outside its event but still the nearest to it if none reached it.
  return {index, rule.kind == RankRule::Kind::kObjective ? kNeverStored : 1, a, NAN};
}

}  // namespace slipbench
