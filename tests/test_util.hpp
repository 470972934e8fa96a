// Helpers shared by the tests: the reference vectors of ../shared/vectors
// (copied to tests/data) and scenarios built from their study keys.
#pragma once

#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>
#include <string>

#include "slipbench/study/scenario.hpp"

namespace slipbench::test {

inline std::string data_path(const std::string& name) {
  return std::string(SLIPBENCH_TEST_DATA) + "/" + name;
}

inline boost::property_tree::ptree load_json(const std::string& name) {
  boost::property_tree::ptree t;
  boost::property_tree::read_json(data_path(name), t);
  return t;
}

/// A scenario with INTERFACE.md defaults and the given keys applied.
inline Scenario scenario_from_keys(const boost::property_tree::ptree& keys) {
  Scenario sc;
  for (const auto& kv : keys) apply_key(sc, kv.first, kv.second.data(), "test");
  finalize_scenario(sc, "test");
  return sc;
}

}  // namespace slipbench::test
