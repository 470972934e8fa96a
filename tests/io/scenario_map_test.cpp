// The typed scenario map (issue 23 point 3): scenario_at sets a run's keys as
// numbers through handles bound once, from a base scenario of the fixed
// keys, and pack_run fills a /runs row through field sources bound once.
// Each is checked against the text path it replaced, kept here as the
// second implementation: every key's value formatted "%.17g" and applied by
// name (apply_key), the row packed from run_fields by name (RowSchema::pack).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "run/engine.hpp"
#include "slipbench/io/row_schema.hpp"
#include "slipbench/io/trajectory_file.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/util/rng.hpp"

using namespace slipbench;

namespace {

// Every kind of value: the continuous distributions, numeric and word
// choices, a mixture, a bool and an int key, and fixed ones of each type.
const char* kStudy = R"([study]
name = map_test
seed = 9
[robot]
m = normal(4, 0.3)
[contact]
eps = choice(0, loguniform(1e-6, 1e-3))
model = choice(linear, tanh)
mu = truncnormal(0.6, 0.2, 0.3, 1.0)
[controller]
v_star = uniform(0.02, 0.1)
law = choice(pena2014, samson, kanayama)
rho_uses_slip = choice(true, false)
delay = choice(0, 1, 2)
rate = choice(inf, 50)
[path]
kind = choice(rhombus, circle)
fillet = 0.5
[initial]
d0 = uniform(-0.1, 0.1)
[sim]
t_end = 5
integrator = rosenbrock
)";

/// The text map the typed one replaced: each key's value as text, applied
/// by name in key order.
Scenario text_map(const Study& st, long i, const std::vector<double>& u) {
  Scenario sc;
  sc.name = st.name;
  std::size_t d = 0;
  for (std::size_t j = 0; j < st.keys.size(); ++j) {
    const Distribution& dist = st.dists[j];
    const std::string value =
        dist.kind == Distribution::Kind::kFixed ? dist.options.front() : dist.at(u[d++]);
    apply_key(sc, st.keys[j], value, st.file.find(st.keys[j])->where);
  }
  sc.replicate = st.replicate_of(i);
  sc.stream_seed = stream_seed(st.seed, static_cast<std::uint64_t>(sc.replicate), 3);
  sc.sensor_seed = stream_seed(st.seed, static_cast<std::uint64_t>(sc.replicate), kSensorSalt);
  finalize_scenario(sc, st.file.source);
  return sc;
}

/// Every /runs field of a scenario (a default record), packed by name.
std::string row_by_name(const Scenario& sc, long i) {
  const RowSchema s = RowSchema::standard();
  std::string row(s.row_size(), '\0');
  s.pack(run_fields(i, sc, RunRecord{}), reinterpret_cast<unsigned char*>(row.data()));
  return row;
}

TEST(ScenarioMap, TypedMapIsTheTextMapBitForBit) {
  const Study st = make_study(parse_study_text(kStudy, "<map>"));
  ASSERT_EQ(st.dimensions(), 11u);
  std::mt19937_64 g(1);
  std::uniform_real_distribution<double> unit(0, 1);
  int rejected = 0;
  for (long i = 0; i < 400; ++i) {
    std::vector<double> u(st.dimensions());
    for (double& x : u) x = unit(g);
    if (i % 50 == 0) u.assign(u.size(), i % 100 == 0 ? 0.0 : std::nextafter(1.0, 0.0));
    std::string typed_error, text_error;
    Scenario a, b;
    try {
      a = scenario_at(st, i, u);
    } catch (const InputError& e) {
      typed_error = e.what();
    }
    try {
      b = text_map(st, i, u);
    } catch (const InputError& e) {
      text_error = e.what();
    }
    // A draw the key refuses (a normal() mass <= 0 cannot occur here, but a
    // rate with a delay can) is refused by both, in the same words.
    EXPECT_EQ(typed_error, text_error) << "run " << i;
    if (!typed_error.empty()) {
      ++rejected;
      continue;
    }
    EXPECT_EQ(row_by_name(a, i), row_by_name(b, i)) << "run " << i;
    EXPECT_EQ(a.stream_seed, b.stream_seed);
    EXPECT_EQ(a.sensor_seed, b.sensor_seed);
  }
  // continuous control with a delay is refused: about a third of the runs
  EXPECT_GT(rejected, 50);
  EXPECT_LT(rejected, 250);
}

TEST(ScenarioMap, ValueIsTheNumberTheTextReadsBackAs) {
  const Study st = make_study(parse_study_text(kStudy, "<map>"));
  std::mt19937_64 g(2);
  std::uniform_real_distribution<double> unit(0, 1);
  for (std::size_t j = 0; j < st.keys.size(); ++j) {
    if (!st.numeric[j] || st.dists[j].kind == Distribution::Kind::kFixed) continue;
    for (int k = 0; k < 200; ++k) {
      const double u = k == 0 ? 0.0 : k == 1 ? std::nextafter(1.0, 0.0) : unit(g);
      const double typed = st.dists[j].value(u);
      // The text's number as strtod reads it (a bool's word as apply_key does).
      const std::string t = st.dists[j].at(u);
      double text = 0;
      if (!parse_finite_number(t, text)) text = key_number(st.handles[j], t);
      EXPECT_EQ(std::memcmp(&typed, &text, 8), 0) << st.keys[j] << " at u = " << u;
    }
  }
}

TEST(ScenarioMap, PackRunIsPackOfRunFields) {
  const Study st = make_study(parse_study_text(kStudy, "<map>"));
  const RowSchema schema = RowSchema::with_columns({"u.a", "extra"});
  int packed = 0;
  for (long i = 0; i < 40; ++i) {
    Scenario sc;
    try {
      sc = scenario_for(st, i);
    } catch (const InputError&) {
      continue;
    }
    RunRecord rec;
    if (i % 3 == 0) {
      sc.sim.t_end = 0.5;
      rec = simulate(sc);  // a real record
    } else {
      rec.outcome = static_cast<Outcome>(i % 5);
      rec.bound_ratio = i % 2 ? NAN : 1.5 * static_cast<double>(i);
      rec.steps = i * 1000;
      rec.assumption1_held = i % 2;
    }
    std::string by_name(schema.row_size(), '\x7f'), by_handle(schema.row_size(), '\x55');
    schema.pack(run_fields(i, sc, rec), reinterpret_cast<unsigned char*>(by_name.data()));
    pack_run(schema, i, sc, rec, reinterpret_cast<unsigned char*>(by_handle.data()));
    EXPECT_EQ(by_name, by_handle) << "run " << i;
    ++packed;
  }
  EXPECT_GT(packed, 10);
  // The engine's evaluate_row is evaluate_fields packed by name.
  const std::vector<double> u = sampler_point(st, 3);
  std::string a(schema.row_size(), '\0'), b(schema.row_size(), '\0');
  schema.pack(evaluate_fields(st, 3, u), reinterpret_cast<unsigned char*>(a.data()));
  evaluate_row(st, 3, u, schema, reinterpret_cast<unsigned char*>(b.data()));
  // cpu_seconds differs between two runs of the same simulation.
  const RowField& cpu = schema.fields()[schema.find("cpu_seconds")];
  std::memset(a.data() + cpu.offset, 0, 8);
  std::memset(b.data() + cpu.offset, 0, 8);
  EXPECT_EQ(a, b);
}

}  // namespace
