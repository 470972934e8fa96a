// sampling.hpp's make_study: a study file compiled into a Study (its keys'
// distributions and handles, the base scenario, the checks across keys and
// the samplers' state), step by step.
#include <cmath>
#include <cstdlib>
#include <numeric>

#include "slipbench/study/sampling.hpp"
#include "study/sampling_internal.hpp"

namespace slipbench {

namespace {

using Kind = Distribution::Kind;
using sampling_detail::fail;
using sampling_detail::is_random;
using sampling_detail::kMaxTotalRuns;
using sampling_detail::uniform_below;
using text::trim;
const auto& prefix = text::where_prefix;

}  // namespace

long Study::total_runs() const {
  if (!is_grid()) return runs;
  long total = runs;
  for (const Distribution& d : dists)
    if (d.kind == Distribution::Kind::kGrid) total *= static_cast<long>(d.options.size());
  return total;
}

namespace {

/// The study.* keys: fixed values (parse_distribution rejects
/// distributions and validates the value with apply_key).
void read_study_section(const StudyFile& file, Study& st) {
  auto study_value = [&](const char* key) -> const StudyEntry* {
    const StudyEntry* e = file.find(key);
    if (e) (void)parse_distribution(key, e->value, e->where);
    return e;
  };
  if (const StudyEntry* e = study_value("study.runs"))
    st.runs = static_cast<long>(std::strtod(trim(e->value).c_str(), nullptr));
  if (const StudyEntry* e = study_value("study.seed"))
    st.seed = static_cast<std::uint64_t>(std::strtod(trim(e->value).c_str(), nullptr));
  if (const StudyEntry* e = study_value("study.sampler")) st.sampler = e->value;
  st.kind = sampler_kind(st.sampler);
  if (const StudyEntry* e = study_value("study.grid_sampler")) {
    st.grid_sampler = e->value;
    if (!st.is_grid())
      fail(e->where, "study.grid_sampler", e->value,
           "needs study.sampler = grid (it draws the replicates of every grid point; the "
           "sampler is '" +
               st.sampler + "')");
  }
  st.grid_kind = sampler_kind(st.grid_sampler);
  if (const StudyEntry* e = study_value("study.trajectories"))
    st.trajectories = static_cast<long>(std::strtod(trim(e->value).c_str(), nullptr));
  if (const StudyEntry* e = study_value("study.name")) st.name = e->value;
}

/// The scenario keys, in key-table order, compiled: each one's
/// distribution, handle and place, and the base scenario of the fixed ones.
void compile_keys(const StudyFile& file, Study& st) {
  for (const KeyInfo& k : study_keys()) {
    if (k.name.rfind("study.", 0) == 0) continue;
    const StudyEntry* e = file.find(k.name);
    if (!e) continue;
    st.keys.push_back(k.name);
    st.dists.push_back(parse_distribution(k.name, e->value, e->where));
    st.handles.push_back(key_handle(k.name));
    st.numeric.push_back(k.type != KeyType::kWord);
    st.wheres.push_back(e->where);
  }
  // The fixed keys, once: every run starts from this scenario.
  st.base.name = st.name;
  for (std::size_t j = 0; j < st.keys.size(); ++j)
    if (st.dists[j].kind == Kind::kFixed)
      apply_key(st.base, st.keys[j], st.dists[j].options.front(), st.wheres[j]);
}

/// grid() values need sampler = grid and vice versa; the total within 1e9.
void check_grid(const StudyFile& file, const Study& st) {
  const StudyEntry* sampler_entry = file.find("study.sampler");
  bool any_grid = false;
  double grid_points = 1;
  for (std::size_t j = 0; j < st.keys.size(); ++j) {
    if (st.dists[j].kind != Kind::kGrid) continue;
    any_grid = true;
    grid_points *= static_cast<double>(st.dists[j].options.size());
    if (!st.is_grid()) {
      const StudyEntry* e = file.find(st.keys[j]);
      fail(e->where, e->key, e->value,
           "grid(...) values need study.sampler = grid (the sampler is '" + st.sampler +
               "'); use choice(...) for a random pick");
    }
  }
  if (st.is_grid() && !any_grid)
    fail(sampler_entry ? sampler_entry->where : file.source, "study.sampler", st.sampler,
         "sampler = grid needs at least one key with a grid(x, y, ...) value");
  if (static_cast<double>(st.runs) * grid_points > kMaxTotalRuns) {
    const StudyEntry* e = file.find("study.runs");
    fail(e ? e->where : file.source, "study.runs", e ? e->value : std::to_string(st.runs),
         "runs x grid points = " + text::exact(static_cast<double>(st.runs) * grid_points) +
             " is too many (at most 1e9)");
  }
}

/// The fixed part must build a valid scenario (see inside).
void check_representative(const StudyFile& file, const Study& st) {
  // The fixed part must build a valid scenario. Run 0 itself is not used for
  // this check: one unlucky draw (e.g. a normal() stiffness <= 0) makes a run
  // invalid_scenario, not the study. Distribution keys take a representative
  // value instead: the first option of a grid, else the median (or another of
  // a few quantiles, of each choice option in turn) that the key accepts.
  Scenario rep;
  rep.name = st.name;
  for (std::size_t j = 0; j < st.keys.size(); ++j) {
    const std::string& key = st.keys[j];
    const Distribution& d = st.dists[j];
    const StudyEntry* e = file.find(key);
    if (d.kind == Kind::kFixed || d.kind == Kind::kGrid) {
      apply_key(rep, key, d.options.front(), e->where);
      continue;
    }
    // Quantile q of the distribution (of each choice option in turn).
    const std::size_t n = d.kind == Kind::kChoice ? d.options.size() : 1;
    bool ok = false;
    for (std::size_t k = 0; k < n && !ok; ++k)
      for (double q : {0.5, 0.25, 0.75, 0.1, 0.9, 0.01, 0.99, 0.001, 0.999}) {
        try {
          apply_key(rep, key, d.at((static_cast<double>(k) + q) / static_cast<double>(n)),
                    e->where);
          ok = true;
          break;
        } catch (const InputError&) {
        }
      }
    if (!ok)
      fail(e->where, key, e->value,
           "(almost) every value of this distribution is rejected (none of its quantiles "
           "0.001 ... 0.999 is allowed): expected " +
               find_key(key)->allowed);
  }
  finalize_scenario(rep, file.source);
}

/// The samplers' own state: Sobol shifts and Latin hypercube permutations.
void prepare_sampler(const StudyFile& file, Study& st) {
  // Sobol digital shifts, one per random key.
  if (st.point_kind() == SamplerKind::kSobol) {
    std::uint64_t d = 0;
    for (const Distribution& dist : st.dists)
      if (is_random(dist.kind))
        st.sobol_shift.push_back(Stream(stream_seed(st.seed, d++, 4)).next());
  }

  // Latin hypercube permutations, one per random key (8 bytes per run each).
  if (st.point_kind() == SamplerKind::kLhs && st.runs > 10000000) {
    const StudyEntry* e = file.find("study.runs");
    fail(e ? e->where : file.source, "study.runs", e ? e->value : std::to_string(st.runs),
         "at most 1e7 runs with sampler = lhs (its permutations are kept in memory)");
  }
  if (st.point_kind() == SamplerKind::kLhs) {
    std::uint64_t d = 0;
    for (const Distribution& dist : st.dists) {
      if (!is_random(dist.kind)) continue;
      std::vector<long> perm(static_cast<std::size_t>(st.runs));
      std::iota(perm.begin(), perm.end(), 0L);
      Stream s(stream_seed(st.seed, d, 2));
      for (long j = st.runs - 1; j >= 1; --j) {
        const auto k = static_cast<long>(uniform_below(s, static_cast<std::uint64_t>(j) + 1));
        std::swap(perm[static_cast<std::size_t>(j)], perm[static_cast<std::size_t>(k)]);
      }
      st.lhs_perm.push_back(std::move(perm));
      ++d;
    }
  }
}

}  // namespace

Study make_study(const StudyFile& file) {
  Study st;
  st.file = file;
  st.text = file.canonical_text();
  for (const StudyEntry& e : file.entries)
    if (!find_key(e.key)) throw InputError(prefix(e.where) + unknown_key(e.key));
  check_stiffness_forms(file);

  read_study_section(file, st);
  compile_keys(file, st);
  check_grid(file, st);
  check_representative(file, st);
  prepare_sampler(file, st);
  return st;
}

}  // namespace slipbench
