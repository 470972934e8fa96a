// The engine's task runner (src/run/tasks.hpp). In every build: each index
// runs once and exceptions reach the caller. Under ThreadSanitizer
// (make test-tsan) also that the annotations and tests/tsan.supp hide only
// TBB's hand-off: data the caller wrote before is read by the tasks and
// data the tasks wrote is read by the caller without a report, while a
// real race between two tasks is still reported (a death test: TSan's
// halt_on_error exits the child with its exit code).
#include "run/tasks.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using slipbench::tasks::run_tasks;

namespace {

// Holds each task until `n` tasks have started (or a second has passed), so
// that the tasks of the race test run on different threads at once.
void meet(std::atomic<int>& started, int n) {
  started.fetch_add(1);
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(1);
  while (started.load() < n && std::chrono::steady_clock::now() < until) std::this_thread::yield();
}

}  // namespace

TEST(Tasks, EachIndexRunsOnceAndTheCallerSeesTheResults) {
  tbb::task_arena arena(2);
  // A first round starts the worker threads: a thread's creation orders
  // what its creator wrote before it, which would hide a missing
  // annotation from the rounds after (the engine's runs happen there).
  std::atomic<int> started{0};
  run_tasks(arena, 2, [&](std::size_t) { meet(started, 2); });
  for (int round = 0; round < 3; ++round) {
    std::vector<long> in(64), out(64, -1);
    for (std::size_t k = 0; k < in.size(); ++k) in[k] = static_cast<long>(k * k) + round;
    std::atomic<int> met{0};
    run_tasks(arena, in.size(), [&](std::size_t k) {
      if (k < 2) meet(met, 2);  // two threads take part in the round
      out[k] = in[k] + 1;
    });
    for (std::size_t k = 0; k < in.size(); ++k)
      EXPECT_EQ(out[k], static_cast<long>(k * k) + round + 1);
  }
}

TEST(Tasks, AnExceptionReachesTheCaller) {
  tbb::task_arena arena(2);
  EXPECT_THROW(run_tasks(arena, 4,
                         [](std::size_t k) {
                           if (k == 2) throw std::runtime_error("task 2");
                         }),
               std::runtime_error);
}

#if defined(__SANITIZE_THREAD__)
// The child's report to its stderr, where EXPECT_DEATH reads it (make
// test-tsan sends reports to files, which would fail the target). The
// threadsafe style re-executes this binary, which reads TSAN_OPTIONS anew;
// a later flag overrides an earlier one.
void reports_to_stderr() {
  const char* o = std::getenv("TSAN_OPTIONS");
  const std::string opts = std::string(o ? o : "") + ":log_path=stderr";
  setenv("TSAN_OPTIONS", opts.c_str(), 1);
  GTEST_FLAG_SET(death_test_style, "threadsafe");
}

TEST(TasksTsanDeathTest, ARaceBetweenTwoTasksIsReported) {
  reports_to_stderr();
  EXPECT_DEATH(
      {
        tbb::task_arena arena(2);
        std::atomic<int> started{0};
        long shared = 0;
        run_tasks(arena, 2, [&](std::size_t k) {
          meet(started, 2);
          shared += static_cast<long>(k) + 1;  // unsynchronised: a race
        });
        std::printf("%ld\n", shared);
      },
      "ThreadSanitizer: data race");
}

TEST(TasksTsanDeathTest, TheSameWorkWithoutTheRaceIsNotReported) {
  reports_to_stderr();
  // The control for the test above: same tasks, the sum taken atomically;
  // the child must exit normally (no report), so EXPECT_EXIT sees status 0.
  EXPECT_EXIT(
      {
        tbb::task_arena arena(2);
        std::atomic<int> started{0};
        std::atomic<long> shared{0};
        run_tasks(arena, 2, [&](std::size_t k) {
          meet(started, 2);
          shared += static_cast<long>(k) + 1;
        });
        std::exit(shared.load() == 3 ? 0 : 1);
      },
      testing::ExitedWithCode(0), "");
}
#else
TEST(TasksTsanDeathTest, OnlyUnderThreadSanitizer) {
  GTEST_SKIP() << "the race tests need make test-tsan";
}
#endif
