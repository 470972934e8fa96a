// Helpers shared by the tests: the reference vectors of ../shared/vectors
// (copied to tests/data) and scenarios built from their study keys.
#pragma once

#include <H5Cpp.h>

#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>
#include <map>
#include <string>
#include <vector>

#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/scenario.hpp"

namespace slipbench::test {

/// The linear contact at ε = `eps`, the rest its defaults.
inline ContactParams contact_at(double eps) {
  ContactParams cp;
  cp.eps = eps;
  return cp;
}

inline std::string data_path(const std::string& name) {
  return std::string(SLIPBENCH_TEST_DATA) + "/" + name;
}

inline boost::property_tree::ptree load_json(const std::string& name) {
  boost::property_tree::ptree t;
  boost::property_tree::read_json(data_path(name), t);
  return t;
}

/// A scenario with docs/INTERFACE.md defaults and the given keys applied.
inline Scenario scenario_from_keys(const boost::property_tree::ptree& keys) {
  Scenario sc;
  for (const auto& kv : keys) apply_key(sc, kv.first, kv.second.data(), "test");
  finalize_scenario(sc, "test");
  return sc;
}

/// The /trajectory columns (docs/INTERFACE.md) of a reference file in tests/data.
inline std::map<std::string, std::vector<double>> read_reference(const std::string& file) {
  H5::H5File f(data_path(file), H5F_ACC_RDONLY);
  std::map<std::string, std::vector<double>> out;
  for (const char* c : kTrajectoryColumns) {
    // Reference files written before 0.5 lack the measurement columns.
    if (!H5Lexists(f.getId(), (std::string("trajectory/") + c).c_str(), H5P_DEFAULT)) continue;
    H5::DataSet ds = f.openDataSet(std::string("trajectory/") + c);
    hsize_t n = 0;
    ds.getSpace().getSimpleExtentDims(&n);
    std::vector<double> v(n);
    ds.read(v.data(), H5::PredType::NATIVE_DOUBLE);
    out[c] = v;
  }
  return out;
}

/// The index of a trajectory column.
inline int traj_col(const char* name) {
  for (size_t i = 0; i < kTrajectoryColumns.size(); ++i)
    if (std::string(kTrajectoryColumns[i]) == name) return static_cast<int>(i);
  return -1;
}

}  // namespace slipbench::test
