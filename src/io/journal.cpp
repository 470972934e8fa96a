#include "io/journal.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include "slipbench/study/scenario.hpp"
#include "util/file_safety.hpp"

namespace slipbench {

namespace {
constexpr char kMagic[8] = {'S', 'L', 'I', 'P', 'J', 'N', 'L', '1'};
constexpr std::size_t kHeader = 24;

/// Refuses (InputError) an open journal that is not a regular file with one
/// link: only such a file can be one this program created.
void check_regular(int fd, const std::string& path) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw IoError(path + ": cannot stat journal: " + std::strerror(errno));
  if (!S_ISREG(st.st_mode))
    throw InputError(path + ": not a regular file; a journal must be a regular file (remove it)");
  if (st.st_nlink != 1)
    throw InputError(path + ": has " + std::to_string(st.st_nlink) +
                     " hard links; a journal of slipbench has one (remove it)");
}

void header_bytes(unsigned char* h, std::uint64_t study_hash, std::size_t row_size) {
  std::memcpy(h, kMagic, 8);
  const std::uint64_t rs = row_size;
  std::memcpy(h + 8, &study_hash, 8);
  std::memcpy(h + 16, &rs, 8);
}
}  // namespace

std::uint64_t fnv1a(const void* data, std::size_t n, std::uint64_t h) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

JournalWriter::JournalWriter(const std::string& path, std::uint64_t study_hash,
                             std::size_t row_size)
    : path_(path), row_size_(row_size) {
  check_path(path);  // a name cut at a NUL would be another file's
  // Never through a symbolic link (O_NOFOLLOW: a link planted at OUT.journal
  // is refused, not written through) and only a regular file of ours: a
  // FIFO, a device or a hard link to another file is refused before anything
  // is written. A new journal is created exclusively.
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_EXCL | O_APPEND | O_NOFOLLOW | O_CLOEXEC, 0644);
  created_ = fd_ >= 0;
  if (fd_ < 0 && errno == EEXIST)
    fd_ = ::open(path.c_str(), O_RDWR | O_APPEND | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    if (errno == ELOOP)
      throw InputError(path + ": is a symbolic link; a journal must be a regular file (remove it)");
    throw IoError(path + ": cannot open journal: " + std::strerror(errno));
  }
  buf_ = new unsigned char[row_size + 16];
  try {
    check_regular(fd_, path_);
    open_checked(study_hash);
  } catch (...) {
    // Nothing is left behind by a refused start: no descriptor, no lock,
    // no empty journal of ours.
    ::close(fd_);
    fd_ = -1;
    delete[] buf_;
    buf_ = nullptr;
    if (created_) ::unlink(path.c_str());
    throw;
  }
}

void JournalWriter::open_checked(std::uint64_t study_hash) {
  // Two runs appending to one journal would interleave two studies' work.
  // Only EWOULDBLOCK means another holder; a file system without flock
  // (ENOSYS, ENOLCK, EOPNOTSUPP: e.g. Lustre without -o flock) runs unlocked.
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK)
    throw InputError(path_ + ": another slipbench run is writing this journal (locked)");
  struct stat st {};
  if (::fstat(fd_, &st) != 0) throw IoError(path_ + ": cannot stat journal");
  const std::size_t rec = row_size_ + 16;
  if (st.st_size >= static_cast<off_t>(kHeader)) {
    // Validates the header (throws on a foreign journal) and counts the whole
    // records; a torn tail (kill -9 or disk full mid-write) is cut off so
    // that the next record starts on a record boundary.
    read_journal(path_, study_hash, row_size_, [&](long, const unsigned char*) { ++records_; });
    const off_t keep = static_cast<off_t>(kHeader + records_ * rec);
    if (st.st_size != keep && ::ftruncate(fd_, keep) != 0)
      throw IoError(path_ + ": cannot cut the journal's torn tail: " + std::strerror(errno));
  } else {
    // New, or killed before its header was whole: then what is there must
    // be the start of our header (a short foreign file is never truncated).
    unsigned char h[kHeader];
    header_bytes(h, study_hash, row_size_);
    if (st.st_size != 0) {
      unsigned char have[kHeader];
      const ssize_t n = ::pread(fd_, have, static_cast<std::size_t>(st.st_size), 0);
      if (n != st.st_size || std::memcmp(have, h, static_cast<std::size_t>(n)) != 0)
        throw InputError(path_ + ": not a slipbench journal of this study (" +
                         std::to_string(st.st_size) + " bytes); remove it or use --force");
      if (::ftruncate(fd_, 0) != 0)
        throw IoError(path_ + ": cannot reset journal: " + std::strerror(errno));
    }
    if (::write(fd_, h, kHeader) != static_cast<ssize_t>(kHeader))
      throw IoError(path_ + ": cannot write journal: " + std::strerror(errno));
  }
}

bool JournalWriter::read_record(long seq, long& index, unsigned char* row) const {
  const std::size_t n = row_size_ + 16;
  const off_t off = static_cast<off_t>(kHeader + static_cast<std::size_t>(seq) * n);
  if (seq < 0 || seq >= records_ || ::pread(fd_, buf_, n, off) != static_cast<ssize_t>(n))
    return false;
  std::uint64_t sum;
  std::memcpy(&sum, buf_ + 8 + row_size_, 8);
  if (sum != fnv1a(buf_, 8 + row_size_)) return false;
  std::int64_t ix;
  std::memcpy(&ix, buf_, 8);
  index = static_cast<long>(ix);
  std::memcpy(row, buf_ + 8, row_size_);
  return true;
}

JournalWriter::~JournalWriter() {
  if (fd_ >= 0) ::close(fd_);
  delete[] buf_;
}

bool journal_locked(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return false;
  const bool locked = ::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  return locked;
}

bool JournalWriter::restore_if_unlinked() {
  struct stat mine {
  }, there{};
  if (::fstat(fd_, &mine) != 0) throw IoError(path_ + ": cannot stat journal");
  if (::lstat(path_.c_str(), &there) == 0) {
    if (there.st_dev == mine.st_dev && there.st_ino == mine.st_ino) return false;
    throw IoError(path_ + ": the journal was replaced by another file during the run");
  }
  // Unlinked (rm, or its directory removed): the open descriptor still holds
  // every record; write them back under the same name.
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path dir = fs::path(path_).parent_path();
  if (!dir.empty()) fs::create_directories(dir, ec);
  const int nfd =
      ::open(path_.c_str(), O_RDWR | O_CREAT | O_EXCL | O_APPEND | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (nfd < 0)
    throw IoError(path_ + ": the journal was removed during the run and cannot be re-created: " +
                  std::strerror(errno));
  const off_t size = static_cast<off_t>(kHeader + records_ * (row_size_ + 16));
  std::vector<unsigned char> block(1 << 16);
  for (off_t off = 0; off < size;) {
    const ssize_t n = ::pread(fd_, block.data(),
                              static_cast<std::size_t>(std::min<off_t>(size - off, 1 << 16)), off);
    if (n <= 0 || ::write(nfd, block.data(), static_cast<std::size_t>(n)) != n) {
      ::close(nfd);
      throw IoError(path_ + ": the journal was removed during the run; writing it back failed: " +
                    std::strerror(errno));
    }
    off += n;
  }
  ::flock(nfd, LOCK_EX | LOCK_NB);
  ::close(fd_);
  fd_ = nfd;
  return true;
}

bool JournalWriter::append(long index, const unsigned char* row) {
  const bool restored = restore_if_unlinked();
  const std::int64_t ix = index;
  std::memcpy(buf_, &ix, 8);
  std::memcpy(buf_ + 8, row, row_size_);
  const std::uint64_t sum = fnv1a(buf_, 8 + row_size_);
  std::memcpy(buf_ + 8 + row_size_, &sum, 8);
  const std::size_t n = row_size_ + 16;
  // One write(2) per record: a kill leaves whole records, or a torn last one
  // that the checksum rejects.
  const ssize_t w = ::write(fd_, buf_, n);
  if (w != static_cast<ssize_t>(n))
    throw IoError(path_ +
                  ": cannot write journal (disk full?): " + std::strerror(w < 0 ? errno : ENOSPC));
  ++records_;
  return restored;
}

bool read_journal(const std::string& path, std::uint64_t study_hash, std::size_t row_size,
                  const std::function<void(long, const unsigned char*)>& f) {
  check_path(path);
  const int fd = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return false;
    if (errno == ELOOP)
      throw InputError(path + ": is a symbolic link; a journal must be a regular file (remove it)");
    throw IoError(path + ": cannot read journal: " + std::strerror(errno));
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  check_regular(fd, path);
  // Whole reads of exactly n bytes (or fewer at the end of the file).
  auto read_full = [&](unsigned char* p, std::size_t n) -> std::size_t {
    std::size_t got = 0;
    while (got < n) {
      const ssize_t r = ::read(fd, p + got, n - got);
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) throw IoError(path + ": cannot read journal: " + std::strerror(errno));
      if (r == 0) break;
      got += static_cast<std::size_t>(r);
    }
    return got;
  };
  unsigned char h[kHeader];
  if (read_full(h, kHeader) != kHeader || std::memcmp(h, kMagic, 8) != 0)
    throw InputError(path + ": not a slipbench journal");
  std::uint64_t sh, rs;
  std::memcpy(&sh, h + 8, 8);
  std::memcpy(&rs, h + 16, 8);
  if (sh != study_hash)
    throw InputError(path + ": journal of a different study (or seed); remove it or use --force");
  if (rs != row_size) throw InputError(path + ": journal of another slipbench version");
  std::vector<unsigned char> rec(row_size + 16);
  while (read_full(rec.data(), rec.size()) == rec.size()) {
    std::uint64_t sum;
    std::memcpy(&sum, rec.data() + 8 + row_size, 8);
    if (sum != fnv1a(rec.data(), 8 + row_size)) break;
    std::int64_t ix;
    std::memcpy(&ix, rec.data(), 8);
    f(static_cast<long>(ix), rec.data() + 8);
  }
  return true;
}

}  // namespace slipbench
