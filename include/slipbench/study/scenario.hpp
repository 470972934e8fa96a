// One run's parameters, every one fixed (the output of sampling a study, the
// input of a simulation), and the table of study keys of docs/INTERFACE.md that
// sets them.
//
// Each key has a name `section.key`, a type, a default (as text, exactly as a
// user would write it) and a validity check. `apply_key` parses one textual
// value and stores it, throwing InputError with a one-line message naming the
// key, the value given and what is allowed.
//
// The library's two error classes are declared here: InputError (bad input:
// the CLI exits 2, Python raises ValueError) and IoError (I/O failure: exit
// 3, OSError), docs/INTERFACE.md 2.1. Values are SI; docs/INTERFACE.md 3.2
// gives each key's unit and meaning. Thread-safety: the key table is built
// once, on first use (a function-local static), and is read-only after, so
// every function here may be called from any thread; a Scenario is a plain
// value. find_key's pointers stay valid for the program's lifetime.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "slipbench/model/controller.hpp"
#include "slipbench/model/path.hpp"
#include "slipbench/model/plant.hpp"
#include "slipbench/model/robot.hpp"
#include "slipbench/util/defaults.hpp"
#include "slipbench/util/error.hpp"

namespace slipbench {

/// Longest `path.waypoints` text (characters): the fixed-length /runs field
/// holds it whole (row_schema.cpp), so a longer value is refused when it is
/// read (about 100 points at full precision), never cut or lost in a run.
inline constexpr std::size_t kMaxWaypointsChars = 1023;

/// The [initial] keys: the start's offset from P(0) (docs/MODEL.md 4.6).
struct InitialSpec {
  double d0 = 0.0;      ///< initial lateral offset [m]
  double alpha0 = 0.0;  ///< initial heading error [rad]
};

/// The [sensor] keys: the pose measurement's noise in sampled-data control
/// (docs/MODEL.md 6c; only with controller.rate).
struct SensorSpec {
  double position_sigma = 0.0;  ///< σ_p of x1 and x2 [m]
  double heading_sigma = 0.0;   ///< σ_θ of θ [rad]
  bool noisy() const { return position_sigma > 0 || heading_sigma > 0; }
};

/// Salt of a run's sensor-noise stream (stream_seed(seed, replicate, salt)):
/// the bytes of the word "sensor" (docs/MODEL.md 6c), a stream of its own, so
/// that noise changes no other key's draw.
inline constexpr std::uint64_t kSensorSalt = 0x73656e736f72ULL;

/// The integrators (sim.integrator), parsed once.
/// kRodas5p (the default since 0.11) is the RODAS4P integrator with Rodas5P's
/// tableau, kRosenbrock RODAS4P itself (the default before 0.11; its name
/// is the specification's), include/slipbench/sim/rosenbrock.hpp.
enum class Integrator { kRosenbrock, kSundials, kRos34pw2, kRodas5p };
/// Every integrator, in the order sim.integrator's allowed values list them.
inline constexpr Integrator kIntegrators[] = {Integrator::kRosenbrock, Integrator::kRodas5p,
                                              Integrator::kRos34pw2, Integrator::kSundials};
/// "rosenbrock", "sundials", "ros34pw2", "rodas5p".
const char* integrator_name(Integrator i);
/// sim.jacobian: how the Rosenbrock integrator's Jacobian ∂f/∂y (and ∂f/∂t)
/// is computed (ClosedLoop::jacobian). IDA always uses its own difference
/// quotients.
enum class JacobianKind {
  /// Forward differences through the right-hand side (8 evaluations; ∂f/∂t:
  /// 1), relative error ~1e-8: the default before 0.4, the cross-check of
  /// the exact one and the benchmark baseline.
  kFiniteDifference,
  /// The plant's analytic partials and the controller's DualJet gradient
  /// (Controller::jacobian): exact to rounding, the default. A Rosenbrock
  /// method keeps its order only with the exact Jacobian (Hairer & Wanner
  /// IV.7); with a finite-difference one it breaks down at tight tolerances
  /// (benchmarks/README.md). Also cheaper per step.
  kExact,
};
/// "fd", "exact".
const char* jacobian_kind_name(JacobianKind k);

/// sim.rigid_hold: how a hold interval of sampled-data control is integrated
/// at ε = 0 (docs/MODEL.md 6a.4). Ignored for ε > 0, under continuous
/// control and with sim.integrator = sundials (IDA always integrates: it is
/// the cross-check).
enum class RigidHold {
  /// The rigid plant's exact flow under the held torque (RigidHoldFlow,
  /// include/slipbench/sim/rigid_hold.hpp): one step per interval.
  kExact,
  /// sim.integrator's method, as for ε > 0.
  kIntegrate,
};
/// "exact", "integrate".
const char* rigid_hold_name(RigidHold k);

/// sim.error_test: which rows the step-size control's error norm covers
/// (docs/MODEL.md 6a.3). Only ε = 0 has rows it can leave out: the three
/// algebraic slip rows μ (zero mass, section 3.3).
enum class ErrorTest {
  /// kDifferential for our one-step methods, kAll for sundials (IDA's own
  /// default; it is the cross-check).
  kAuto,
  /// Every row, the algebraic ones included (slipbench before 0.12).
  kAll,
  /// The differential rows only (IDA's IDASetSuppressAlg). The μ rows'
  /// estimate held the step down without making the pose more accurate
  /// (benchmarks/README.md); the trajectory's μ columns are then μ̄(y, u)
  /// at each output sample, not the integrated value.
  kDifferential,
};
/// "auto", "all", "differential".
const char* error_test_name(ErrorTest k);

/// The [sim] keys: integration, output grid, budgets and monitors
/// (docs/INTERFACE.md 3.2; docs/MODEL.md 6a, 8, 9).
struct SimSpec {
  /// At most this many output-grid points t_k = k·output_dt per run (a
  /// trajectory of 1e6 samples is 184 MB): bounds memory and the sampling
  /// loop; t_end / output_dt beyond it is refused (InputError, or the
  /// outcome invalid_scenario when laps set t_end).
  static constexpr double kMaxSamples = 1e6;
  double t_end = 60.0;                           ///< [s]
  double laps = 0.0;                             ///< > 0: t_end = laps·length/v_star
  Integrator integrator = Integrator::kRodas5p;  ///< sim.integrator
  JacobianKind jacobian = JacobianKind::kExact;  ///< sim.jacobian
  RigidHold rigid_hold = RigidHold::kExact;      ///< sim.rigid_hold
  ErrorTest error_test = ErrorTest::kAuto;       ///< sim.error_test
  double rtol = defaults::kRtol, atol = defaults::kAtol;
  double output_dt = 0.1;  ///< trajectory and metric grid [s]
  long max_steps = defaults::kMaxSteps;
  double max_cpu_seconds = 60.0;  ///< per run, the thread's CPU time [s] (outcome time_limit)
  double ult_fraction = 0.5;
  double d_limit = 5.0;            ///< [m]
  double corner_window = 1.0;      ///< [m]
  double projection_window = 1.0;  ///< [m]
};

/// The study.* keys' defaults (docs/INTERFACE.md 3): Study's members
/// (sampling.hpp) start from these and the key table states them, so each
/// is written once.
namespace study_defaults {
inline constexpr const char* kName = "study";
inline constexpr long kRuns = 1000;
inline constexpr long kSeed = 1;
inline constexpr const char* kSampler = "random";
inline constexpr const char* kGridSampler = "random";
inline constexpr long kTrajectories = 0;
}  // namespace study_defaults

/// All parameters of one closed-loop run (docs/INTERFACE.md's study keys).
struct Scenario {
  std::string name = study_defaults::kName;
  RobotParams robot;
  ContactParams contact;
  ControllerParams controller;
  PathSpec path;
  InitialSpec initial;
  SimSpec sim;
  SensorSpec sensor;
  bool physical_stiffness = false;  ///< contact.D/G were given (Assumption 2 normalization)
  double D = NAN, G = NAN;          ///< physical stiffnesses when given [N]; NaN: unset
  std::uint64_t stream_seed = 0;    ///< seed of this run's own random stream (random spline)
  /// Seed of this run's sensor-noise stream (docs/MODEL.md 6c): from the
  /// study seed, the replicate and kSensorSalt.
  std::uint64_t sensor_seed = 0;
  /// The replicate of a grid point (sampler = grid: run index mod
  /// study.runs; every grid point's replicate j sees the same values of the
  /// non-grid keys); the run index for the other samplers.
  long replicate = 0;
};

enum class KeyType { kReal, kInt, kBool, kWord };

/// A study key of docs/INTERFACE.md.
struct KeyInfo {
  std::string name;  ///< section.key
  KeyType type;
  /// The default as text ("" for a key with no default value), derived
  /// from a default-constructed Scenario and study_defaults (the one
  /// source); it reads back through apply_key as exactly that value.
  std::string def;
  std::string allowed;  ///< human-readable description of valid values
};

/// Every key a study file may set, in docs/INTERFACE.md's order (study.* keys
/// included; they are not part of a Scenario).
const std::vector<KeyInfo>& study_keys();
/// The KeyInfo of a name, or nullptr.
const KeyInfo* find_key(const std::string& name);
/// "unknown key 'K' (...)": the message for a key find_key does not know,
/// with what is allowed (the keys of its section, or the sections).
std::string unknown_key(const std::string& key);

/// Parses `text` as the value of `key` and stores it in `sc`. Throws
/// InputError("key = 'text': allowed ...") on a malformed or out-of-range
/// value; `where` prefixes the message (a file name and line).
void apply_key(Scenario& sc, const std::string& key, const std::string& text,
               const std::string& where = "");

/// Cross-key checks after all keys are applied (D/G vs eps/D0/G0, fillet
/// fits, laps on a line, …) and derived values (t_end from laps is applied
/// by the simulation, which knows the path length). Throws InputError.
void finalize_scenario(Scenario& sc, const std::string& where = "");

/// The value of `key` in `sc`, as a number (words: NaN) or as text; used to
/// fill the per-run fields of the results table.
double scenario_number(const Scenario& sc, const std::string& key);
std::string scenario_text(const Scenario& sc, const std::string& key);

/// A key of the key table, resolved once by key_handle: the typed scenario
/// map (sampling.hpp's compiled study, the /runs packer) sets and reads keys
/// through it with no name lookup and no text. `id` is the key's position
/// in study_keys().
struct KeyHandle {
  int id = -1;
  bool valid() const { return id >= 0; }
};
/// The handle of a key name; invalid (id −1) if the name is no key.
KeyHandle key_handle(const std::string& name);
/// The number `text` stands for as the value of the numeric key `h` (real,
/// int or bool: true/yes/on are 1), parsed and checked exactly as apply_key
/// does ("inf" for controller.rate is NaN: continuous control). Throws
/// InputError as apply_key.
double key_number(KeyHandle h, const std::string& text, const std::string& where = "");
/// Stores the number v in the numeric key `h` after apply_key's checks of
/// the value (range, integer, bool), so that a value it refuses throws the
/// InputError apply_key would throw for its text (text::exact(v), "%.17g",
/// which reads back as v). Equivalent to apply_key(sc, name, exact(v)).
void set_key_number(Scenario& sc, KeyHandle h, double v, const std::string& where = "");
/// Stores a word the key's checks have accepted before (apply_key, or
/// parse_distribution's check of every option) in the word key `h`.
void set_key_word(Scenario& sc, KeyHandle h, const std::string& word);
/// scenario_number / scenario_text by handle.
double scenario_number(const Scenario& sc, KeyHandle h);
std::string scenario_text(const Scenario& sc, KeyHandle h);

/// Parses a whole string as a finite number (trailing blanks allowed).
bool parse_finite_number(const std::string& text, double& out);

/// Parses "x y; x y; ..." into waypoints. Throws InputError.
std::vector<std::pair<double, double>> parse_waypoints(const std::string& text,
                                                       const std::string& where);

}  // namespace slipbench
