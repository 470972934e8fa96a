// Study files: INI text (sections = key prefixes) read by a line parser of
// our own, `--set section.key=value` overrides, and the reduction to one
// fixed Scenario for `simulate`.
//
// Every entry keeps the line it came from, so that errors name
// "FILE:LINE: key 'k' = 'v': expected ...". Values stay text here: a value
// may be a fixed number, a word, or a distribution ("uniform(a, b)", ...);
// see sampling.hpp (Distribution, parse_distribution) for the latter. The
// syntax is docs/INTERFACE.md 3.1.
//
// A StudyFile is a plain value; the functions keep no state of their own
// and may be called from any thread (on different StudyFiles when they
// modify one). Errors: InputError and IoError (scenario.hpp).
#pragma once

#include <string>
#include <vector>

#include "slipbench/study/scenario.hpp"

namespace slipbench {

/// One `key = value` of a study file or an override.
struct StudyEntry {
  std::string key;    ///< section.key
  std::string value;  ///< as written (trimmed, quotes removed)
  std::string where;  ///< "file:line" or "--set"
};

/// A study file's entries, in the order read (an override of a key already
/// there replaces its entry in place; a new key is appended).
struct StudyFile {
  std::string source;  ///< file name, or "<default>" / "<text>"
  std::vector<StudyEntry> entries;

  /// The entry for key, or nullptr.
  const StudyEntry* find(const std::string& key) const;
  /// Sets (or adds) key = value, recording where it came from.
  void set(const std::string& key, const std::string& value, const std::string& where);
  /// Canonical INI text of the entries (sorted by section, in key-table
  /// order): the study text "as run", from which the study can be re-read.
  std::string canonical_text() const;
};

/// Parses INI text (docs/INTERFACE.md 3.1: '#' and ';' comments, quoted
/// values). Throws InputError naming `source` and the line for a malformed
/// line, an unknown section or key, a duplicate key, an empty value, an
/// unclosed quote, or a ';' comment after an unquoted path.waypoints.
StudyFile parse_study_text(const std::string& text, const std::string& source);
/// Reads and parses a file: a regular file (or a link to one) of at most
/// 16 MiB (kMaxStudyFileBytes, src/util/file_safety.hpp); a FIFO or a device
/// is refused without blocking on it (README "File safety"). Throws IoError
/// if it does not exist or cannot be read, InputError if it is not a regular
/// file, too large, or not a valid study.
StudyFile read_study_file(const std::string& path);
/// Applies one "--set section.key=value"; `where` names the source in
/// messages and in the entry ("--set"; "keys" from Python). Throws InputError.
void apply_override(StudyFile& f, const std::string& assignment,
                    const std::string& where = "--set");

/// True if `value` has the form name(...) of a distribution.
bool looks_like_distribution(const std::string& value);

/// Throws InputError if the study gives both stiffness forms (eps, D0, G0
/// and D, G).
void check_stiffness_forms(const StudyFile& f);

/// The single fixed scenario of a study (for `simulate`): every value must
/// be fixed. Throws InputError naming the key if one is a distribution.
Scenario fixed_scenario(const StudyFile& f);

}  // namespace slipbench
