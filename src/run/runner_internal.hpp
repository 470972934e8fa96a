// The runner's internals (the public part is include/slipbench/run/runner.hpp).
#pragma once

#include "slipbench/io/row_schema.hpp"
#include "slipbench/run/runner.hpp"

namespace slipbench {

/// The run record fields and packed row of run i at the sampler's point
/// (schema: RowSchema::standard() or with_columns; row: schema.row_size()
/// bytes). Pure function; throws as evaluate_fields (run/engine.hpp).
void compute_row(const Study& study, long i, const RowSchema& schema, unsigned char* row,
                 Trajectory* traj = nullptr);

}  // namespace slipbench
