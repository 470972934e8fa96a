// The fixed binary layout of one /runs row (docs/INTERFACE.md 4.3): the rows
// ResultsReader::read() returns are in this layout; the same bytes go to the
// crash-safety journal and, as an HDF5 compound type, to /runs.
//
// Field kinds: float64, int64, int8 (booleans) and fixed-length strings
// (NUL-padded). The schema is derived from run_fields()' names, so every
// study key and metric becomes a field named as in docs/INTERFACE.md.
//
// Thread-safety: a RowSchema is an immutable value once built; its const
// methods are safe to call concurrently. Rows are plain bytes owned by the
// caller; the accessors below do not check bounds: `row` must hold
// row_size() bytes and `field` must be a valid index (0 ≤ field <
// fields().size(), e.g. from find() ≥ 0).
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "slipbench/io/trajectory_file.hpp"

namespace slipbench {

/// One field of a row.
struct RowField {
  enum class Kind { kF64, kI64, kI8, kStr };
  std::string name;
  Kind kind;
  std::size_t size;    ///< bytes
  std::size_t offset;  ///< within a row
  /// Added after slipbench 0.1.0: a results file written before may lack it
  /// (ResultsReader then reads it as NaN, 0 or "").
  bool optional = false;
};

/// The layout of a row: its fields in order, packed without padding.
class RowSchema {
 public:
  /// The schema of run_fields() rows.
  static RowSchema standard();
  /// standard() followed by the float64 fields `extra` (a study's u.<key>
  /// coordinates, a strategy's own columns).
  static RowSchema with_columns(const std::vector<std::string>& extra);
  /// From fields read back from a file (for validation and reading); the
  /// offsets are recomputed, packed in the given order.
  explicit RowSchema(std::vector<RowField> fields);
  RowSchema() = default;

  const std::vector<RowField>& fields() const { return fields_; }
  std::size_t row_size() const { return size_; }
  /// Index of a field by name, −1 if absent.
  int find(const std::string& name) const;
  /// True if both schemas have the same names, kinds and sizes in order.
  bool same_as(const RowSchema& o) const;

  /// Serializes run_fields() output into a row of row_size() bytes (names
  /// the schema lacks are skipped; fields `f` lacks are zero). Throws
  /// InputError if a text does not fit its field.
  void pack(const RunFields& f, unsigned char* row) const;
  /// Writes the number v into field i of a row: as a double, an int64
  /// (truncated) or a boolean (v != 0), by the field's kind; a string field
  /// is left as it is. pack and pack_run (trajectory_file.hpp) both use it.
  void put_number(unsigned char* row, int i, double v) const;
  /// Writes `text` into the string field i of a row (the rest of the field
  /// left as it is: zeros in a fresh row). Throws InputError if it does not
  /// fit (a field keeps a final NUL).
  void put_text(unsigned char* row, int i, const std::string& text) const;
  /// A numeric field as a double (an int64 converted, a boolean 0 or 1);
  /// NaN for a string field.
  double number(const unsigned char* row, int field) const;
  /// A string field up to its first NUL; "" for a numeric field.
  std::string text(const unsigned char* row, int field) const;
  /// The same without a copy (valid while `row` is).
  std::string_view text_view(const unsigned char* row, int field) const;
  /// The run's outcome (the `outcome` field): the one place its text becomes
  /// the enum. A text that is no outcome name (a row ResultsReader::read did
  /// not check) throws InputError, never a guess. Both require a schema with
  /// an `outcome` field (every schema slipbench writes or reads has one).
  Outcome outcome(const unsigned char* row) const;
  /// outcome(row) == Outcome::kOk, without the name lookup.
  bool ok(const unsigned char* row) const { return text_view(row, f_outcome_) == "ok"; }
  /// Field 0, `index` (an int64: read as such, never through a double).
  long index(const unsigned char* row) const {
    std::int64_t v;
    std::memcpy(&v, row + fields_[0].offset, 8);
    return static_cast<long>(v);
  }

  /// Writes the "not recorded" value of field i into `row`: NaN for a
  /// float64, 0 for an integer, "" for a string (a field that a file
  /// written by an earlier slipbench lacks).
  void clear(unsigned char* row, int field) const;

  /// The fields that are a measured value over its theoretical bound, so that
  /// 1 is the bound (bound_ratio, envelope_ratio, d_bound_ratio,
  /// transient_ratio): a maximized one has the default threshold 1 in
  /// `falsify`. Declared here, not read from the name.
  static bool is_bound_ratio(const std::string& name) {
    return name == "bound_ratio" || name == "envelope_ratio" || name == "d_bound_ratio" ||
           name == "transient_ratio";
  }
  /// Names of timing fields, excluded when comparing runs for equality.
  static bool is_timing(const std::string& name) { return name == "cpu_seconds"; }

 private:
  std::vector<RowField> fields_;
  std::size_t size_ = 0;
  int f_outcome_ = -1;  ///< index of `outcome` (find() once)
};

}  // namespace slipbench
