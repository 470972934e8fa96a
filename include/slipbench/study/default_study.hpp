// The embedded default study: the text of studies/default.ini, compiled in
// (CMake generates the definition), so `slipbench run` works from any
// directory and the file in the repository and the binary cannot disagree.
#pragma once

namespace slipbench {
/// The text of studies/default.ini: a static NUL-terminated string, valid
/// for the program's lifetime. Thread-safe.
const char* default_study_text();
}  // namespace slipbench
