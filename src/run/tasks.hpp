#pragma once
// Internal: the one way the engine runs work on a TBB arena, so that
// ThreadSanitizer (make test-tsan) sees the hand-offs that libtbb makes.
//
// Why: libtbb is not built with -fsanitize=thread, so TSan cannot see the
// synchronisation inside TBB's scheduler (task spawn, work stealing, the
// wait). Without help every read a task makes of data the spawning thread
// wrote would be reported as a race. The hand-offs are stated here instead:
// the spawning thread releases `start` before it spawns and each task
// acquires it first; each task releases `done` last and the spawning thread
// acquires it after the wait. Tasks never acquire each other's releases, so
// a race between two tasks is still reported. What remains unseen is TBB's
// own bookkeeping (the task object and its allocator), which
// tests/tsan.supp suppresses by the task constructor's frame only.
// In other builds the annotations compile to nothing.

#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <cstddef>

#if defined(__SANITIZE_THREAD__)
#include <sanitizer/tsan_interface.h>
#endif

namespace slipbench::tasks {

inline void tsan_release([[maybe_unused]] void* sync) {
#if defined(__SANITIZE_THREAD__)
  __tsan_release(sync);
#endif
}

inline void tsan_acquire([[maybe_unused]] void* sync) {
#if defined(__SANITIZE_THREAD__)
  __tsan_acquire(sync);
#endif
}

/// Runs body(k) for k = 0 .. n-1 as tasks on `arena` and returns when all
/// are done. body must be safe to call concurrently for different k; an
/// exception escaping a body is rethrown here (TBB's task_group rule).
template <class Body>
void run_tasks(tbb::task_arena& arena, std::size_t n, const Body& body) {
  char start = 0, done = 0;  // TSan sync addresses only; never read
  arena.execute([&] {
    tbb::task_group g;
    tsan_release(&start);
    for (std::size_t k = 0; k < n; ++k)
      g.run([&body, &start, &done, k] {
        tsan_acquire(&start);
        body(k);
        tsan_release(&done);
      });
    g.wait();
    tsan_acquire(&done);
  });
}

}  // namespace slipbench::tasks
