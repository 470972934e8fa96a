// The row schema's internals (the public layout is
// include/slipbench/io/row_schema.hpp): the widths of its string fields
// (the ranking of runs is io/run_ranking.hpp).
#pragma once

#include <cstddef>

#include "slipbench/io/row_schema.hpp"

namespace slipbench {

/// Widths of the fixed-length string fields (bytes, the terminating NUL
/// included; part of the results format: changing one changes the file's
/// compound type). A word key's value (law, path kind, integrator, ...) and
/// path_smoothness: kWordFieldBytes; outcome: kOutcomeFieldBytes (the longest
/// outcome name, integrator_failure, is 18); path.waypoints:
/// kMaxWaypointsChars + 1 (scenario.hpp). A value that does not fit is
/// refused when the study is read, never cut (RowSchema::pack).
inline constexpr std::size_t kWordFieldBytes = 32;
inline constexpr std::size_t kOutcomeFieldBytes = 24;

}  // namespace slipbench
