#include "slipbench/io/journal.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

#include "slipbench/study/scenario.hpp"

namespace slipbench {

namespace {
constexpr char kMagic[8] = {'S', 'L', 'I', 'P', 'J', 'N', 'L', '1'};
constexpr std::size_t kHeader = 24;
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
  bool exists = access(path.c_str(), F_OK) == 0;
  if (exists) {
    // Validates the header (throws on a foreign journal).
    read_journal(path, study_hash, row_size, [](long, const unsigned char*) {});
  }
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw IoError(path + ": cannot open journal: " + std::strerror(errno));
  if (!exists) {
    unsigned char h[kHeader];
    std::memcpy(h, kMagic, 8);
    const std::uint64_t rs = row_size;
    std::memcpy(h + 8, &study_hash, 8);
    std::memcpy(h + 16, &rs, 8);
    if (::write(fd_, h, kHeader) != static_cast<ssize_t>(kHeader))
      throw IoError(path + ": cannot write journal: " + std::strerror(errno));
  }
  buf_ = new unsigned char[row_size + 16];
}

JournalWriter::~JournalWriter() {
  if (fd_ >= 0) ::close(fd_);
  delete[] buf_;
}

void JournalWriter::append(long index, const unsigned char* row) {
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
    throw IoError(path_ + ": cannot write journal (disk full or removed?): " +
                  std::strerror(w < 0 ? errno : ENOSPC));
}

bool read_journal(const std::string& path, std::uint64_t study_hash, std::size_t row_size,
                  const std::function<void(long, const unsigned char*)>& f) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  unsigned char h[kHeader];
  if (!in.read(reinterpret_cast<char*>(h), kHeader) || std::memcmp(h, kMagic, 8) != 0)
    throw InputError(path + ": not a slipbench journal");
  std::uint64_t sh, rs;
  std::memcpy(&sh, h + 8, 8);
  std::memcpy(&rs, h + 16, 8);
  if (sh != study_hash)
    throw InputError(path + ": journal of a different study (or seed); remove it or use --force");
  if (rs != row_size) throw InputError(path + ": journal of another slipbench version");
  std::vector<unsigned char> rec(row_size + 16);
  while (in.read(reinterpret_cast<char*>(rec.data()), static_cast<std::streamsize>(rec.size()))) {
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
