// boundary.hpp: bisection of one key on single runs.
#include "slipbench/run/boundary.hpp"

#include <cmath>

#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/scenario.hpp"
#include "util/text.hpp"

namespace slipbench {

BoundaryResult find_boundary(const StudyFile& file, const BoundaryOptions& opt) {
  if (!find_key(opt.key)) throw InputError("boundary: unknown key '" + opt.key + "'");
  if (!(opt.lo < opt.hi) || (opt.log && !(opt.lo > 0)))
    throw InputError("boundary: need 0 < lo < hi (log) or lo < hi");
  BoundaryResult res;
  auto eval = [&](double x, std::string& outcome, double& br) {
    StudyFile f = file;
    f.set(opt.key, text::exact(x), "boundary");
    const Scenario sc = fixed_scenario(f);
    const RunRecord r = simulate(sc);
    ++res.evaluations;
    outcome = outcome_name(r.outcome);
    br = r.bound_ratio;
    return r.outcome == Outcome::kOk && (!opt.inside || r.bound_ratio <= 1.0);
  };
  double lo = opt.lo, hi = opt.hi;
  const bool pass_lo = eval(lo, res.lo_outcome, res.lo_bound_ratio);
  const bool pass_hi = eval(hi, res.hi_outcome, res.hi_bound_ratio);
  res.lo = lo;
  res.hi = hi;
  if (!pass_lo || pass_hi) return res;
  res.bracketed = true;
  for (int it = 0; it < 100; ++it) {
    const double width = opt.log ? hi / lo - 1.0 : (hi - lo) / std::abs(hi);
    if (width <= opt.rel_tol) break;
    const double mid = opt.log ? std::sqrt(lo * hi) : 0.5 * (lo + hi);
    std::string oc;
    double br;
    if (eval(mid, oc, br)) {
      lo = mid;
      res.lo_outcome = oc;
      res.lo_bound_ratio = br;
    } else {
      hi = mid;
      res.hi_outcome = oc;
      res.hi_bound_ratio = br;
    }
  }
  res.lo = lo;
  res.hi = hi;
  return res;
}

}  // namespace slipbench
