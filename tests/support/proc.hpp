// Test support: run the slipbench binary as a child process (with optional
// resource limits, a timeout and signals), and compare results files.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "slipbench/io/results_file.hpp"

namespace slipbench::test {

/// The binary under test: SLIPBENCH_BINARY, or $SLIPBENCH_UNDER_TEST if set
/// (to run the same tests against another build, e.g. an earlier commit's,
/// and see which of them fail there).
inline std::string binary_under_test() {
  const char* e = std::getenv("SLIPBENCH_UNDER_TEST");
  return e && *e ? e : SLIPBENCH_BINARY;
}

/// How a child ended.
struct Exit {
  bool exited = false;  ///< exit() called (else killed by `signal`)
  int code = -1;
  int signal = 0;
  bool timed_out = false;
  long max_rss_kb = 0;  ///< peak resident memory of the child (getrusage)
  double seconds = 0;   ///< wall time from start to end
  bool is(int c) const { return exited && code == c; }
};

/// A running `slipbench` child: stdout and stderr go to files.
class Child {
 public:
  /// Starts SLIPBENCH_BINARY with `args`. fsize_limit >= 0 sets RLIMIT_FSIZE
  /// (bytes) in the child: writes past it fail with EFBIG, as on a full disk.
  /// `cwd`: the child's working directory ("" keeps the parent's).
  /// as_limit >= 0 sets RLIMIT_AS (bytes of address space): an allocation
  /// past it fails (std::bad_alloc) instead of taking the machine's memory.
  Child(const std::vector<std::string>& args, const std::string& out_file,
        const std::string& err_file, long fsize_limit = -1, const std::string& cwd = "",
        long as_limit = -1)
      : out_(out_file), err_(err_file) {
    std::vector<std::string> a = {binary_under_test()};
    a.insert(a.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& x : a) argv.push_back(x.data());
    argv.push_back(nullptr);
    // Everything the child needs is prepared before fork: after it only
    // async-signal-safe calls (the parent may have threads).
    const char* bin = a[0].c_str();
    start_ = std::chrono::steady_clock::now();
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
    if (pid_ == 0) {
      if (fsize_limit >= 0) {
        rlimit rl{static_cast<rlim_t>(fsize_limit), static_cast<rlim_t>(fsize_limit)};
        setrlimit(RLIMIT_FSIZE, &rl);
      }
      if (as_limit >= 0) {
        rlimit rl{static_cast<rlim_t>(as_limit), static_cast<rlim_t>(as_limit)};
        setrlimit(RLIMIT_AS, &rl);
      }
      if (!cwd.empty() && chdir(cwd.c_str()) != 0) _exit(126);
      const int o = open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(o, 1);
      dup2(e, 2);
      execv(bin, argv.data());
      _exit(127);
    }
  }
  /// A child still running (a test that failed early) is killed and reaped.
  ~Child() {
    if (running()) {
      ::kill(pid_, SIGKILL);
      int st = 0;
      waitpid(pid_, &st, 0);
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  pid_t pid() const { return pid_; }
  /// True while the child has not ended (reaps it if it has).
  bool running() {
    if (done_) return false;
    int st = 0;
    rusage ru{};
    if (wait4(pid_, &st, WNOHANG, &ru) == pid_) {
      record(st, ru);
      return false;
    }
    return true;
  }
  void signal(int sig) { ::kill(pid_, sig); }
  /// Waits for the end; after `timeout_s` kills it and reports timed_out.
  Exit wait(double timeout_s = 120) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (running()) {
      if (std::chrono::steady_clock::now() > end) {
        ::kill(pid_, SIGKILL);
        int st = 0;
        rusage ru{};
        wait4(pid_, &st, 0, &ru);
        record(st, ru);
        exit_.timed_out = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return exit_;
  }
  std::string out() const { return slurp(out_); }
  std::string err() const { return slurp(err_); }
  static std::string slurp(const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), {}};
  }

 private:
  void record(int st, const rusage& ru) {
    done_ = true;
    exit_.max_rss_kb = ru.ru_maxrss;
    exit_.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    exit_.exited = WIFEXITED(st);
    exit_.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    exit_.signal = WIFSIGNALED(st) ? WTERMSIG(st) : 0;
  }
  pid_t pid_ = -1;
  std::chrono::steady_clock::time_point start_;
  bool done_ = false;
  Exit exit_;
  std::string out_, err_;
};

/// Runs to the end; returns how it ended, stdout and stderr.
inline Exit run_child(const std::vector<std::string>& args, const std::string& dir,
                      std::string* out = nullptr, std::string* err = nullptr, long fsize_limit = -1,
                      double timeout_s = 300, const std::string& cwd = "") {
  Child c(args, dir + "/child.out", dir + "/child.err", fsize_limit, cwd);
  const Exit e = c.wait(timeout_s);
  if (out) *out = c.out();
  if (err) *err = c.err();
  return e;
}

/// All /runs rows with the timing fields zeroed, in row order.
inline std::vector<std::string> rows_without_timing(const std::string& path) {
  ResultsReader r(path);
  std::vector<unsigned char> buf;
  r.read(0, r.rows(), buf);
  const RowSchema& s = r.schema();
  std::vector<std::string> out;
  for (long i = 0; i < r.rows(); ++i) {
    std::string row(reinterpret_cast<const char*>(buf.data() + i * s.row_size()), s.row_size());
    for (const RowField& f : s.fields())
      if (RowSchema::is_timing(f.name)) std::memset(row.data() + f.offset, 0, f.size);
    out.push_back(row);
  }
  return out;
}

}  // namespace slipbench::test
