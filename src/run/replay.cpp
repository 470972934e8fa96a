// replay.hpp: replay, merge and the study of a results file.
#include "slipbench/run/replay.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include "io/results_file_internal.hpp"
#include "run/engine.hpp"
#include "slipbench/io/trajectory_file.hpp"
#include "util/file_safety.hpp"
#include "util/numerics_version.hpp"

namespace slipbench {

Study study_from_results(const ResultsReader& r, const std::string& path) {
  StudyFile f = parse_study_text(r.meta().study_text, path + ":/study");
  // Files computed before 0.4 used the finite-difference Jacobian (then the
  // only method): replay them so.
  if (!f.find("sim.jacobian") && computed_with_fd_before_0_4(r))
    f.set("sim.jacobian", "fd", path + ": written before slipbench 0.4");
  // Defaults that changed: a file written before `since` whose study does
  // not name `key` was computed with `was`; replay it so.
  struct ChangedDefault {
    const char *key, *was, *since;
  };
  static constexpr ChangedDefault kChanged[] = {
      // Before 0.8 a rigid hold interval was integrated (docs/MODEL.md 6a.4).
      {"sim.rigid_hold", "integrate", "0.8"},
      // Before 0.11 the default integrator was RODAS4P (still `rosenbrock`),
      // Rodas5P since (docs/MODEL.md 6a.3).
      {"sim.integrator", "rosenbrock", "0.11"},
      // Before 0.12 the error test covered the algebraic rows at ε = 0
      // (docs/MODEL.md 6a.3).
      {"sim.error_test", "all", "0.12"},
  };
  for (const ChangedDefault& c : kChanged)
    if (!f.find(c.key) && version_number(r.meta().version) < version_number(c.since))
      f.set(c.key, c.was, path + ": written before slipbench " + c.since);
  Study s = make_study(f);
  // Grid runs of results format 3 and older drew by run index (sampling.hpp).
  s.paired_grid = r.meta().format_version >= 4;
  if (s.seed != r.meta().seed)
    throw InputError(path + ": /study seed " + std::to_string(s.seed) +
                     " differs from the file's seed attribute " + std::to_string(r.meta().seed));
  return s;
}

StoredRun stored_run(const ResultsReader& r, const std::string& results, long k) {
  StoredRun run{study_from_results(r, results), {}, {}};
  const Study& study = run.study;
  if (k < 0 || k >= study.total_runs())
    throw InputError(results + ": --run " + std::to_string(k) +
                     " is not a run of this study (0 to " + std::to_string(study.total_runs() - 1) +
                     ")");
  // The stored row of run K, if the file has it; reading the whole table
  // also checks it (a damaged file is refused before anything is written).
  const RowSchema& schema = r.schema();
  const std::size_t rs = schema.row_size();
  std::vector<unsigned char>& stored = run.row;
  r.for_each_row([&](const unsigned char* row, long) {
    if (schema.index(row) == k) stored.assign(row, row + rs);
  });
  // The point of the unit cube the run was made at: its stored u.<key>
  // columns, or (a sampled study: the same point) the sampler's.
  std::vector<double>& u = run.u;
  const std::vector<std::string> keys = study.random_keys();
  bool has_u = !stored.empty();
  for (const auto& key : keys) has_u = has_u && schema.find("u." + key) >= 0;
  if (has_u) {
    for (const auto& key : keys) u.push_back(schema.number(stored.data(), schema.find("u." + key)));
  } else if (r.meta().strategy == "sample") {
    u = sampler_point(study, k);
  } else {
    throw InputError(results + ": --run " + std::to_string(k) + ": the file holds no row for it (" +
                     r.meta().strategy + " proposes its runs; only stored ones can be replayed)");
  }
  return run;
}

ReplayResult replay_run(const std::string& results, long k, const std::string& out, bool force) {
  const ResultsReader r(results);
  const StoredRun run = stored_run(r, results, k);
  const Study& study = run.study;
  const std::vector<unsigned char>& stored = run.row;
  const std::vector<double>& u = run.u;
  const RowSchema& schema = r.schema();
  const std::size_t rs = schema.row_size();
  check_output(out, force, {results});
  Trajectory traj;
  // As `run` computes it (an invalid_scenario run is replayed as such).
  const RunFields fields = evaluate_fields(study, k, u, &traj);
  write_trajectory_file(out, traj, fields, study.text, force);
  ReplayResult res;
  res.file_version = r.meta().version;
  res.same_numerics = numerics_epoch(r.meta().version) == numerics_epoch(SLIPBENCH_VERSION);
  {
    std::vector<unsigned char> now(rs);
    schema.pack(fields, now.data());
    res.outcome = schema.outcome(now.data());
    res.stored = !stored.empty();
    // The record's fields (not the u and strategy columns it was made from).
    const std::size_t n_standard = RowSchema::standard().fields().size();
    for (std::size_t i = 0; res.stored && i < n_standard; ++i) {
      const RowField& f = schema.fields()[i];
      if (!RowSchema::is_timing(f.name) && r.has_field(f.name) &&
          std::memcmp(now.data() + f.offset, stored.data() + f.offset, f.size) != 0) {
        res.differing.push_back(f.name);
        if (f.kind == RowField::Kind::kF64) {
          const int fi = static_cast<int>(i);
          const double a = schema.number(stored.data(), fi), b = schema.number(now.data(), fi);
          const double rel = std::abs(a - b) / std::max(std::abs(a), std::abs(b));
          if (std::isfinite(rel)) res.largest_rel_diff = std::max(res.largest_rel_diff, rel);
        }
      }
    }
  }
  return res;
}

namespace {
// merge_results' checks on its shards, before anything is written, and the
// study they are shards of. Only `run`'s files are shards: a search
// strategy's hold the runs it chose, not a share of the study's. All must be
// of one study (text, seed, size and fields alike).
Study study_of_shards(const std::vector<std::unique_ptr<ResultsReader>>& in,
                      const std::vector<std::string>& shards) {
  const ResultsMeta& m0 = in[0]->meta();
  for (size_t j = 0; j < in.size(); ++j) {
    const ResultsMeta& m = in[j]->meta();
    if (m.strategy != "sample")
      throw InputError("merge: " + shards[j] + " holds the results of '" + m.strategy +
                       "'; only shards of `run` are merged");
    if (m.study_text != m0.study_text || m.seed != m0.seed || m.runs_planned != m0.runs_planned ||
        !in[j]->schema().same_as(in[0]->schema()))
      throw InputError("merge: " + shards[j] + " is a shard of a different study than " +
                       shards[0] + " (study text, seed, size or fields differ)");
  }
  // Shards of two numerics epochs (util/numerics_version.hpp) would make
  // one file of runs rounded two ways.
  for (size_t j = 1; j < in.size(); ++j)
    if (numerics_epoch(in[j]->meta().version) != numerics_epoch(m0.version)) {
      std::string why = "merge: ";
      why.append(shards[j])
          .append(" was written by slipbench ")
          .append(in[j]->meta().version)
          .append(" and ")
          .append(shards[0])
          .append(" by ")
          .append(m0.version)
          .append(", which compute runs with different numerics; run the shards with one version");
      throw InputError(why);
    }
  Study study = study_from_results(*in[0], shards[0]);
  // The merged file is written in the current format, whose grid runs pair
  // their replicates: older grid shards cannot become one.
  for (std::size_t j = 0; j < in.size() && study.is_grid(); ++j)
    if (in[j]->meta().format_version < 4)
      throw InputError("merge: " + shards[j] + ": results format " +
                       std::to_string(in[j]->meta().format_version) +
                       " (an earlier slipbench) drew a grid study's random keys by run index; "
                       "run the shards again to merge them");
  return study;
}

// One shard's table in merge_results' k-way merge: its rows in stored
// (increasing index) order, read 4096 at a time, so that shards of any size
// are merged in bounded memory.
class ShardCursor {
 public:
  ShardCursor(const ResultsReader& r, std::size_t row_size) : r_(&r), rs_(row_size) {}
  /// The row at the cursor; nullptr past the last.
  const unsigned char* row() {
    if (pos_ >= r_->rows()) return nullptr;
    if (pos_ >= first_ + n_) {
      first_ = pos_;
      n_ = std::min<long>(4096, r_->rows() - pos_);
      r_->read(first_, n_, buf_);
    }
    return buf_.data() + (pos_ - first_) * rs_;
  }
  void next() { ++pos_; }

 private:
  const ResultsReader* r_;
  std::size_t rs_;
  long pos_ = 0, first_ = 0, n_ = 0;  // the cursor; the block in buf_
  std::vector<unsigned char> buf_;
};
}  // namespace

long merge_results(const std::string& out, const std::vector<std::string>& shards, bool force) {
  if (shards.empty()) throw InputError("merge: give at least one shard file");
  check_output(out, force, shards);
  std::vector<std::unique_ptr<ResultsReader>> in;
  for (const auto& s : shards) in.push_back(std::make_unique<ResultsReader>(s));
  const Study study = study_of_shards(in, shards);
  const ResultsMeta& m0 = in[0]->meta();
  const RowSchema schema = in[0]->schema();
  // The shards' rule (the same strategy text in every shard: study_of_shards).
  const RankRule rule = rank_rule_for(m0.strategy, schema);
  const std::size_t rs = schema.row_size();
  // k-way merge of the sorted shard tables, block by block.
  std::vector<ShardCursor> cur;
  for (const auto& r : in) cur.emplace_back(*r, rs);
  ResultsMeta meta;
  // Shards written before 0.4 say so in the merged study text (they were
  // computed with sim.jacobian = fd; study_from_results added it).
  meta.study_text = computed_with_fd_before_0_4(*in[0]) ? study.text : m0.study_text;
  meta.seed = m0.seed;
  meta.runs_planned = m0.runs_planned;
  // The merged rows were computed by the shards' slipbench: a merged file
  // keeps its version when that is of another numerics epoch than this
  // build, so that `run --resume` refuses to add this build's rows to them
  // (a shard without the attribute is older than every epoch: "0.0.0").
  if (numerics_epoch(m0.version) != numerics_epoch(SLIPBENCH_VERSION))
    meta.version = m0.version.empty() ? "0.0.0" : m0.version;
  std::vector<unsigned char> block;
  std::vector<RunRef> refs;
  // Count first so that `complete` is right in the header.
  long total_rows = 0;
  for (auto& r : in) total_rows += r->rows();
  meta.complete = total_rows == m0.runs_planned;
  ResultsWriter w(out, meta, schema, force);
  long last = -1;
  for (;;) {
    int best = -1;
    long bi = 0;
    for (size_t j = 0; j < in.size(); ++j) {
      const unsigned char* row = cur[j].row();
      if (!row) continue;
      const long idx = schema.index(row);
      if (best < 0 || idx < bi) {
        best = static_cast<int>(j);
        bi = idx;
      }
    }
    if (best < 0) break;
    if (bi == last)
      throw InputError("merge: run " + std::to_string(bi) + " appears in more than one shard");
    last = bi;
    const unsigned char* row = cur[best].row();
    refs.push_back({bi, 0, schema.ok(row), rank_key(rule, schema, row)});
    block.insert(block.end(), row, row + rs);
    cur[best].next();
    if (block.size() >= 256 * rs) {
      w.append(block.data(), block.size() / rs);
      block.clear();
    }
  }
  w.append(block.data(), block.size() / rs);
  // Shards of a sampled study: run i was made at the sampler's point.
  if (meta.complete)
    add_worst_trajectories(
        w, study, refs, 0, [&](const RunRef& r) { return sampler_point(study, r.index); },
        rule.name());
  w.commit();
  return static_cast<long>(refs.size());
}

}  // namespace slipbench
