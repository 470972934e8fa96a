#include "util/file_safety.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "slipbench/util/error.hpp"

namespace slipbench {

namespace fs = std::filesystem;

namespace {

const char* kind_of(mode_t m) {
  if (S_ISLNK(m)) return "a symbolic link";
  if (S_ISDIR(m)) return "a directory";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISSOCK(m)) return "a socket";
  return "not a regular file";
}

std::string dir_of(const std::string& path) {
  const fs::path p(path);
  return p.has_parent_path() ? p.parent_path().string() : std::string(".");
}

std::string errno_text() {
  return std::strerror(errno);
}

}  // namespace

void check_path(const std::string& path) {
  // one_line_message (InputError) shows the NUL as \x00.
  if (path.find('\0') != std::string::npos)
    throw InputError("'" + path + "': a path may not contain a NUL byte");
}

std::string read_regular_file(const std::string& path, std::size_t max_bytes, const char* what) {
  check_path(path);
  // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) throw IoError(path + ": cannot read " + what + ": no such file");
    throw IoError(path + ": cannot read " + what + ": " + errno_text());
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw IoError(path + ": cannot read " + what + ": " + errno_text());
  if (!S_ISREG(st.st_mode))
    throw InputError(path + ": is " + kind_of(st.st_mode) + "; a " + what +
                     " must be a regular file");
  const std::string limit = std::to_string(max_bytes >> 20) + " MiB";
  if (static_cast<unsigned long long>(st.st_size) > max_bytes)
    throw InputError(path + ": " + std::to_string(st.st_size) + " bytes; a " + what +
                     " may have at most " + limit);
  std::string text;
  text.resize(static_cast<std::size_t>(st.st_size) + 1);
  std::size_t got = 0;
  for (;;) {
    if (got == text.size()) {
      // The file grew while being read: never past the limit.
      if (text.size() > max_bytes)
        throw InputError(path + ": more than " + limit + "; a " + what + " may have at most " +
                         limit);
      text.resize(std::min(max_bytes + 1, 2 * text.size()));
    }
    const ssize_t n = ::read(fd, text.data() + got, text.size() - got);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw IoError(path + ": cannot read " + what + ": " + errno_text());
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  text.resize(got);
  return text;
}

bool same_file(const std::string& a, const std::string& b) {
  // A name cut at a NUL is not the file named (check_path): no file is.
  if (a.find('\0') != std::string::npos || b.find('\0') != std::string::npos) return false;
  struct stat sa {
  }, sb{};
  return ::stat(a.c_str(), &sa) == 0 && ::stat(b.c_str(), &sb) == 0 && sa.st_dev == sb.st_dev &&
         sa.st_ino == sb.st_ino;
}

void check_output(const std::string& path, bool replace, const std::vector<std::string>& inputs) {
  if (path.empty()) throw InputError("output: empty file name");
  check_path(path);
  for (const auto& in : inputs) check_path(in);
  const std::string dir = dir_of(path);
  struct stat ds {};
  if (::stat(dir.c_str(), &ds) != 0 || !S_ISDIR(ds.st_mode))
    throw IoError(path + ": cannot write: directory '" + dir + "' does not exist");
  if (path.back() == '/') throw IoError(path + ": cannot write: is a directory");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw IoError(path + ": cannot write: directory '" + dir + "' is not writable");
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISREG(st.st_mode))
      throw IoError(path + ": cannot write: is " + kind_of(st.st_mode) +
                    " (slipbench writes and replaces only regular files)");
    for (const auto& in : inputs)
      if (same_file(path, in))
        throw InputError(path + ": is also an input of this command (" + in +
                         "); choose another output file");
    if (!replace) throw InputError(path + ": exists; use --force to replace it");
  } else if (errno != ENOENT) {
    throw IoError(path + ": cannot write: " + errno_text());
  }
}

void remove_stale_temporaries(const std::string& path) {
  const std::string dir = dir_of(path);
  const std::string prefix = fs::path(path).filename().string() + ".tmp.";
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  std::vector<std::string> stale;
  while (const dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.rfind(prefix, 0) != 0) continue;
    // <pid>.<6 characters>
    const std::string rest = name.substr(prefix.size());
    const auto dot = rest.find('.');
    if (dot == std::string::npos || dot == 0 || rest.size() - dot - 1 != 6) continue;
    long pid = 0;
    bool digits = true;
    for (std::size_t i = 0; i < dot; ++i) {
      digits = digits && std::isdigit(static_cast<unsigned char>(rest[i]));
      if (digits) pid = pid * 10 + (rest[i] - '0');
      if (pid > (1L << 30)) digits = false;
    }
    if (!digits || pid <= 0 || pid == ::getpid()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM) continue;  // still running
    const std::string full = (fs::path(dir) / name).string();
    struct stat st {};
    if (::lstat(full.c_str(), &st) != 0 || !S_ISDIR(st.st_mode) || st.st_uid != ::geteuid())
      continue;
    stale.push_back(full);
  }
  ::closedir(d);
  for (const auto& s : stale) {
    std::error_code ec;
    fs::remove_all(s, ec);  // never follows symbolic links
  }
}

AtomicOutput::AtomicOutput(const std::string& path, bool replace) : path_(path), replace_(replace) {
  check_output(path, replace);
  remove_stale_temporaries(path);
  // A private directory (mode 0700, created by mkdir, which never follows a
  // link) holds the temporary: no other user can plant, rename or replace
  // anything inside it between its creation and the rename into place.
  std::string templ = path + ".tmp." + std::to_string(::getpid()) + ".XXXXXX";
  if (!::mkdtemp(templ.data()))
    throw IoError(path + ": cannot create a temporary directory beside it: " + errno_text());
  dir_ = templ;
  tmp_ = (fs::path(dir_) / fs::path(path).filename()).string();
  const int fd = ::open(tmp_.c_str(), O_RDWR | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
  if (fd < 0) {
    const std::string why = errno_text();
    ::rmdir(dir_.c_str());
    throw IoError(path + ": cannot create a temporary file beside it: " + why);
  }
  struct stat st {};
  ::fstat(fd, &st);
  dev_ = st.st_dev;
  ino_ = st.st_ino;
  ::close(fd);
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) ::unlink(tmp_.c_str());
  ::rmdir(dir_.c_str());
}

void AtomicOutput::commit() {
  struct stat st {};
  if (::lstat(tmp_.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_dev != dev_ ||
      st.st_ino != ino_)
    throw IoError(path_ + ": the temporary file " + tmp_ + " was replaced while being written");
  if (::lstat(path_.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    throw IoError(path_ + ": cannot write: is " + kind_of(st.st_mode) +
                  " (it appeared during the run; slipbench replaces only regular files)");
  if (replace_) {
    if (::rename(tmp_.c_str(), path_.c_str()) != 0)
      throw IoError(path_ + ": cannot rename the temporary file into place: " + errno_text());
  } else if (::renameat2(AT_FDCWD, tmp_.c_str(), AT_FDCWD, path_.c_str(), RENAME_NOREPLACE) != 0) {
    if (errno == EEXIST)
      throw IoError(path_ + ": appeared during the run (another process wrote it); not replaced");
    // File systems without RENAME_NOREPLACE (EINVAL): link(2) also refuses an
    // existing target.
    if (errno != EINVAL && errno != ENOSYS)
      throw IoError(path_ + ": cannot rename the temporary file into place: " + errno_text());
    if (::link(tmp_.c_str(), path_.c_str()) != 0)
      throw IoError(path_ + ": cannot move the temporary file into place: " + errno_text());
    ::unlink(tmp_.c_str());
  }
  committed_ = true;
  ::rmdir(dir_.c_str());
}

}  // namespace slipbench
