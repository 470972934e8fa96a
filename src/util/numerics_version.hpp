// Which slipbench versions compute the same runs bit for bit.
//
// A run is a pure function of the study text, the seed and its index for one
// build's numerics; a release that changes how a run is computed (its
// rounding included) starts a new numerics epoch. Files of another epoch
// still open, report, merge among themselves and replay, but `--resume`
// must not add rows computed differently to them (an evaluation must not
// depend on resume), shards of two epochs do not merge, and a replay that
// differs says that the file is of another epoch.
//
// The epochs' first versions, in order; 0.4.0 (the exact Jacobian became the
// default) is also detected from the files themselves (no sim.jacobian
// field), 0.7.0 changed the integrator's linear algebra and the law's
// automatic differentiation (issue 26: rounding only, outcomes unchanged on
// the default study), 0.8.0 took the exact flow for a rigid hold interval
// of sampled-data control (sim.rigid_hold, docs/MODEL.md 6a.4), 0.9.0
// rounds the law's tan α, the Jacobian's jets and the velocity term
// differently (issue 26: rounding only, outcomes unchanged on the default
// study), 0.11.0 made Rodas5P the default integrator (sim.integrator =
// rodas5p; docs/MODEL.md 6a.3; issue 26: outcomes unchanged on the default
// study, metrics within the tolerance but for one ill-conditioned run).
// 0.11.1 is of 0.11.0's epoch: it only made sampled runs cheaper, bit for
// bit (tests/sim/realism_test.cpp, SampledRunsAreTheRuns...). 0.12.0 left
// the algebraic slip rows out of our methods' error test at ε = 0
// (sim.error_test = auto, docs/MODEL.md 6a.3): ε = 0 runs take other steps.
// 0.13.0 resumes at a sample from the error control's proposal after the
// last interval's first step (docs/MODEL.md 6c): sampled runs with an
// integrated hold take other steps (issue 26: about 1e-13 m on the tests'
// runs; continuous runs, IDA's and the exact hold's are 0.12's bit for bit).
#pragma once

#include <array>
#include <cstdio>
#include <string>

namespace slipbench {

inline constexpr std::array<const char*, 7> kNumericsEpochStarts = {
    "0.4.0", "0.7.0", "0.8.0", "0.9.0", "0.11.0", "0.12.0", "0.13.0"};

/// "major.minor.patch" as one comparable number; -1 if unreadable (a file
/// without a version attribute: older than any epoch start).
inline long version_number(const std::string& v) {
  int a = 0, b = 0, c = 0;
  if (std::sscanf(v.c_str(), "%d.%d.%d", &a, &b, &c) < 2) return -1;
  return (static_cast<long>(a) * 1000 + b) * 1000 + c;
}

/// The numerics epoch of a version: how many epoch starts it is at or past.
inline int numerics_epoch(const std::string& version) {
  const long n = version_number(version);
  int e = 0;
  for (const char* s : kNumericsEpochStarts)
    if (n >= version_number(s)) ++e;
  return e;
}

/// The first version of the epoch of this build (for messages).
inline const char* current_epoch_start() {
  return kNumericsEpochStarts.back();
}

}  // namespace slipbench
