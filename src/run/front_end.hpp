// The one front end of the study commands (`run`, `falsify`, `estimate`):
// what the command line (src/cli/main.cpp) and the Python bindings
// (src/python/module.cpp) both do once they have turned argv or keyword
// arguments into typed values. Making the strategy by name from its options,
// every check, the default output and the drive are here, so neither front
// end re-implements one (issue 23, point 2).
//
//   CommandRequest ──PreparedCommand(request)──▶ checks, strategy, output
//                                                 (nothing written yet)
//                  ──run()──▶ drive (strategy.hpp) ──▶ RunSummary
//                  ──strategy().summary_text / summary_json──▶ the words
#pragma once

#include <any>
#include <functional>
#include <memory>
#include <string>

#include "slipbench/run/engine_types.hpp"
#include "slipbench/run/strategy.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// A study command, as its front end parsed it.
struct CommandRequest {
  std::string command;     ///< "run", "falsify" or "estimate" (StrategyInfo::command)
  std::string method;      ///< the registered strategy: sample, cmaes, random, subset, crude
  std::any options;        ///< its options struct (FalsifyOptions, EstimateOptions; sample: none)
  StudyFile file;          ///< the study, overrides applied
  std::string study_path;  ///< the file it was read from, if any: an input, never the output
  std::string out;         ///< the results file; empty: <study.name><StrategyInfo::suffix>
  int threads = 0;         ///< 0: all cores; < 0 refused
  int shard_i = 0, shard_n = 1;
  bool resume = false, force = false, progress = false;
  double progress_every = 0;                         ///< RunOptions::progress_every
  std::function<void(const Progress&)> on_progress;  ///< RunOptions::on_progress
  StopToken stop;
  int workers = 0;         ///< RunOptions::workers; < 0 refused
  std::string worker_cmd;  ///< RunOptions::worker_cmd; required if workers > 0
};

/// A command checked and made ready on the calling thread (so that a bad
/// option is an error before any thread starts or any file is touched).
/// Holds the study the strategy refers to: neither copied nor moved.
class PreparedCommand {
 public:
  /// Checks the request: a known method of the command (else InputError
  /// "--method 'X': expected ..."), the output's name, threads >= 0, the
  /// shard 0 <= I < N, and (the strategy's factory) its options against the
  /// study. Throws InputError.
  explicit PreparedCommand(CommandRequest request);
  PreparedCommand(const PreparedCommand&) = delete;
  PreparedCommand& operator=(const PreparedCommand&) = delete;

  const Study& study() const { return study_; }
  const RunOptions& options() const { return run_; }  ///< out decided
  const StrategyInfo& info() const { return *info_; }
  const Strategy& strategy() const { return *strategy_; }
  const std::string& source() const { return source_; }  ///< the study's name in messages

  /// Drives the strategy (blocking; throws as drive). Once only.
  RunSummary run();

 private:
  Study study_;
  std::string source_;
  RunOptions run_;
  const StrategyInfo* info_ = nullptr;
  std::unique_ptr<Strategy> strategy_;
};

/// "cmaes or random": the registered methods of `command`, for messages.
std::string method_list(const std::string& command);

}  // namespace slipbench
