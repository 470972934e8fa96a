// The two kinds of error every layer may throw for what the user gave, at the
// bottom of the library so that each layer (study, io, run, ...) includes
// only this, never another layer for its errors. The command line maps them
// to exit statuses (README "Exit status"); any other exception is a bug of
// ours and stops a study with its message.
#pragma once

#include <stdexcept>
#include <string>

namespace slipbench {

/// An error message as one printable line: control characters (a newline
/// in a --set value) become \xNN, and a message longer than 1000 bytes (a
/// megabyte-long value quoted in it) keeps its first and last 400 bytes.
std::string one_line_message(const std::string& m);

/// Bad input (a study file, a --set, a value): exit status 2.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& m) : std::runtime_error(one_line_message(m)) {}
};
/// An I/O failure (unwritable output, unreadable file): exit status 3.
class IoError : public std::runtime_error {
 public:
  explicit IoError(const std::string& m) : std::runtime_error(one_line_message(m)) {}
};

}  // namespace slipbench
