// The crash-safety journal of a running study: an append-only binary file
// `<out>.journal` beside the results file, one self-checking record per
// completed run, written with a single write(2) as each run finishes. A
// `kill -9` at any moment loses at most the runs in flight (a torn last
// record fails its checksum and is ignored); `--resume` reads it back.
//
// Layout: header "SLIPJNL1", u64 study hash, u64 row size; then records
// { u64 index, row bytes, u64 FNV-1a checksum of index and row }.
//
// Hardening (issue "Hardening" 4): opening an existing journal cuts a torn
// tail back to the last whole record, so later records stay aligned; the
// writer holds an exclusive flock(2) on the file, so two runs can never feed
// one journal; and if the file is unlinked under it (the output directory
// removed mid-run) append() notices and writes the journal back from its
// still-open descriptor, so no finished run is lost.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace slipbench {

/// FNV-1a 64-bit hash (study identity, record checksums).
std::uint64_t fnv1a(const void* data, std::size_t n, std::uint64_t h = 0xcbf29ce484222325ULL);

/// The writer (and reader, for --resume) of one journal. Not thread-safe,
/// not even read_record() (const, it reads through the writer's buffer): the
/// engine serializes every call with a mutex.
class JournalWriter {
 public:
  /// Opens (creating with a header if absent) for appending and locks it.
  /// Throws IoError, or InputError if an existing journal belongs to another
  /// study or another process holds it.
  JournalWriter(const std::string& path, std::uint64_t study_hash, std::size_t row_size);
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;
  /// Appends one record, restoring the file first if it was unlinked;
  /// returns true if it had to. Throws IoError (disk full, directory gone
  /// and not re-creatable).
  bool append(long index, const unsigned char* row);
  /// If the journal's path no longer names the open file (removed, or its
  /// directory removed), re-creates the directory and writes the records
  /// back. Returns true if it had to. Throws IoError if it cannot.
  bool restore_if_unlinked();
  /// Records in the file (whole ones).
  long records() const { return records_; }
  /// Reads record `seq` (0-based) through the open descriptor, so it works
  /// even while the file is unlinked. False if absent or corrupt.
  bool read_record(long seq, long& index, unsigned char* row) const;
  /// True if the constructor created the file (no earlier journal).
  bool created() const { return created_; }

 private:
  void open_checked(std::uint64_t study_hash);
  int fd_ = -1;
  long records_ = 0;
  bool created_ = false;
  std::string path_;
  std::size_t row_size_;
  unsigned char* buf_ = nullptr;
};

/// True if a live JournalWriter (of any process) holds the journal at path.
bool journal_locked(const std::string& path);

/// Reads every valid record in order; stops at the first torn or corrupt
/// one. Returns false if the file does not exist. Throws InputError if it is
/// not a journal of this study (hash or row size differ).
bool read_journal(const std::string& path, std::uint64_t study_hash, std::size_t row_size,
                  const std::function<void(long index, const unsigned char* row)>& f);

}  // namespace slipbench
