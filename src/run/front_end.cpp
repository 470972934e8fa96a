#include "run/front_end.hpp"

#include "util/file_safety.hpp"
#include "util/text.hpp"

namespace slipbench {

namespace {
constexpr int kMaxWorkers = 1024;
}  // namespace

std::string method_list(const std::string& command) {
  std::vector<std::string> names;
  for (const std::string& n : strategy_names())
    if (find_strategy(n)->command == command) names.push_back(n);
  std::string s;
  for (std::size_t i = 0; i < names.size(); ++i)
    s += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
  return s;
}

PreparedCommand::PreparedCommand(CommandRequest r)
    : study_(make_study(r.file)), source_(r.file.source) {
  info_ = find_strategy(r.method);
  if (!info_ || info_->command != r.command)
    throw InputError("--method '" + text::excerpt(r.method) + "': expected " +
                     method_list(r.command));
  // Before anything looks at `out` and `out`.journal by name: with a NUL in
  // it they would name another file.
  if (!r.out.empty()) check_path(r.out);
  if (r.threads < 0) throw InputError("--threads " + std::to_string(r.threads) + ": expected >= 1");
  if (r.shard_n < 1 || r.shard_i < 0 || r.shard_i >= r.shard_n)
    throw InputError("--shard " + std::to_string(r.shard_i) + "/" + std::to_string(r.shard_n) +
                     ": expected I/N with 0 <= I < N");
  // A worker is a process and a socket: a thousand is past any allocation
  // this is for, and far below the descriptors a process may open.
  if (r.workers < 0 || r.workers > kMaxWorkers)
    throw InputError("--workers " + std::to_string(r.workers) + ": expected 0 to " +
                     std::to_string(kMaxWorkers) + " (0: no worker processes)");
  if (r.workers > 0 && r.worker_cmd.find_first_not_of(" \t") == std::string::npos)
    throw InputError("--worker-cmd: expected the command that starts one worker");
  run_.out = r.out.empty() ? study_.name + info_->suffix : r.out;
  if (!r.study_path.empty()) run_.inputs.push_back(r.study_path);
  run_.threads = r.threads;
  run_.shard_i = r.shard_i;
  run_.shard_n = r.shard_n;
  run_.resume = r.resume;
  run_.force = r.force;
  run_.progress = r.progress;
  run_.progress_every = r.progress_every;
  run_.on_progress = std::move(r.on_progress);
  run_.stop = r.stop;
  run_.workers = r.workers;
  run_.worker_cmd = r.worker_cmd;
  strategy_ = info_->make(study_, r.options, run_);
}

RunSummary PreparedCommand::run() {
  return drive(study_, run_, *strategy_);
}

}  // namespace slipbench
