#include "slipbench/io/trajectory_file.hpp"

#include <H5Cpp.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "h5_attr.hpp"
#include "io/trajectory_file_internal.hpp"
#include "slipbench/io/row_schema.hpp"
#include "util/file_safety.hpp"

namespace slipbench {

namespace {

using Metric = std::pair<const char*, double (*)(const RunRecord&)>;

/// The record's metrics as /runs fields, in order: the one list run_fields
/// and pack_run both read (booleans as 0 or 1, counts as doubles).
const std::vector<Metric>& record_metrics() {
  static const std::vector<Metric> m = {
      {"r_star", [](const RunRecord& r) { return r.r_star; }},
      {"d_star", [](const RunRecord& r) { return r.d_star; }},
      {"e_ult", [](const RunRecord& r) { return r.e_ult; }},
      {"bound_ratio", [](const RunRecord& r) { return r.bound_ratio; }},
      {"envelope_ratio", [](const RunRecord& r) { return r.envelope_ratio; }},
      {"d_max", [](const RunRecord& r) { return r.d_max; }},
      {"d_ult", [](const RunRecord& r) { return r.d_ult; }},
      {"d_bound_ratio", [](const RunRecord& r) { return r.d_bound_ratio; }},
      {"alpha_ult", [](const RunRecord& r) { return r.alpha_ult; }},
      {"speed_err_ult", [](const RunRecord& r) { return r.speed_err_ult; }},
      {"corner_dev", [](const RunRecord& r) { return r.corner_dev; }},
      {"slip_lat_max", [](const RunRecord& r) { return r.slip_lat_max; }},
      {"slip_max", [](const RunRecord& r) { return r.slip_max; }},
      {"assumption1_held", [](const RunRecord& r) { return r.assumption1_held ? 1.0 : 0.0; }},
      {"assumption4_held", [](const RunRecord& r) { return r.assumption4_held ? 1.0 : 0.0; }},
      {"path_kappa_max", [](const RunRecord& r) { return r.path_kappa_max; }},
      {"transient_ratio", [](const RunRecord& r) { return r.transient_ratio; }},
      {"sat_fraction", [](const RunRecord& r) { return r.sat_fraction; }},
      {"u_max", [](const RunRecord& r) { return r.u_max; }},
      {"friction_use_max", [](const RunRecord& r) { return r.friction_use_max; }},
      {"beyond_peak_fraction", [](const RunRecord& r) { return r.beyond_peak_fraction; }},
      {"t_end_used", [](const RunRecord& r) { return r.t_end; }},
      {"path_length", [](const RunRecord& r) { return r.path_length; }},
      {"t_reached", [](const RunRecord& r) { return r.t_reached; }},
      {"steps", [](const RunRecord& r) { return static_cast<double>(r.steps); }},
      {"rejected_steps", [](const RunRecord& r) { return static_cast<double>(r.rejected_steps); }},
      {"rhs_evals", [](const RunRecord& r) { return static_cast<double>(r.rhs_evals); }},
      {"jac_evals", [](const RunRecord& r) { return static_cast<double>(r.jac_evals); }},
      {"branch_switches",
       [](const RunRecord& r) { return static_cast<double>(r.branch_switches); }},
      {"time_events", [](const RunRecord& r) { return static_cast<double>(r.time_events); }},
      {"cpu_seconds", [](const RunRecord& r) { return r.cpu_seconds; }},
  };
  return m;
}

/// Where each field of RowSchema::standard() comes from, bound once by name
/// (pack_run then fills a row with no name lookup).
struct FieldSource {
  enum class From { kIndex, kReplicate, kKeyNumber, kKeyText, kSmoothness, kOutcome, kMetric };
  From from;
  KeyHandle key;
  double (*metric)(const RunRecord&) = nullptr;
};

const std::vector<FieldSource>& field_sources() {
  static const std::vector<FieldSource> v = [] {
    std::vector<FieldSource> out;
    const RowSchema standard = RowSchema::standard();
    for (const RowField& f : standard.fields()) {
      FieldSource src{FieldSource::From::kMetric, {}, nullptr};
      if (f.name == "index") {
        src.from = FieldSource::From::kIndex;
      } else if (f.name == "replicate") {
        src.from = FieldSource::From::kReplicate;
      } else if (f.name == "path_smoothness") {
        src.from = FieldSource::From::kSmoothness;
      } else if (f.name == "outcome") {
        src.from = FieldSource::From::kOutcome;
      } else if (const KeyHandle h = key_handle(f.name); h.valid()) {
        src.key = h;
        src.from = f.kind == RowField::Kind::kStr ? FieldSource::From::kKeyText
                                                  : FieldSource::From::kKeyNumber;
      } else {
        for (const Metric& m : record_metrics())
          if (f.name == m.first) src.metric = m.second;
        if (!src.metric) throw std::logic_error("pack_run: no source for field " + f.name);
      }
      out.push_back(src);
    }
    return out;
  }();
  return v;
}

}  // namespace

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
  for (const auto& [k, v] : record_metrics()) f.numbers.emplace_back(k, v(r));
  return f;
}

void pack_run(const RowSchema& schema, long index, const Scenario& sc, const RunRecord& r,
              unsigned char* row) {
  const std::vector<FieldSource>& src = field_sources();
  std::memset(row, 0, schema.row_size());
  for (std::size_t i = 0; i < src.size(); ++i) {
    const FieldSource& s = src[i];
    const int f = static_cast<int>(i);
    if (s.from == FieldSource::From::kKeyText)
      schema.put_text(row, f, scenario_text(sc, s.key));
    else if (s.from == FieldSource::From::kSmoothness)
      schema.put_text(row, f, smoothness_name(r.path_smoothness));
    else if (s.from == FieldSource::From::kOutcome)
      schema.put_text(row, f, outcome_name(r.outcome));
    else
      schema.put_number(row, f,
                        s.from == FieldSource::From::kIndex ? static_cast<double>(index)
                        : s.from == FieldSource::From::kReplicate
                            ? static_cast<double>(sc.replicate)
                        : s.from == FieldSource::From::kKeyNumber ? scenario_number(sc, s.key)
                                                                  : s.metric(r));
  }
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
