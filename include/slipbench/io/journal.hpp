// The crash-safety journal of a running study: an append-only binary file
// `<out>.journal` beside the results file, one self-checking record per
// completed run, written with a single write(2) as each run finishes. A
// `kill -9` at any moment loses at most the runs in flight (a torn last
// record fails its checksum and is ignored); `--resume` reads it back.
//
// Layout: header "SLIPJNL1", u64 study hash, u64 row size; then records
// { u64 index, row bytes, u64 FNV-1a checksum of index and row }.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace slipbench {

/// FNV-1a 64-bit hash (study identity, record checksums).
std::uint64_t fnv1a(const void* data, std::size_t n, std::uint64_t h = 0xcbf29ce484222325ULL);

class JournalWriter {
 public:
  /// Opens (creating with a header if absent) for appending. Throws IoError,
  /// or InputError if an existing journal belongs to another study.
  JournalWriter(const std::string& path, std::uint64_t study_hash, std::size_t row_size);
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;
  /// Appends one record. Throws IoError (disk full, directory gone).
  void append(long index, const unsigned char* row);

 private:
  int fd_ = -1;
  std::string path_;
  std::size_t row_size_;
  unsigned char* buf_ = nullptr;
};

/// Reads every valid record in order; stops at the first torn or corrupt
/// one. Returns false if the file does not exist. Throws InputError if it is
/// not a journal of this study (hash or row size differ).
bool read_journal(const std::string& path, std::uint64_t study_hash, std::size_t row_size,
                  const std::function<void(long index, const unsigned char* row)>& f);

}  // namespace slipbench
