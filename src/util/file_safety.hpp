// How slipbench reads its inputs and writes its outputs (issue "Hardening 2"
// points 2-4; README "File safety").
//
// Inputs (study files): only a regular file (a symbolic link to one is
// followed) of at most a stated size is read; a FIFO, a device, a directory
// or a socket is refused without blocking on it, and nothing is read past
// the limit, so /dev/zero or a pipe can neither hang nor exhaust memory.
//
// Outputs: every command that writes a file
//   * refuses an existing output unless it was told to replace it (--force,
//     or --resume for the results file it continues);
//   * refuses, even then, an output that is not a regular file: a symbolic
//     link, a device node, a FIFO, a socket or a directory is never written
//     through, opened or replaced;
//   * never writes onto one of its own inputs (the same file by device and
//     inode, so a hard link or a symbolic link to an input is caught too);
//   * writes its content into a private directory beside the output
//     (mkdtemp: mode 0700, under a name no other process can predict, made
//     by mkdir, which never follows a planted symbolic link), so no other
//     user can plant, rename or replace anything in it while HDF5 writes the
//     file by name; then renames the file into place after checking that it
//     is still the file created. Without permission to replace, the rename
//     itself refuses an output that appeared meanwhile (renameat2
//     RENAME_NOREPLACE).
// A temporary directory left by a process killed with SIGKILL
// (OUT.tmp.<pid>.<random>/) is removed by the next command that writes the
// same output, once its process is gone.
//
// Errors: InputError (exit 2) for refusals caused by what the user gave (an
// existing output without --force, an input that is not a regular file or is
// too large, an output that is one of the inputs); IoError (exit 3) for
// outputs that cannot be written (no such directory, not writable, not a
// regular file) and for failed reads and writes.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace slipbench {

/// Largest study file read (bytes): far beyond any real study (the largest
/// shipped is 1 kB), small enough that a wrong file cannot exhaust memory.
inline constexpr std::size_t kMaxStudyFileBytes = 16u << 20;

/// Throws InputError if `path` holds a NUL byte ("'victim\x00.h5': a path
/// may not contain a NUL byte"). Every system call takes a path as a C
/// string, which ends at the first NUL: "victim\0.h5" would open, replace or
/// remove "victim", a different file from the one named (issue 21). The
/// file functions below call it first; a caller that opens a path itself
/// (HDF5, std::filesystem) calls it before.
void check_path(const std::string& path);

/// The whole content of the regular file `path` (`what` names it in
/// messages, e.g. "study file"). Throws IoError if it does not exist or
/// cannot be read, InputError if it is not a regular file or is larger than
/// max_bytes. Never blocks on a FIFO.
std::string read_regular_file(const std::string& path, std::size_t max_bytes, const char* what);

/// True if both paths name the same existing file (device and inode).
bool same_file(const std::string& a, const std::string& b);

/// Checks, before any work, that `path` may be written as an output:
/// its directory exists and is writable; if it exists it is a regular file
/// (never followed if it is a symbolic link) and `replace` is set; it is
/// none of `inputs`. Throws IoError / InputError as described above.
void check_output(const std::string& path, bool replace,
                  const std::vector<std::string>& inputs = {});

/// An output written through an exclusive temporary file and renamed into
/// place. Not copyable; one thread at a time.
class AtomicOutput {
 public:
  /// Checks `path` (check_output without inputs), removes stale temporaries
  /// of it and creates the temporary. Throws IoError / InputError.
  AtomicOutput(const std::string& path, bool replace);
  /// Removes the temporary unless committed.
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  /// The temporary file's path, inside the private directory: write the
  /// content there (it exists, empty).
  const std::string& temp_path() const { return tmp_; }
  /// Renames the temporary into place after checking that it is still the
  /// file created (not replaced by another) and that the output is still a
  /// regular file or absent (absent, unless replace was set). Throws IoError.
  void commit();

 private:
  std::string path_, dir_, tmp_;
  bool replace_;
  bool committed_ = false;
  unsigned long long dev_ = 0, ino_ = 0;
};

/// Removes temporary directories OUT.tmp.<pid>.<6 characters>/ of `path`
/// that belong to this user and whose process no longer exists (on this
/// host; a PID that is alive again, reused, keeps its directory).
void remove_stale_temporaries(const std::string& path);

}  // namespace slipbench
