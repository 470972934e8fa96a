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
//     `report` as an outcome;
//  7. ';' comments, which docs/INTERFACE.md 3.1 promised, were refused
//     ("; note = x" became the key 'study.; note', reported on line 0) or,
//     inline, kept in the value (Boost's parse_config_file knew only '#').
#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "../support/files.hpp"
#include "../support/proc.hpp"
#include "io/journal.hpp"
#include "slipbench/io/results_file.hpp"
#include "slipbench/io/trajectory_file.hpp"
#include "slipbench/run/boundary.hpp"
#include "slipbench/run/falsify.hpp"
#include "slipbench/run/replay.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/study/study_file.hpp"
#include "util/file_safety.hpp"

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
    // The engine (src/run/engine.cpp) checks the path before anything else.
    EXPECT_EQ(input_error([&] { falsify(st, fo, o, &sum); }), shown) << "falsify, force " << force;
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

// ---------------------------------------------------------------------------
// 7. Study-file comments and line numbers.

namespace {

std::vector<std::pair<std::string, std::string>> entries_of(const std::string& text) {
  std::vector<std::pair<std::string, std::string>> v;
  for (const StudyEntry& e : parse_study_text(text, "x.ini").entries)
    v.emplace_back(e.key, e.value);
  return v;
}

using Entries = std::vector<std::pair<std::string, std::string>>;

}  // namespace

TEST(StudyComments, SemicolonAndHashCommentsWholeLineAndInline) {
  EXPECT_EQ(entries_of("[study]\nruns = 3\n; note = x\n; a note without '='\n  ; indented\n"),
            (Entries{{"study.runs", "3"}}));
  EXPECT_EQ(entries_of("[study]\nruns = 3 ; note\nseed = 4\t; tab before\nname = a # hash\n"
                       "trajectories = 1#no blank needed for '#'\n"),
            (Entries{{"study.runs", "3"},
                     {"study.seed", "4"},
                     {"study.name", "a"},
                     {"study.trajectories", "1"}}));
  // A ';' not after a blank is text, as in a waypoint list.
  EXPECT_EQ(entries_of("[study]\nname = a;b\n"), (Entries{{"study.name", "a;b"}}));
  // Section headers take comments too; their names are trimmed.
  EXPECT_EQ(entries_of("[ path ] ; the path\nkind = circle\n[sim] # horizon\nt_end = 5\n"),
            (Entries{{"path.kind", "circle"}, {"sim.t_end", "5"}}));
  // "key = ; x" has no value (the comment is all there is).
  EXPECT_EQ(input_error([] { entries_of("[study]\nruns = 3\n\nseed = ; later\n"); }),
            "x.ini:4: key 'study.seed' has no value");
}

// Kept from Boost's parser: a value is everything after the first '=',
// blanks (and a CR) are trimmed, quotes around a value are removed and keep
// what they hold; a '#' is a comment outside quotes (Boost cut it even
// inside them, leaving a stray quote).
TEST(StudyComments, ValuesAsBefore) {
  EXPECT_EQ(entries_of("[study]\nname = a=b\n"), (Entries{{"study.name", "a=b"}}));
  EXPECT_EQ(entries_of("[path]\n\tkind\t=\tcircle \t\r\n"), (Entries{{"path.kind", "circle"}}));
  EXPECT_EQ(entries_of("[path]\nkind = ' circle '\n"), (Entries{{"path.kind", " circle "}}));
  EXPECT_EQ(entries_of("[study]\nname = \"a # b ; c\" ; comment\n"),
            (Entries{{"study.name", "a # b ; c"}}));
  EXPECT_EQ(input_error([] { entries_of("[path]\nkind = \"circle\n"); }),
            "x.ini:2: key 'path.kind' = '\"circle': the quote \" is not closed");
  EXPECT_EQ(input_error([] { entries_of("[path]\nkind = \"circle\" x\n"); }),
            "x.ini:2: key 'path.kind' = '\"circle\" x': text after the closing quote \"; only a "
            "comment ('#' or ';') may follow it");
}

// path.waypoints separates its points with ';': unquoted, "; " after a blank
// is refused (never cut short at a would-be comment); quoted, anything goes.
TEST(StudyComments, WaypointsKeepTheirSemicolons) {
  const std::string wp = "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6";
  EXPECT_EQ(entries_of("[path]\nkind = spline\nwaypoints = " + wp + "\n"),
            (Entries{{"path.kind", "spline"}, {"path.waypoints", wp}}));
  EXPECT_EQ(entries_of("[path]\nwaypoints = \"0 0 ; 3 0; 3 3\" ; three points\n"),
            (Entries{{"path.waypoints", "0 0 ; 3 0; 3 3"}}));
  EXPECT_EQ(entries_of("[path]\nwaypoints = " + wp + " # a comment\n"),
            (Entries{{"path.waypoints", wp}}));
  for (const std::string& v :
       std::vector<std::string>{wp + " ; a comment", "2.5 0 ; 0.8 2.1; -1.9 1.7"}) {
    const std::string m = input_error([&] { entries_of("[path]\n\nwaypoints = " + v + "\n"); });
    EXPECT_EQ(m.rfind("x.ini:3: key 'path.waypoints' = '" + v + "': ';' separates waypoints", 0),
              0u)
        << m;
    EXPECT_NE(m.find("quote the value"), std::string::npos) << m;
    EXPECT_NE(m.find("a line of its own"), std::string::npos) << m;
  }
}

// Every message names the line it is about (an unknown key was on line 0
// when Boost's key did not match the pre-scan's).
TEST(StudyComments, MessagesCarryTheirLine) {
  EXPECT_EQ(input_error([] {
              entries_of("[study]\nruns = 1\n; note = x\nnote = y\n");
            }).rfind("x.ini:4: unknown key 'study.note'", 0),
            0u);
  EXPECT_EQ(input_error([] {
              entries_of("# c\n[ path ]\nkindd = circle\n");
            }).rfind("x.ini:3: unknown key 'path.kindd'", 0),
            0u);
  EXPECT_EQ(input_error([] { entries_of("[sim]\nt_end = 1\n\nt_end = 2\n"); }),
            "x.ini:4: duplicate key 'sim.t_end' (first set on line 2)");
  EXPECT_EQ(input_error([] { entries_of("[sim]\nt_end 5\n"); }),
            "x.ini:2: expected 'key = value', got 't_end 5'");
  EXPECT_EQ(input_error([] { entries_of("[sim]\nt_end ; = 5\n"); }),
            "x.ini:2: expected 'key = value', got 't_end ; = 5'");
  EXPECT_EQ(input_error([] { entries_of("t_end = 5\n"); }),
            "x.ini:1: key 't_end' outside any [section]");
  EXPECT_EQ(
      input_error([] { entries_of("\n[simm]\n"); }).rfind("x.ini:2: unknown section [simm]", 0),
      0u);
  const StudyFile f =
      parse_study_text("# c\n\n[sim] ; s\nt_end = 5 ; c\n\n  output_dt = 1\n", "x.ini");
  ASSERT_EQ(f.entries.size(), 2u);
  EXPECT_EQ(f.entries[0].where, "x.ini:4");
  EXPECT_EQ(f.entries[1].where, "x.ini:6");
}

// The shipped studies read as they did with Boost's parser (every entry of
// every studies/**/*.ini was compared once, by hand, against the build
// before the change; a few are pinned here), and each entry's line is the
// one that sets it.
TEST(StudyComments, ShippedStudiesReadAsBefore) {
  const fs::path dir = fs::path(SLIPBENCH_TEST_DATA) / ".." / ".." / "studies";
  int files = 0;
  for (const auto& de : fs::recursive_directory_iterator(dir)) {
    if (de.path().extension() != ".ini") continue;
    ++files;
    const StudyFile f = read_study_file(de.path().string());
    EXPECT_FALSE(f.entries.empty()) << de.path();
    std::vector<std::string> lines;
    {
      std::ifstream in(de.path());
      for (std::string l; std::getline(in, l);) lines.push_back(l);
    }
    for (const StudyEntry& e : f.entries) {
      const long n = std::stol(e.where.substr(e.where.rfind(':') + 1));
      ASSERT_TRUE(n >= 1 && n <= static_cast<long>(lines.size())) << e.where;
      const std::string name = e.key.substr(e.key.find('.') + 1);
      EXPECT_EQ(lines[n - 1].find(name), lines[n - 1].find_first_not_of(" \t")) << e.where;
    }
  }
  EXPECT_GE(files, 13);
  auto entries = [&](const char* name) {
    Entries v;
    for (const StudyEntry& e : read_study_file((dir / name).string()).entries)
      v.emplace_back(e.key, e.value);
    return v;
  };
  auto value = [](const Entries& v, const std::string& k) {
    for (const auto& [key, val] : v)
      if (key == k) return val;
    return std::string("<absent>");
  };
  const Entries tik = entries("tikhonov.ini"), def = entries("default.ini"),
                laws = entries("laws.ini"), custom = entries("custom_example.ini");
  EXPECT_EQ(tik.size(), 17u);
  EXPECT_EQ(value(tik, "path.waypoints"),
            "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6");
  EXPECT_EQ(def.size(), 25u);
  EXPECT_EQ(value(def, "contact.eps"),
            "choice(0, loguniform(1e-9, 1e-2), loguniform(1e-9, 1e-2), loguniform(1e-9, 1e-2))");
  EXPECT_EQ(value(def, "study.name"), "default");
  EXPECT_EQ(laws.size(), 14u);
  EXPECT_EQ(value(laws, "controller.law"), "grid(pena2014, samson, kanayama)");
  EXPECT_EQ(custom.size(), 20u);
  EXPECT_EQ(value(custom, "initial.d0"), "normal(0, 0.05)");
}
