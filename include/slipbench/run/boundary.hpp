// `slipbench boundary`: the stability boundary of one key of a fixed
// scenario, by bisection on the outcome of single runs (issue "Studies" 2).
// Blocking; each call keeps no state.
#pragma once

#include <string>

#include "slipbench/study/study_file.hpp"

namespace slipbench {

/// Stability boundary of one key (issue "Studies" 2): bisection on the
/// outcome of single runs with every other key fixed.
struct BoundaryOptions {
  std::string key = "contact.eps";
  double lo = 1e-9, hi = 1.0;
  bool log = true;        ///< bisect in log space (geometric midpoints)
  double rel_tol = 0.02;  ///< stop when hi/lo − 1 (log) or (hi − lo)/hi ≤ rel_tol
  bool inside = false;    ///< criterion: ok and bound_ratio ≤ 1 (else: outcome ok)
};
/// What find_boundary found.
struct BoundaryResult {
  bool bracketed = false;  ///< the criterion holds at lo and fails at hi
  double lo = 0, hi = 0;   ///< final bracket: passes at lo, fails at hi
  std::string lo_outcome, hi_outcome;
  double hi_bound_ratio = 0, lo_bound_ratio = 0;
  int evaluations = 0;
};
/// Bisects `opt.key` over [lo, hi] for the study file's fixed scenario
/// (distributions are an InputError, as for simulate), at most 100
/// bisections plus the two ends, one simulation each on the calling thread.
/// Throws InputError for an unknown key, a bracket that is not 0 < lo < hi
/// (log) or lo < hi, or a value of the key the scenario rejects.
BoundaryResult find_boundary(const StudyFile& file, const BoundaryOptions& opt);

}  // namespace slipbench
