// What falsify and estimate share beyond their public interfaces
// (include/slipbench/run/falsify.hpp, estimate.hpp).
#pragma once

#include "io/run_ranking.hpp"

namespace slipbench {

// lemma1_requirements_held is io/run_ranking.hpp's (the rankings use it too).

}  // namespace slipbench
