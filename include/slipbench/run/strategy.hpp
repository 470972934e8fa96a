// The Strategy seam: what decides which runs a study makes, apart from the
// engine that makes them (the role pagmo's algorithm plays over its batch
// evaluator). `run`'s fixed samplers, falsify's CMA-ES and random search,
// estimate's subset simulation and crude Monte Carlo are strategies; a new
// one is one file plus one registration line (SLIPBENCH_REGISTER_STRATEGY,
// or a line of the built-in list in src/run/drive.cpp).
//
//   drive(study, options, strategy):
//     open the engine for strategy.identity(), columns(), planned()
//       (file safety, the journal, --resume: engine.hpp)
//     while (n = strategy.ask()) > 0:          one batch of n positions
//         the engine evaluates them on its threads, calling
//         strategy.propose(k, p) for position k (concurrently);
//         if strategy.learns(): strategy.tell(rows) in position order
//     the results file: strategy.extra(writer), the trajectories of
//       strategy.keep() (or the study's worst runs); the journal removed
//
// The driver owns the loop, the journal, resume, the stop request (SIGINT)
// and the assembly of the file: a strategy never touches a file or a
// thread. Contract of a strategy:
//  * Deterministic: its proposals depend only on the study, its options and
//    the rows told so far, never on threads, timing or resume. Then --resume
//    replays its past from the journal (stored rows are told again, their
//    points checked bit for bit against the proposals) and continues
//    identically, and a finished file re-read gives the same result.
//  * Indices: each proposal's index is unique and below planned(). A
//    strategy that learns gives out indices 0, 1, 2, ... in the order it
//    asks (evaluation k is run k), so that a finished file, whose /runs is
//    sorted by index, replays through tell() without a journal.
//  * propose() is called from the engine's threads at once for different
//    positions: it reads only what ask() set up.
#pragma once

#include <any>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "slipbench/io/results_file.hpp"
#include "slipbench/run/engine_types.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// The writer of the results file (src/io/results_file_internal.hpp: a
/// strategy that writes datasets of its own includes it).
class ResultsWriter;

/// One evaluation a strategy asks for.
struct Proposal {
  long index = 0;               ///< its row's `index`: unique, < planned()
  std::vector<double> u;        ///< point of [0, 1)^study.dimensions()
  std::vector<double> columns;  ///< the strategy's own columns(), in order
};

/// Rows of consecutive positions [first, first + count) of the batch under
/// way, handed to Strategy::tell. `last` marks the batch's last block.
struct RowBlock {
  const RowSchema& schema;  ///< the /runs layout (standard fields, u.<key>, columns())
  long first = 0, count = 0;
  const unsigned char* data = nullptr;  ///< count rows of schema.row_size() bytes
  bool last = false;
  /// Row of position first + k (0 <= k < count).
  const unsigned char* row(long k) const {
    return data + static_cast<std::size_t>(k) * schema.row_size();
  }
};

/// A strategy: see the contract above. Implementations are made by a
/// factory of the registry (StrategyInfo) for one study and one call.
class Strategy {
 public:
  virtual ~Strategy() = default;

  /// The resume key, stored as the results file's `strategy` attribute: a
  /// journal or file of another identity is refused on --resume. It must
  /// name every option that changes a proposal.
  virtual std::string identity() const = 0;
  /// The strategy's own float64 /runs columns (after the u.<key> ones).
  virtual std::vector<std::string> columns() const { return {}; }
  /// The most evaluations it may make; every index is below it.
  virtual long planned() const = 0;

  /// The size of the next batch; 0 when done. Called on the driving thread.
  virtual long ask() = 0;
  /// Fills position k (0 <= k < the batch size) of the batch ask() set up;
  /// false skips it. Called concurrently (see the contract).
  virtual bool propose(long k, Proposal& p) const = 0;
  /// False for a fixed plan, which learns nothing from its rows: tell() is
  /// then never called, and a finished file is not re-read.
  virtual bool learns() const { return true; }
  /// The rows of the batch under way, block by block in position order (a
  /// skipped position's row is zeros).
  virtual void tell(const RowBlock& rows) { (void)rows; }
  /// A status for the progress line instead of an ETA against planned()
  /// (which an adaptive strategy only bounds), e.g. "stratum 2/4, level 3".
  virtual std::string status() const { return {}; }

  /// The runs whose trajectories the file keeps, first the most important
  /// (stored with the rule "named", in this order); none: the file's rule
  /// chooses (docs/INTERFACE.md 4.4: the best-ranked runs by the strategy's
  /// question, never two within the near-duplicate tolerance).
  virtual std::optional<std::vector<long>> keep() const { return std::nullopt; }
  /// How many runs the rule stores when keep() names none; −1: the study's
  /// `trajectories`.
  virtual long stored_count() const { return -1; }
  /// Writes the strategy's own datasets (e.g. falsify's /search).
  virtual void extra(ResultsWriter& w) const { (void)w; }

  /// What the command prints after its line "slipbench CMD: STUDY -> OUT":
  /// the counts of `sum` and the result in words (no final newline). The
  /// CLI prints it; the Python bindings return it as `text`.
  virtual std::string summary_text(const RunSummary& sum) const = 0;
  /// The result as one JSON object (the command's --json; Python's `json`),
  /// naming `out`. Empty: the strategy has none (`run` prints its report).
  virtual std::string summary_json(const RunSummary& sum, const std::string& out) const {
    (void)sum;
    (void)out;
    return {};
  }
};

/// Tells the finished results file `out` back to `s` (a fresh strategy of
/// the file's own options): the rows it would be told, in the order it asks
/// for them, so its result (falsify's best run, estimate's p) is the one
/// the run that wrote the file computed. Throws InputError if a run it asks
/// for is missing (a damaged file), IoError if `out` cannot be read.
void retell_finished(const std::string& out, Strategy& s);
/// The same from the reader `stored` of that file (`out` names it in
/// messages), for a caller that has it open already.
void retell_finished(const ResultsReader& stored, const std::string& out, Strategy& s);

/// How a command is made into a strategy: by name, with its options (the
/// typed options struct of the strategy, e.g. FalsifyOptions, in a
/// std::any). The factory checks the options against the study and throws
/// InputError naming the option; it does not touch a file.
struct StrategyInfo {
  std::string name;     ///< e.g. "sample", "cmaes", "subset"
  std::string command;  ///< the command it serves: "run", "falsify", "estimate"
  std::string suffix;   ///< default output: <study.name><suffix>, e.g. ".falsify.h5"
  std::unique_ptr<Strategy> (*make)(const Study& study, const std::any& options,
                                    const RunOptions& run);
};

/// Registers a strategy (static initialization only, before any study runs:
/// the registry is not locked). Throws std::logic_error if the name is
/// taken. Returns its position in strategy_names().
int register_strategy(const StrategyInfo& info);
/// The registered strategy of a name, or nullptr.
const StrategyInfo* find_strategy(const std::string& name);
/// The registered names, built-in ones first.
std::vector<std::string> strategy_names();

/// Drives `strategy` over `study` into run.out (the loop above) and returns
/// the engine's summary. Throws as run_study (runner.hpp): InputError,
/// IoError (the journal kept) and std::runtime_error for a bug of ours.
/// Blocking; one call per output at a time.
RunSummary drive(const Study& study, const RunOptions& run, Strategy& strategy);

}  // namespace slipbench

/// Registers the strategy `info` (a StrategyInfo expression) under the
/// identifier `id` at static initialization, e.g. for a test's own strategy.
#define SLIPBENCH_REGISTER_STRATEGY(id, info) \
  static const int slipbench_strategy_##id [[maybe_unused]] = ::slipbench::register_strategy(info)
