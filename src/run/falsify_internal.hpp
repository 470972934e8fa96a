// What falsify and estimate share beyond their public interfaces
// (include/slipbench/run/falsify.hpp, estimate.hpp).
#pragma once

#include "slipbench/io/row_schema.hpp"

namespace slipbench {

/// Lemma 1's requirements on a /runs row (outcome ok, Assumption 1 and 4
/// held, sat_fraction = 0). The fields are looked up at their positions in
/// RowSchema::standard(), so `s` must begin with standard()'s fields (as
/// with_columns() and ResultsReader::schema() do).
bool lemma1_requirements_held(const RowSchema& s, const unsigned char* row);

}  // namespace slipbench
