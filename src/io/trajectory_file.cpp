#include "slipbench/io/trajectory_file.hpp"

#include <H5Cpp.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "h5_attr.hpp"
#include "io/trajectory_file_internal.hpp"
#include "util/file_safety.hpp"

namespace slipbench {

RunFields run_fields(long index, const Scenario& sc, const RunRecord& r) {
  RunFields f;
  f.numbers.emplace_back("index", static_cast<double>(index));
  f.numbers.emplace_back("replicate", static_cast<double>(sc.replicate));
  for (const KeyInfo& k : study_keys()) {
    if (k.name.rfind("study.", 0) == 0) continue;
    if (k.type == KeyType::kWord)
      f.texts.emplace_back(k.name, scenario_text(sc, k.name));
    else
      f.numbers.emplace_back(k.name, scenario_number(sc, k.name));
  }
  f.texts.emplace_back("path_smoothness", smoothness_name(r.path_smoothness));
  f.texts.emplace_back("outcome", outcome_name(r.outcome));
  const std::pair<const char*, double> m[] = {
      {"r_star", r.r_star},
      {"d_star", r.d_star},
      {"e_ult", r.e_ult},
      {"bound_ratio", r.bound_ratio},
      {"envelope_ratio", r.envelope_ratio},
      {"d_max", r.d_max},
      {"d_ult", r.d_ult},
      {"d_bound_ratio", r.d_bound_ratio},
      {"alpha_ult", r.alpha_ult},
      {"speed_err_ult", r.speed_err_ult},
      {"corner_dev", r.corner_dev},
      {"slip_lat_max", r.slip_lat_max},
      {"slip_max", r.slip_max},
      {"assumption1_held", r.assumption1_held ? 1.0 : 0.0},
      {"assumption4_held", r.assumption4_held ? 1.0 : 0.0},
      {"path_kappa_max", r.path_kappa_max},
      {"transient_ratio", r.transient_ratio},
      {"sat_fraction", r.sat_fraction},
      {"u_max", r.u_max},
      {"friction_use_max", r.friction_use_max},
      {"beyond_peak_fraction", r.beyond_peak_fraction},
      {"t_end_used", r.t_end},
      {"path_length", r.path_length},
      {"t_reached", r.t_reached},
      {"steps", static_cast<double>(r.steps)},
      {"rejected_steps", static_cast<double>(r.rejected_steps)},
      {"rhs_evals", static_cast<double>(r.rhs_evals)},
      {"jac_evals", static_cast<double>(r.jac_evals)},
      {"branch_switches", static_cast<double>(r.branch_switches)},
      {"time_events", static_cast<double>(r.time_events)},
      {"cpu_seconds", r.cpu_seconds},
  };
  for (const auto& [k, v] : m) f.numbers.emplace_back(k, v);
  return f;
}

void write_trajectory_group(H5::Group& g, const Trajectory& traj, const RunFields& fields) {
  const hsize_t n = traj.rows.size();
  std::vector<double> col(n);
  // Chunked with Fletcher-32 checksums, as /runs: a damaged sample fails
  // the read (h5py raises, slipbench.read_trajectory says the file is
  // damaged) instead of reading as a wrong number.
  const hsize_t chunk = std::max<hsize_t>(1, std::min<hsize_t>(n, 16384));
  H5::DSetCreatPropList pl;
  pl.setChunk(1, &chunk);
  pl.setFletcher32();
  for (size_t c = 0; c < kTrajectoryColumns.size(); ++c) {
    for (hsize_t i = 0; i < n; ++i) col[i] = traj.rows[i][c];
    const H5::DataSpace sp(1, &n);
    H5::DataSet ds = g.createDataSet(kTrajectoryColumns[c], H5::PredType::NATIVE_DOUBLE, sp, pl);
    if (n) ds.write(col.data(), H5::PredType::NATIVE_DOUBLE);
  }
  for (const auto& [k, v] : fields.numbers) h5::put_num_attr(g, k, H5::PredType::NATIVE_DOUBLE, v);
  for (const auto& [k, v] : fields.texts) h5::put_str_attr(g, k, v);
}

void write_trajectory_file(const std::string& path, const Trajectory& traj, const RunFields& fields,
                           const std::string& study_text, bool replace) {
  AtomicOutput out(path, replace);
  const std::string& tmp = out.temp_path();
  H5::Exception::dontPrint();
  std::unique_ptr<H5::H5File> file;
  try {
    file = std::make_unique<H5::H5File>(tmp, H5F_ACC_TRUNC);
    const H5::StrType str(H5::PredType::C_S1, H5T_VARIABLE);
    const H5::DataSpace scalar(H5S_SCALAR);
    h5::put_str_attr(*file, "format", "slipbench-trajectory");
    // 2: string attributes are fixed-length, as in results files (1 wrote
    // variable-length ones; readers take either).
    // 3: the measurement columns x1_meas, x2_meas, theta_meas (0.5); a
    // reader fills them with NaN in format 2 files.
    h5::put_num_attr<int>(*file, "format_version", H5::PredType::NATIVE_INT, 3);
    h5::put_str_attr(*file, "slipbench_version", SLIPBENCH_VERSION);
    {
      H5::DataSet s = file->createDataSet("study", str, scalar);
      s.write(study_text, str);
    }
    {
      // Closed before the file, so that the file's close is the real one
      // (and its flush errors reach us).
      H5::Group g = file->createGroup("trajectory");
      write_trajectory_group(g, traj, fields);
    }
    h5::close_once(file);
  } catch (const H5::Exception& e) {
    try {
      h5::close_once(file);
    } catch (...) {
    }
    throw IoError(path + ": HDF5 write failed (disk full?): " + e.getDetailMsg());
  }
  out.commit();
}

}  // namespace slipbench
