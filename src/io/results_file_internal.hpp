// The results file's writer and helpers (internal: the public reader is
// include/slipbench/io/results_file.hpp; the format is docs/INTERFACE.md
// section 4).
//
// ResultsWriter streams rows into a private temporary file beside the target
// and renames it into place on commit(), so the target is always either the
// old file or the complete new one. Errors: IoError (unwritable, disk full:
// exit 3) and InputError (an existing output without `replace`: exit 2).
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "slipbench/io/results_file.hpp"

namespace slipbench {

/// Writes one results file. Not thread-safe: one thread drives a writer
/// (the engine writes from its calling thread only). Not copyable.
class ResultsWriter {
 public:
  /// Starts the file in a private temporary beside `path` (AtomicOutput,
  /// file_safety.hpp). An existing `path` is replaced at commit() only if
  /// `replace` (and only if it is a regular file). Throws IoError, or
  /// InputError for an existing output without `replace`.
  ResultsWriter(const std::string& path, const ResultsMeta& meta, const RowSchema& schema,
                bool replace);
  ~ResultsWriter();  // removes the temporary file unless committed
  ResultsWriter(const ResultsWriter&) = delete;
  ResultsWriter& operator=(const ResultsWriter&) = delete;

  /// Appends n rows (n·row_size bytes), indices increasing (not checked
  /// here: the reader refuses a file whose indices do not increase).
  void append(const unsigned char* rows, std::size_t n);
  void add_trajectory(long index, const Trajectory& traj, const RunFields& fields);
  /// Records on /trajectories which runs it stores, worst first, and why
  /// (docs/INTERFACE.md 4.4): the int64 attribute `order`, the string
  /// `rule` (e.g. lemma1) and the float64 `u_tolerance` (the near-duplicate
  /// distance). Call after add_trajectory of every run in `order`; nothing
  /// is written if `order` is empty (no group then).
  void set_stored_order(const std::vector<long>& order, const std::string& rule,
                        double u_tolerance);
  /// Adds the dataset `name`: a table of float64 `columns` (`values` row
  /// after row), chunked with Fletcher-32 like /runs, with fixed-length
  /// string attributes `attrs` (a strategy's own output, e.g. /search).
  /// Throws std::logic_error if `values` does not fill whole rows, IoError
  /// if HDF5 fails.
  void add_table(const std::string& name, const std::vector<std::string>& columns,
                 const std::vector<double>& values,
                 const std::vector<std::pair<std::string, std::string>>& attrs = {});
  /// Closes and renames into place. Throws IoError (a failed close, e.g. a
  /// full disk: see hdf5_close_failed).
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The `study_fnv1a` attribute: FNV-1a of the study text, 16 hex digits.
std::string study_checksum(const std::string& text);

/// True once an HDF5 file failed to close (a flush that hit a full disk).
/// libhdf5 1.10 then crashes in its exit-time cleanup of that file, so a
/// program should leave with _exit() after reporting the error.
bool hdf5_close_failed();

/// Current time as ISO 8601 UTC.
std::string utc_now();

}  // namespace slipbench
