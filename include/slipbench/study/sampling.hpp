// Studies: distributions over study keys, samplers, and the map
// run index → Scenario.
//
// Value syntax (docs/INTERFACE.md):
//   0.05                          fixed
//   uniform(a, b)  loguniform(a, b)  normal(mu, sigma)  truncnormal(mu, sigma, a, b)
//   choice(x, y, ...)             numbers or words, equally likely
//   grid(x, y, ...)               with study.sampler = grid: the Cartesian product of
//                                 all grid keys, each point repeated study.runs times;
//                                 replicate j of every grid point sees the same values
//                                 of the random keys (common random numbers)
//
// Samplers (study.sampler): random (each run's own stream), sobol (Boost.Random's
// Sobol sequence, one dimension per random key in key-table order, point i for run i),
// lhs (Latin hypercube over study.runs strata per random key, permutations from the
// study seed), grid (see above; replicate j draws point j of study.grid_sampler:
// random (default), sobol or lhs, over study.runs points).
//
// Reproducibility contract: scenario_for(study, i) is a pure function of the study
// text, the seed and i: it never depends on other runs, thread count, shard or resume.
// Each run draws from its own stream, seeded by stream_seed(seed, j, salt) (rng.hpp),
// j = the run's replicate: i, or i mod runs for sampler = grid. (Results format 3
// and older seeded grid runs by i, so grid points did not share draws; a Study
// read from such a file keeps that: paired_grid = false.)
//
// Thread-safety: a Study is a plain value; scenario_at, sampler_point and
// scenario_for only read it and may be called concurrently on one Study
// (the engine's workers do). Errors: InputError (scenario.hpp).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "slipbench/study/scenario.hpp"
#include "slipbench/study/study_file.hpp"

namespace slipbench {

/// A parsed value: fixed or a distribution.
struct Distribution {
  enum class Kind { kFixed, kUniform, kLogUniform, kNormal, kTruncNormal, kChoice, kGrid };
  Kind kind = Kind::kFixed;
  std::vector<double> params;        ///< a, b / mu, sigma / mu, sigma, a, b
  std::vector<std::string> options;  ///< choice/grid alternatives (text), or the fixed text
  /// choice: per option, its mixture component parsed once by
  /// parse_distribution (choice(0, loguniform(1e-9, 1e-2))), or kFixed for a
  /// plain number or word. Empty for other kinds; a choice made by hand
  /// without it draws its options as plain texts.
  std::vector<Distribution> nested;
  /// For a numeric key (real, int, bool): the number of the fixed value, or
  /// of each choice/grid option (NaN for a mixture component), parsed once
  /// by parse_distribution (key_number). Empty for a word key.
  std::vector<double> numbers;
  /// Inverse CDF: the value (as text, ready for apply_key) at quantile u ∈ [0, 1).
  /// For choice/grid, option floor(u·n).
  std::string at(double u) const;
  /// The same value as a number, for a numeric key (no text: the typed
  /// scenario map). Bit for bit the number at(u)'s text reads back as.
  double value(double u) const;
  /// The option at quantile u of a word key's fixed value, choice or grid.
  const std::string& word(double u) const;
};

/// Parses `text` as the value of `key`. Throws InputError naming where, key and value
/// (unknown distribution name, wrong arity, non-numeric or non-finite parameter,
/// a >= b, sigma <= 0, loguniform with a <= 0, empty choice, a choice option that
/// apply_key would reject for this key).
Distribution parse_distribution(const std::string& key, const std::string& text,
                                const std::string& where);

/// study.sampler / study.grid_sampler, parsed once by make_study: the code
/// that draws a run dispatches on these, never on the words.
enum class SamplerKind { kRandom, kSobol, kLhs, kGrid };
/// The kind of a sampler word ("random", "sobol", "lhs", "grid"); throws
/// std::invalid_argument for any other (the study layer has refused it).
SamplerKind sampler_kind(const std::string& word);

/// A study ready to produce scenarios.
struct Study {
  StudyFile file;    ///< entries after --set overrides
  std::string text;  ///< canonical study text (file.canonical_text())
  std::string name = study_defaults::kName;
  long runs = study_defaults::kRuns;  ///< study.runs (per grid point for sampler = grid)
  std::uint64_t seed = study_defaults::kSeed;
  std::string sampler = study_defaults::kSampler;
  /// sampler = grid: the sampler of the replicates (random, sobol, lhs).
  std::string grid_sampler = study_defaults::kGridSampler;
  /// Grid replicates share their draws (results format 4); false for a study
  /// read from an older results file, whose grid runs drew by run index.
  bool paired_grid = true;
  /// sampler and grid_sampler as kinds (make_study sets them from the words).
  SamplerKind kind = SamplerKind::kRandom, grid_kind = SamplerKind::kRandom;
  bool is_grid() const { return kind == SamplerKind::kGrid; }
  /// The sampler that draws the points: grid_sampler for grid, else sampler.
  const std::string& point_sampler() const { return is_grid() ? grid_sampler : sampler; }
  SamplerKind point_kind() const { return is_grid() ? grid_kind : kind; }
  /// Run i's replicate: i mod runs for a (paired) grid, else i.
  long replicate_of(long i) const;
  long trajectories = study_defaults::kTrajectories;
  std::vector<std::string> keys;    ///< all scenario keys that are set, in key-table order
  std::vector<Distribution> dists;  ///< parallel to keys
  /// The compiled scenario map (make_study), parallel to keys: each key's
  /// handle, whether it is numeric, and where the file set it (for
  /// messages). scenario_at sets the random and grid keys through these,
  /// with no name lookup and no number as text.
  std::vector<KeyHandle> handles;
  std::vector<char> numeric;
  std::vector<std::string> wheres;
  /// The scenario of the fixed keys (applied once, in key order: every key
  /// sets its own fields only), which every run starts from.
  Scenario base;
  /// sampler = lhs: for the d-th random key (uniform, loguniform, normal, truncnormal,
  /// choice; key order), a permutation of {0, ..., runs-1} drawn by make_study from the
  /// seed (Fisher-Yates on Stream(stream_seed(seed, d, 2))). Empty for other samplers.
  std::vector<std::vector<long>> lhs_perm;
  /// sampler = sobol: for the d-th random key, a 64-bit digital shift drawn by make_study
  /// from the seed (Stream(stream_seed(seed, d, 4)).next()). Run i takes point i of the
  /// Sobol sequence in its usual indexing (point 0 is the origin; Boost's engine starts
  /// at point 1), XORed with the shift: the first 2^m runs stay one per interval
  /// [j/2^m, (j+1)/2^m) of every coordinate, and no run sits at the origin (u = 0).
  std::vector<std::uint64_t> sobol_shift;
  long total_runs() const;  ///< runs × product of grid sizes
  /// The random keys (uniform, loguniform, normal, truncnormal, choice), in
  /// key order: the dimensions of the unit cube that scenario_at maps.
  std::vector<std::string> random_keys() const;
  std::size_t dimensions() const;
};

/// Validates and prepares a study (all distributions parsed; sampler/grid
/// consistency: grid() values need sampler = grid and vice versa; runs ≥ 1;
/// the fixed scenario part passes finalize_scenario). Throws InputError.
Study make_study(const StudyFile& file);

/// The scenario map shared by every strategy: the point u of the unit cube
/// [0, 1)^dimensions() (one coordinate per random key, in key order) gives
/// each random key its value through the distribution's quantile function
/// (Distribution::at: a choice key takes option floor(u·n), a continuous
/// option of it the rescaled rest); fixed keys keep their value, grid keys
/// take grid point i / runs; `i` also seeds the run's own stream (a random
/// spline). Pure function. Throws InputError only for values a distribution
/// can produce but the key rejects (e.g. a normal() draw of a stiffness ≤ 0):
/// the runner records those runs as invalid_scenario. Requires u.size() ==
/// study.dimensions() (std::logic_error otherwise) and i ≥ 0; i may exceed
/// total_runs() (a search's evaluations are numbered by its budget) except
/// with sampler = grid, where i / runs picks the grid point.
Scenario scenario_at(const Study& study, long i, const std::vector<double>& u);

/// The fixed samplers' point of run i (0 ≤ i < total_runs()): random and
/// grid draw u from run i's own stream, sobol and lhs as described above.
std::vector<double> sampler_point(const Study& study, long i);

/// scenario_at(study, i, sampler_point(study, i)): run i of a sampled study.
Scenario scenario_for(const Study& study, long i);

}  // namespace slipbench
