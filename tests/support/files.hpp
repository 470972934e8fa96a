// Test support for the hardening tests: scratch directories, small files and
// the checks every refusal must pass (one "slipbench: " line on stderr).
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <string>
#include <thread>

#include "proc.hpp"

namespace slipbench::test {

/// Built with AddressSanitizer (make test-sanitize): fewer trials, more memory.
#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kSanitized = true;
#else
inline constexpr bool kSanitized = false;
#endif

/// An empty directory `<TempDir>/<prefix><name>`, made afresh.
inline std::string fresh_dir(const std::string& prefix, const std::string& name) {
  const std::string d = testing::TempDir() + "/" + prefix + name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

inline std::string write_file(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

inline std::string bytes(const std::string& path) {
  return Child::slurp(path);
}

/// The command ran its runs (exit 1: some runs not ok).
inline bool ran(const Exit& e) {
  return e.is(0) || e.is(1);
}

inline int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

/// A one-line "slipbench: ..." message.
inline ::testing::AssertionResult one_line_error(const std::string& err) {
  if (lines(err) == 1 && err.rfind("slipbench: ", 0) == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "stderr is not one 'slipbench: ' line: [" << err << "]";
}

/// Files in a directory (names).
inline std::set<std::string> listing(const std::string& dir) {
  std::set<std::string> s;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    s.insert(e.path().filename().string());
  return s;
}

/// Starts `args` (a command with --resume) again and again, each time killing
/// it with SIGKILL at a uniform random moment of [0, w) seconds, until one
/// start completes (exit 0). w starts at `window` and grows by 15 % per start:
/// a start must finish its fixed costs (start-up, replay, final assembly)
/// before the kill, and on a loaded machine those can exceed a window
/// measured on an idle one (CI ran 40 starts of a falsify chain without one
/// completing). Returns the number of kills survived; a completion with
/// another status or more than `max_starts` starts fails the calling test.
inline int kill_until_done(const std::vector<std::string>& args, const std::string& dir,
                           double window, std::mt19937_64& g, int max_starts = 40) {
  int kills = 0;
  for (int start = 0;; ++start) {
    if (start >= max_starts) {
      ADD_FAILURE() << "never completed in " << max_starts << " starts";
      return kills;
    }
    Child c(args, dir + "/o", dir + "/e");
    const double w = window * std::pow(1.15, start);
    const double at = std::uniform_real_distribution<double>(0, w)(g);
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(at);
    while (c.running() && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    if (c.running()) {
      c.signal(SIGKILL);
      if (c.wait().signal == SIGKILL) {
        ++kills;
        continue;
      }
    }
    const Exit e = c.wait();
    EXPECT_TRUE(e.is(0)) << "exit " << e.code << ": " << c.err();
    return kills;
  }
}

}  // namespace slipbench::test
