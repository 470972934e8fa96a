// strategy.hpp: the registry of strategies and the one driver that runs any
// of them on the engine (engine.hpp).
#include <stdexcept>

#include "run/engine.hpp"
#include "slipbench/run/strategy.hpp"

// Each built-in strategy's file defines `const StrategyInfo& <name>_strategy()`.
#define SLIPBENCH_BUILTIN_STRATEGIES(X) \
  X(sample)                             \
  X(cmaes)                              \
  X(random)                             \
  X(subset)                             \
  X(crude)

namespace slipbench {

#define SLIPBENCH_DECLARE_STRATEGY(n) const StrategyInfo& n##_strategy();
SLIPBENCH_BUILTIN_STRATEGIES(SLIPBENCH_DECLARE_STRATEGY)
#undef SLIPBENCH_DECLARE_STRATEGY

namespace {

std::vector<StrategyInfo>& registry() {
  static std::vector<StrategyInfo> r = {
#define SLIPBENCH_LIST_STRATEGY(n) n##_strategy(),
      SLIPBENCH_BUILTIN_STRATEGIES(SLIPBENCH_LIST_STRATEGY)
#undef SLIPBENCH_LIST_STRATEGY
  };
  return r;
}

}  // namespace

// A finished file read back through the strategy: the rows it would be
// told, from /runs (sorted by index; a learning strategy's evaluation k is
// run k), so that its result (falsify's best run, estimate's p) is the one
// the run that wrote the file computed.
void retell_finished(const std::string& out, Strategy& s) {
  retell_finished(ResultsReader(out), out, s);
}

void retell_finished(const ResultsReader& stored, const std::string& out, Strategy& s) {
  const RowSchema& schema = stored.schema();
  std::vector<unsigned char> buf;
  Proposal p;
  for (long n; (n = s.ask()) > 0;) {
    for (long first = 0; first < n; first += Engine::kBlockPositions) {
      const long m = std::min(Engine::kBlockPositions, n - first);
      s.propose(first, p);
      const long i0 = p.index;
      auto missing = [&](long i) {
        return InputError(out + ": run " + std::to_string(i) +
                          " is missing (damaged file: a finished search has every run up to "
                          "its last)");
      };
      if (i0 < 0 || i0 + m > stored.rows()) throw missing(std::max(i0, 0L) + m - 1);
      stored.read(i0, m, buf);
      const RowBlock block{schema, first, m, buf.data(), first + m == n};
      for (long k = 0; k < m; ++k)
        if (schema.index(block.row(k)) != i0 + k) throw missing(i0 + k);
      s.tell(block);
    }
  }
}

int register_strategy(const StrategyInfo& info) {
  if (find_strategy(info.name))
    throw std::logic_error("register_strategy: a strategy named '" + info.name +
                           "' is registered already");
  registry().push_back(info);
  return static_cast<int>(registry().size()) - 1;
}

const StrategyInfo* find_strategy(const std::string& name) {
  for (const StrategyInfo& i : registry())
    if (i.name == name) return &i;
  return nullptr;
}

std::vector<std::string> strategy_names() {
  std::vector<std::string> v;
  for (const StrategyInfo& i : registry()) v.push_back(i.name);
  return v;
}

RunSummary drive(const Study& study, const RunOptions& run, Strategy& s) {
  Engine engine(study, run, s.identity(), s.columns(), s.planned());
  if (engine.complete_already()) {
    // Nothing to compute: the file stays exactly as it is.
    if (s.learns()) retell_finished(run.out, s);
    return engine.finish(true);
  }
  const auto propose = [&](long k, Proposal& p) { return s.propose(k, p); };
  bool stopped = false;
  for (long n; !stopped && (n = s.ask()) > 0;) {
    engine.set_status(s.status());
    stopped = s.learns()
                  ? !engine.evaluate_blocks(n, propose, [&](const RowBlock& rows) { s.tell(rows); })
                  : !engine.evaluate(n, propose);
  }
  const std::optional<std::vector<long>> keep = s.keep();
  return engine.finish(
      !stopped, [&](ResultsWriter& w) { s.extra(w); }, keep ? &*keep : nullptr, s.stored_count());
}

}  // namespace slipbench
