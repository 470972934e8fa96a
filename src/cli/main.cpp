// slipbench command line: the only place that parses argv.
//
// Exit status (INTERFACE.md): 0 success; 1 the study ran but some runs
// failed (recorded, never dropped); 2 bad usage or input; 3 I/O failure.
#include <boost/program_options.hpp>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "slipbench/io/trajectory_file.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/study_file.hpp"

namespace po = boost::program_options;
using namespace slipbench;

namespace {

const char* kUsage =
    "usage: slipbench <command> [options]\n"
    "\n"
    "commands:\n"
    "  simulate [STUDY.ini] [--set section.key=value ...] --out TRAJ.h5\n"
    "      one closed-loop run with every parameter fixed; writes its trajectory\n"
    "  run, replay, report, merge\n"
    "      Monte Carlo studies (not in this version yet: see README, 'Status')\n"
    "\n"
    "  slipbench --help | <command> --help | --version\n";

std::string fmt(double v, const char* f = "%.6g") {
  if (std::isnan(v)) return "n/a";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

void print_record(std::ostream& os, const std::string& source, const Scenario& sc,
                  const RunRecord& r, const std::string& out, size_t samples) {
  os << "slipbench simulate: " << source << "\n";
  os << "  scenario    path " << sc.path.kind << " (lap " << fmt(r.path_length, "%.4g")
     << " m), eps = " << fmt(sc.contact.eps) << (sc.contact.eps == 0 ? " (rigid)" : "")
     << ", v_star = " << fmt(sc.controller.v_star) << " m/s, kv = " << fmt(sc.controller.kv)
     << " 1/s, integrator " << sc.sim.integrator << "\n";
  os << "  outcome     " << outcome_name(r.outcome) << "   t_reached = " << fmt(r.t_reached)
     << " s of " << fmt(r.t_end) << " s" << (r.message.empty() ? "" : "   (" + r.message + ")")
     << "\n";
  const bool inside = r.bound_ratio <= 1.0;
  os << "  Lemma 1     r_star = " << fmt(r.r_star) << "   e_ult = " << fmt(r.e_ult)
     << "   bound_ratio = " << fmt(r.bound_ratio)
     << (std::isnan(r.bound_ratio) ? "" : (inside ? " (inside the ball)" : " (OUTSIDE the ball)"))
     << "   envelope_ratio = " << fmt(r.envelope_ratio) << "\n";
  os << "  tracking    d_max = " << fmt(r.d_max) << " m   d_ult = " << fmt(r.d_ult)
     << " m (d_star = " << fmt(r.d_star) << ")   alpha_ult = " << fmt(r.alpha_ult)
     << " rad   speed_err_ult = " << fmt(r.speed_err_ult)
     << " m/s   corner_dev = " << fmt(r.corner_dev) << " m\n";
  os << "  slip        slip_lat_max = " << fmt(r.slip_lat_max)
     << " m/s (xi = " << fmt(sc.controller.xi) << ": Assumption 1 "
     << (r.assumption1_held ? "held" : "violated") << ")   slip_max = " << fmt(r.slip_max)
     << " m/s\n";
  os << "  control     sat_fraction = " << fmt(r.sat_fraction) << "   u_max = " << fmt(r.u_max)
     << " N m\n";
  os << "  cost        " << r.steps << " steps (" << r.rejected_steps << " rejected), "
     << r.rhs_evals << " rhs evals, " << r.jac_evals << " Jacobians, " << r.branch_switches
     << " branch switches, " << fmt(1e3 * r.cpu_seconds, "%.1f") << " ms CPU\n";
  if (!out.empty()) os << "  wrote       " << out << " (" << samples << " samples)\n";
}

int cmd_simulate(const std::vector<std::string>& args) {
  po::options_description opts("simulate options");
  std::vector<std::string> sets;
  std::string out, study;
  opts.add_options()("help,h", "show this help")(
      "set", po::value<std::vector<std::string>>(&sets)->composing(),
      "override a study key: section.key=value (repeatable)")("out,o", po::value<std::string>(&out),
                                                              "trajectory file to write (HDF5)")(
      "quiet,q", "print nothing but errors");
  po::options_description hidden;
  hidden.add_options()("study", po::value<std::string>(&study));
  po::options_description all;
  all.add(opts).add(hidden);
  po::positional_options_description pos;
  pos.add("study", 1);
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(all).positional(pos).run(), vm);
  po::notify(vm);
  if (vm.count("help")) {
    std::cout << "usage: slipbench simulate [STUDY.ini] [--set section.key=value ...] --out "
                 "TRAJ.h5\n\n"
              << opts;
    return 0;
  }
  if (out.empty()) throw InputError("simulate: --out TRAJ.h5 is required");
  StudyFile f = study.empty() ? parse_study_text("", "<defaults>") : read_study_file(study);
  for (const auto& s : sets) apply_override(f, s);
  Scenario sc = fixed_scenario(f);
  check_writable(out);  // fail before the run, not after
  Trajectory traj;
  const RunRecord rec = simulate(sc, &traj);
  write_trajectory_file(out, traj, run_fields(0, sc, rec), f.canonical_text());
  if (!vm.count("quiet")) print_record(std::cout, f.source, sc, rec, out, traj.rows.size());
  return rec.outcome == Outcome::kOk ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    if (args.empty()) {
      std::cerr << kUsage;
      return 2;
    }
    const std::string cmd = args[0];
    args.erase(args.begin());
    if (cmd == "--help" || cmd == "-h" || cmd == "help") {
      std::cout << kUsage;
      return 0;
    }
    if (cmd == "--version") {
      std::cout << "slipbench " << SLIPBENCH_VERSION << "\n";
      return 0;
    }
    if (cmd == "simulate") return cmd_simulate(args);
    if (cmd == "run" || cmd == "replay" || cmd == "report" || cmd == "merge") {
      std::cerr << "slipbench: '" << cmd
                << "' is not available in this version yet (Monte Carlo studies are the next "
                   "milestone; see README 'Status')\n";
      return 2;
    }
    std::cerr << "slipbench: unknown command '" << cmd << "'\n" << kUsage;
    return 2;
  } catch (const IoError& e) {
    std::cerr << "slipbench: " << e.what() << "\n";
    return 3;
  } catch (const InputError& e) {
    std::cerr << "slipbench: " << e.what() << "\n";
    return 2;
  } catch (const po::error& e) {
    std::cerr << "slipbench: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "slipbench: internal error: " << e.what() << "\n";
    return 4;
  }
}
