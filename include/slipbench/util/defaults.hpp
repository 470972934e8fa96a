// The integration defaults, in one place: the study keys sim.rtol, sim.atol
// and sim.max_steps (SimSpec, scenario.hpp), the integrator-independent
// StepperOptions (stepper.hpp) and Rosenbrock::Options (rosenbrock.hpp) all
// start from these.
#pragma once

namespace slipbench::defaults {

inline constexpr double kRtol = 1e-6;       ///< relative tolerance
inline constexpr double kAtol = 1e-9;       ///< absolute tolerance (state units)
inline constexpr long kMaxSteps = 2000000;  ///< step attempts per run

}  // namespace slipbench::defaults
