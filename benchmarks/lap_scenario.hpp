// The benchmark lap: one closed-loop lap of the paper rhombus (6.28 m
// diagonals, the path defaults) with 0.25 m corner fillets, at the paper's
// fastest speed v* = 9.36 cm/s (4 × 2.34 cm/s), with velocity feedback
// k_v = 1, and the rest the study defaults.
//
// Why this lap: it ends ok at every ε that BM_Lap scans (0 to 1e-2,
// benchmarks/README.md), so its cost and pose error measure the integrator,
// not a failed run: the sharp rhombus leaves the tube after its first vertex
// (docs/MODEL.md 10.3), and with k_v = 0 the tracking error never returns to
// zero after the first corner (tests/sim/simulation_test.cpp). The fillets'
// eight tangent points are curvature jumps, state events with a restart
// each, so one lap exercises event location and restarts as well as the
// stiff slip, in about 10 ms.
//
// One definition for bench.cpp (BM_Lap and the lap benchmarks), wp.cpp (the
// work-precision rhombus) and tests/benchmarks/peers_test.cpp (its first
// 30 s), so that their numbers are about the same lap.
#pragma once

#include <string>

#include "slipbench/study/scenario.hpp"
#include "slipbench/util/defaults.hpp"

namespace slipbench::bench {

/// The benchmark lap on path.kind = `path_kind` at contact.eps = `eps`, with
/// sim.integrator = `integrator` and the tolerances (rtol, atol), not
/// finalized, for a caller to add its own keys (a horizon, another path's
/// keys) before finalize_scenario. Only the rhombus gets the lap's fillet;
/// another kind keeps its defaults. Throws InputError for an unknown path
/// kind or integrator name (apply_key).
inline Scenario lap_keys(const std::string& path_kind, const std::string& integrator, double eps,
                         double rtol = defaults::kRtol, double atol = defaults::kAtol) {
  Scenario sc;
  apply_key(sc, "path.kind", path_kind);
  if (path_kind == "rhombus") apply_key(sc, "path.fillet", "0.25");
  apply_key(sc, "controller.v_star", "0.0936");
  apply_key(sc, "controller.kv", "1");
  apply_key(sc, "sim.laps", "1");
  apply_key(sc, "sim.integrator", integrator);
  sc.contact.eps = eps;
  sc.sim.rtol = rtol;
  sc.sim.atol = atol;
  return sc;
}

/// The benchmark lap on the rhombus at contact.eps = `eps` with the default
/// tolerances, finalized.
inline Scenario lap_scenario(double eps, const std::string& integrator) {
  Scenario sc = lap_keys("rhombus", integrator, eps);
  finalize_scenario(sc);
  return sc;
}

}  // namespace slipbench::bench
