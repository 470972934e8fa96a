// What the two halves of the study layer's sampling share
// (src/study/sampling.cpp: distributions, samplers, scenario_at;
// src/study/make_study.cpp: a study file compiled into a Study).
#pragma once

#include <cstdint>
#include <string>

#include "slipbench/study/sampling.hpp"
#include "slipbench/util/rng.hpp"
#include "util/text.hpp"

namespace slipbench::sampling_detail {

// Largest run count (and grid total) accepted: exactly representable in a double.
// Bounded so that a typo cannot make the runner allocate without bound (its
// per-run bookkeeping is a bit and a few words per run).
inline constexpr double kMaxTotalRuns = 1e9;

[[noreturn]] inline void fail(const std::string& where, const std::string& key,
                              const std::string& text, const std::string& what) {
  throw InputError(text::where_prefix(where) + "key '" + key + "' = '" + text + "': " + what);
}

/// A kind that takes a coordinate of the unit cube (not fixed, not grid).
inline bool is_random(Distribution::Kind k) {
  return k != Distribution::Kind::kFixed && k != Distribution::Kind::kGrid;
}

/// Unbiased integer in [0, bound) from the stream (rejection of the short top range).
inline std::uint64_t uniform_below(Stream& s, std::uint64_t bound) {
  const std::uint64_t threshold = (0 - bound) % bound;  // 2^64 mod bound
  while (true) {
    const std::uint64_t r = s.next();
    if (r >= threshold) return r % bound;
  }
}

}  // namespace slipbench::sampling_detail
