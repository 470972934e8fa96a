// Reading the results file of docs/INTERFACE.md section 4:
//   /                     attributes format = "slipbench-results", format_version,
//                         slipbench_version, created, seed, runs_planned, shard, complete
//   /study                the study text exactly as run (string)
//   /runs                 compound, chunked, deflate-compressed, extendible; one row per
//                         completed run in increasing `index` (RowSchema, row_schema.hpp)
//   /trajectories/run_K   trajectories of the study.trajectories worst runs
//
// Results files are written by run_study, merge_results, falsify and
// estimate (runner.hpp, falsify.hpp, estimate.hpp), never directly by a user
// of the library: the writer is internal (src/io/results_file_internal.hpp).
//
// ResultsReader validates that a file is ours and reads rows in blocks,
// checking them: /runs chunks carry Fletcher-32 checksums, headers are
// checksummed (HDF5 1.10 object formats), /study is checked against the
// `study_fnv1a` attribute, every row's index must increase and stay below
// runs_planned, and its outcome be one of outcome_names(). Errors: IoError
// (missing, unreadable: exit 3) and InputError (not HDF5, not a slipbench
// results file, wrong version, damaged: exit 2); both are declared in
// study/scenario.hpp.
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "slipbench/io/row_schema.hpp"

namespace slipbench {

/// The root attributes and /study of a results file (docs/INTERFACE.md 4.1,
/// 4.2), as read back.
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

/// An open results file, read-only. The constructor validates the whole
/// header (format, version, /study against its checksum, the /runs type
/// against RowSchema::standard()); rows are checked as they are read.
///
/// Thread-safety: not even the const methods may be called concurrently on
/// one reader: read() records where it ended (the order check of the next
/// block). Separate readers, of the same file or others, may be used from
/// different threads as far as this class goes; whether HDF5 itself may be
/// entered from several threads depends on its build (Debian 12's libhdf5
/// is built thread-safe, H5_HAVE_THREADSAFE, and serializes its calls).
/// The file stays open, read-only, for the reader's lifetime.
class ResultsReader {
 public:
  /// Opens and validates `path`. Throws IoError (no such file, not
  /// readable) or InputError (not a regular file, not HDF5, not a slipbench
  /// results file, a format_version no longer or not yet read, a damaged
  /// header or /study; the message names the file).
  explicit ResultsReader(const std::string& path);
  ~ResultsReader();

  const ResultsMeta& meta() const;
  /// RowSchema::standard() followed by the file's other numeric fields (its
  /// u.<key> coordinates and strategy columns) in file order: rows are read
  /// into this layout by name, whatever the file's field order.
  const RowSchema& schema() const;
  /// Rows in /runs.
  long rows() const;
  /// Reads rows [first, first+count) into buf (resized to count ·
  /// schema().row_size() bytes; count ≤ 0 reads nothing). Requires 0 ≤ first
  /// and first + count ≤ rows(). Throws InputError for a damaged block (a
  /// failed Fletcher-32 check, an index out of order or ≥ runs_planned, an
  /// outcome not in outcome_names()), also across consecutive blocks read in
  /// order.
  void read(long first, long count, std::vector<unsigned char>& buf) const;
  /// Rows one block read() reads in for_each_row.
  static constexpr long kReadBlock = 4096;
  /// Calls fn(row, i) for every row i = 0 … rows()−1 in order, read()ing
  /// kReadBlock rows at a time (so a file of any size costs one block of
  /// memory): the one loop over /runs. `row` (schema().row_size() bytes) is
  /// valid only during the call. Throws as read() does, and whatever fn
  /// throws.
  template <class F>
  void for_each_row(F&& fn) const {
    std::vector<unsigned char> buf;
    const long n = rows();
    const std::size_t rs = schema().row_size();
    for (long first = 0; first < n; first += kReadBlock) {
      const long count = std::min(kReadBlock, n - first);
      read(first, count, buf);
      for (long j = 0; j < count; ++j) fn(buf.data() + static_cast<std::size_t>(j) * rs, first + j);
    }
  }
  /// False for a field of schema() that the file lacks (written by a
  /// slipbench before the field existed): read() gives it as "not recorded"
  /// (NaN, 0 or "").
  bool has_field(const std::string& name) const;
  /// Indices of stored trajectories, in HDF5 name order (run_10 before
  /// run_3), not sorted; none if the file has no /trajectories group.
  /// Throws InputError if the group is there but cannot be listed ("FILE:
  /// /trajectories is damaged: ...") or holds a group not named run_<index>.
  std::vector<long> trajectory_indices() const;
  /// The stored trajectories worst first, as the file records them (the
  /// /trajectories attribute `order`, docs/INTERFACE.md 4.4); empty for a
  /// file written before the attribute (rank_runs, run/summary_text.hpp,
  /// ranks those). Throws InputError as trajectory_indices, and if `order`
  /// is not an int64 list of exactly the stored runs.
  std::vector<long> trajectory_order() const;
  /// The rule `order` follows (the attribute `rule`: lemma1, objective,
  /// event, named); empty for a file written before it.
  std::string trajectory_rule() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace slipbench
