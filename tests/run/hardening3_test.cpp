// Issue 21: findings of a second hostile-user campaign on the files
// slipbench reads and writes, each a test that failed on the code before its
// fix (the through-the-binary ones can be run against an earlier build with
// SLIPBENCH_UNDER_TEST=path):
//
//  3. a NUL byte in a path: the C library ends a name at the first NUL, so
//     "victim\0.h5" wrote (and with --force first removed) "victim", and
//     "f.h5\0x" read f.h5. Refused by the library wherever a path reaches a
//     file function, whoever calls it (tests/python/test_hostile_inputs.py
//     has the Python side).
//  4. a damaged /trajectories group (one flipped bit in its header) listed
//     no trajectories, as a file that stores none;
//  6. a /runs row whose outcome is none of ours was counted and printed by
//     `report` as an outcome.
#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <set>

#include "../support/files.hpp"
#include "../support/proc.hpp"
#include "io/file_safety.hpp"
#include "io/journal.hpp"
#include "slipbench/io/results_file.hpp"
#include "slipbench/io/trajectory_file.hpp"
#include "slipbench/run/falsify.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/study/study_file.hpp"

using namespace slipbench;
using namespace slipbench::test;
namespace fs = std::filesystem;

namespace {

const char* kSmall = R"([study]
name = h3
runs = 6
seed = 5
[contact]
eps = choice(0, 1e-6)
[controller]
v_star = uniform(0.03, 0.08)
[path]
kind = circle
[sim]
t_end = 5
output_dt = 0.5
)";

std::string dir_for(const std::string& name) {
  return fresh_dir("hard3_", name);
}

/// The message of the InputError `f` throws ("" if it throws none, or
/// another exception's "other: ...").
template <class F>
std::string input_error(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("other: ") + e.what();
  }
  return "";
}

}  // namespace

// ---------------------------------------------------------------------------
// 3. NUL bytes in paths.

// An output named "victim\0.h5" is refused before anything is touched: with
// --force, run and falsify removed "victim" (taking it for the journal
// "victim\0.h5.journal") and wrote their journal there.
TEST(NulPaths, AnOutputWithANulIsRefusedAndNothingIsTouched) {
  const std::string d = dir_for("out");
  const std::string victim = write_file(d + "/victim", "precious\n");
  const std::string out = d + "/victim" + std::string(1, '\0') + ".h5";
  const std::string shown = "'" + d + "/victim\\x00.h5': a path may not contain a NUL byte";
  const Study st = make_study(parse_study_text(kSmall, "<test>"));
  for (const bool force : {false, true}) {
    RunOptions o;
    o.out = out;
    o.threads = 1;
    o.force = force;
    EXPECT_EQ(input_error([&] { run_study(st, o); }), shown) << "run, force " << force;
    FalsifyOptions fo;
    fo.budget = 3;
    RunSummary sum;
    // Without force the engine (src/run/engine.cpp) first refuses the output
    // as existing, quoting the name with its NUL; either way it is refused
    // before anything is written.
    const std::string f = input_error([&] { falsify(st, fo, o, &sum); });
    if (force)
      EXPECT_EQ(f, shown) << "falsify";
    else
      EXPECT_TRUE(f.rfind(d + "/victim\\x00.h5: ", 0) == 0) << "falsify: " << f;
    EXPECT_EQ(input_error([&] { check_output(out, force); }), shown);
    EXPECT_EQ(
        input_error([&] { write_trajectory_file(out, Trajectory{}, RunFields{}, kSmall, force); }),
        shown);
    EXPECT_EQ(bytes(victim), "precious\n") << "force " << force;
    EXPECT_EQ(listing(d), std::set<std::string>{"victim"}) << "force " << force;
  }
  // Also a name that is nothing yet: "n\0.h5" left a stray file "n".
  RunOptions o;
  o.out = d + "/n" + std::string(1, '\0') + ".h5";
  o.threads = 1;
  EXPECT_NE(input_error([&] { run_study(st, o); }).find("a path may not contain a NUL byte"),
            std::string::npos);
  EXPECT_EQ(listing(d), std::set<std::string>{"victim"});
}

// Inputs: "f.h5\0x" read f.h5, "s.ini\0x" read s.ini.
TEST(NulPaths, AnInputWithANulIsRefusedNotCutShort) {
  const std::string d = dir_for("in");
  const std::string study = write_file(d + "/s.ini", kSmall);
  RunOptions o;
  o.out = d + "/f.h5";
  o.threads = 1;
  run_study(make_study(read_study_file(study)), o);
  const std::string nul(1, '\0');
  EXPECT_EQ(input_error([&] { ResultsReader r(o.out + nul + "x"); }),
            "'" + o.out + "\\x00x': a path may not contain a NUL byte");
  EXPECT_EQ(input_error([&] { read_study_file(study + nul + "x"); }),
            "'" + study + "\\x00x': a path may not contain a NUL byte");
  EXPECT_NE(input_error([&] {
              merge_results(d + "/m.h5", {o.out + nul}, false);
            }).find("a path may not contain a NUL byte"),
            std::string::npos);
  EXPECT_NE(input_error([&] {
              replay_run(o.out + nul, 0, d + "/t.h5", false);
            }).find("a path may not contain a NUL byte"),
            std::string::npos);
  EXPECT_NE(input_error([&] {
              JournalWriter j(o.out + nul + ".journal", 1, 8);
            }).find("a path may not contain a NUL byte"),
            std::string::npos);
  EXPECT_EQ(listing(d), (std::set<std::string>{"s.ini", "f.h5"}));
}

// ---------------------------------------------------------------------------
// 4. A damaged /trajectories group.

// One bit flipped in the group's object header (its checksum then fails):
// trajectory_indices() listed none, as for a file that stores none, and
// slipbench.read_trajectory said "run K has no stored trajectory".
TEST(TrajectoriesGroup, DamagedIsAnErrorAbsentIsEmpty) {
  const std::string d = dir_for("group");
  const Study st = make_study(parse_study_text(kSmall, "<test>"));
  RunOptions o;
  o.out = d + "/none.h5";
  o.threads = 1;
  run_study(st, o);
  EXPECT_TRUE(ResultsReader(o.out).trajectory_indices().empty());
  StudyFile f = parse_study_text(kSmall, "<test>");
  apply_override(f, "study.trajectories=2");
  o.out = d + "/two.h5";
  run_study(make_study(f), o);
  EXPECT_EQ(ResultsReader(o.out).trajectory_indices().size(), 2u);
  haddr_t addr = HADDR_UNDEF;
  {
    const H5::H5File h(o.out, H5F_ACC_RDONLY);
    H5O_info_t info{};
    ASSERT_GE(H5Oget_info_by_name2(h.getId(), "trajectories", &info, H5O_INFO_BASIC, H5P_DEFAULT),
              0);
    addr = info.addr;
  }
  std::string data = bytes(o.out);
  ASSERT_EQ(data.substr(addr, 4), "OHDR");
  data[addr + 20] ^= 0x10;
  const std::string bad = write_file(d + "/bad.h5", data);
  const ResultsReader r(bad);  // /runs and the header are intact
  EXPECT_EQ(r.rows(), 6);
  const std::string m = input_error([&] { (void)r.trajectory_indices(); });
  EXPECT_EQ(m.rfind(bad + ": /trajectories is damaged: ", 0), 0u) << m;
  EXPECT_NE(m.find("checksum"), std::string::npos) << m;
}

// ---------------------------------------------------------------------------
// 6. An outcome that is not one.

namespace {

/// Rewrites the outcome of /runs row `row` in place through HDF5, which
/// recomputes the chunk's checksum: the file reads as intact, with an
/// outcome slipbench never writes.
void set_outcome(const std::string& path, hsize_t row, const std::string& outcome) {
  H5::H5File f(path, H5F_ACC_RDWR);
  H5::DataSet ds = f.openDataSet("runs");
  const H5::CompType t = ds.getCompType();
  const unsigned m = static_cast<unsigned>(t.getMemberIndex("outcome"));
  const std::size_t off = t.getMemberOffset(m), width = t.getMemberStrType(m).getSize();
  std::vector<char> rec(t.getSize());
  H5::DataSpace fs = ds.getSpace();
  const hsize_t one = 1;
  fs.selectHyperslab(H5S_SELECT_SET, &one, &row);
  const H5::DataSpace ms(1, &one);
  ds.read(rec.data(), t, ms, fs);
  std::memset(rec.data() + off, 0, width);
  std::memcpy(rec.data() + off, outcome.data(), std::min(width, outcome.size()));
  ds.write(rec.data(), t, ms, fs);
}

}  // namespace

// `report` printed "ok 4, exploded 1, ...". Every command that reads the
// rows refuses the file in one line naming the file, the row and run, the
// value and the outcomes there are (exit 2).
TEST(Outcomes, AnUnknownOutcomeIsRefusedByEveryReader) {
  const std::string d = dir_for("outcome");
  const std::string study = write_file(d + "/s.ini", kSmall);
  const std::string bad = d + "/bad.h5";
  ASSERT_TRUE(ran(run_child({"run", study, "--quiet", "--out", bad}, d)));
  set_outcome(bad, 3, "exploded");
  const std::string before = bytes(bad);
  std::string allowed;
  for (const std::string& o : outcome_names()) allowed += (allowed.empty() ? "" : ", ") + o;
  const std::string want =
      "slipbench: " + bad + ": /runs row 3 (run 3) has outcome 'exploded'; allowed: " + allowed;
  const std::vector<std::vector<std::string>> cmds = {
      {"report", bad},
      {"report", bad, "--json"},
      {"report", bad, "--by", "path.kind"},
      {"merge", d + "/merged.h5", bad},
      {"replay", bad, "--run", "3", "--out", d + "/t.h5"},
      {"run", study, "--resume", "--quiet", "--out", bad},
  };
  for (const auto& c : cmds) {
    std::string out, err;
    const Exit e = run_child(c, d, &out, &err);
    EXPECT_TRUE(e.is(2)) << c[0] << ": exit " << e.code << ": " << err;
    EXPECT_TRUE(one_line_error(err)) << c[0];
    EXPECT_EQ(err.rfind(want, 0), 0u) << c[0] << ": " << err;
    EXPECT_EQ(out.find("exploded"), std::string::npos) << c[0] << ": " << out;
  }
  EXPECT_EQ(bytes(bad), before) << "a reader modified the file";
  EXPECT_FALSE(fs::exists(d + "/merged.h5"));
  EXPECT_FALSE(fs::exists(d + "/t.h5"));
  // An outcome of ours is read as before.
  set_outcome(bad, 3, "left_tube");
  std::string err;
  EXPECT_TRUE(run_child({"report", bad}, d, nullptr, &err).is(0)) << err;
}
