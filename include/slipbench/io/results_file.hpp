// The results file of docs/INTERFACE.md:
//   /                     attributes format = "slipbench-results", format_version,
//                         slipbench_version, created, seed, runs_planned, shard, complete
//   /study                the study text exactly as run (string)
//   /runs                 compound, chunked, deflate-compressed, extendible; one row per
//                         completed run in increasing `index` (row_schema.hpp)
//   /trajectories/run_K   trajectories of the study.trajectories worst runs
//
// ResultsWriter streams rows into a private temporary file beside the target
// and renames it into place on commit(), so the target is always either the
// old file or the complete new one. ResultsReader validates that a file is ours
// and reads rows in blocks, checking them: /runs chunks carry Fletcher-32
// checksums, headers are checksummed (HDF5 1.8 object formats), /study is
// checked against the `study_fnv1a` attribute, and every row's index must
// increase and stay below runs_planned. Errors: IoError (missing, unreadable, unwritable:
// exit 3) and InputError (not HDF5, not a slipbench results file, wrong
// version: exit 2).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "slipbench/io/row_schema.hpp"

namespace slipbench {

struct ResultsMeta {
  std::string study_text;
  std::uint64_t seed = 0;
  long runs_planned = 0;  ///< total runs of the study (all shards)
  std::string shard;      ///< "I/N" for a shard file, "" otherwise
  bool complete = false;  ///< every planned run (of this shard) is present
  std::string created;    ///< ISO 8601 UTC
  std::string version;    ///< slipbench version that wrote it
  /// The strategy that made the evaluations: "sample" (run: the study's
  /// sampler), or falsify's / estimate's description. Files written before
  /// strategies existed read as "sample".
  std::string strategy = "sample";
  /// The file's format_version (read; a writer writes the current one). 4:
  /// grid replicates share their draws (sampling.hpp) and /runs gained
  /// replicate, path_smoothness, d_bound_ratio, time_events and the law keys.
  int format_version = 4;
};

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

  /// Appends n rows (n·row_size bytes), indices increasing.
  void append(const unsigned char* rows, std::size_t n);
  void add_trajectory(long index, const Trajectory& traj, const RunFields& fields);
  /// Adds the dataset `name`: a table of float64 `columns` (`values` row
  /// after row), chunked with Fletcher-32 like /runs, with fixed-length
  /// string attributes `attrs` (a strategy's own output, e.g. /search).
  void add_table(const std::string& name, const std::vector<std::string>& columns,
                 const std::vector<double>& values,
                 const std::vector<std::pair<std::string, std::string>>& attrs = {});
  /// Closes and renames into place.
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class ResultsReader {
 public:
  explicit ResultsReader(const std::string& path);
  ~ResultsReader();
  const ResultsMeta& meta() const;
  /// RowSchema::standard() followed by the file's other numeric fields (its
  /// u.<key> coordinates and strategy columns) in file order: rows are read
  /// into this layout by name, whatever the file's field order.
  const RowSchema& schema() const;
  long rows() const;
  /// Reads rows [first, first+count) into buf (resized).
  void read(long first, long count, std::vector<unsigned char>& buf) const;
  /// False for a field of schema() that the file lacks (written by a
  /// slipbench before the field existed): read() gives it as "not recorded"
  /// (NaN, 0 or "").
  bool has_field(const std::string& name) const;
  /// Indices of stored trajectories.
  std::vector<long> trajectory_indices() const;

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
