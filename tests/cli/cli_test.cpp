// The command line as a user meets it: `simulate` writes a readable
// trajectory file; bad input exits 2 (I/O 3) with one line naming the key and
// the value.
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace {

struct Result {
  int status;
  std::string err;
  std::string out;
};

Result run(const std::string& args) {
  const std::string errf = testing::TempDir() + "/cli_err.txt";
  const std::string cmd = std::string(SLIPBENCH_BINARY) + " " + args + " 2>" + errf;
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  std::ifstream e(errf);
  r.err.assign(std::istreambuf_iterator<char>(e), {});
  return r;
}

std::string write_study(const std::string& name, const std::string& text) {
  const std::string path = testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

const std::string kStudies = std::string(SLIPBENCH_TEST_DATA) + "/../../studies/";

// The width a line takes on the user's terminal, with each path the user
// typed counted as its file name only: the report must fit 100 columns
// whatever directory the checkout or the output lives in (CI clones to a
// longer path than a developer's).
std::size_t width(std::string line, const std::vector<std::string>& paths) {
  for (const std::string& p : paths) {
    const std::string name = std::filesystem::path(p).filename().string();
    for (std::size_t at; (at = line.find(p)) != std::string::npos;)
      line.replace(at, p.size(), name);
  }
  return line.size();
}

}  // namespace

TEST(Cli, SimulateWritesReadableTrajectory) {
  const std::string out = testing::TempDir() + "/t.h5";
  std::filesystem::remove(out);
  const Result r = run("simulate " + kStudies + "single_circle.ini --out " + out);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("outcome     ok"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("bound_ratio"), std::string::npos);
  H5::H5File f(out, H5F_ACC_RDONLY);
  H5::DataSet t = f.openDataSet("trajectory/t");
  hsize_t n = 0;
  t.getSpace().getSimpleExtentDims(&n);
  EXPECT_EQ(n, 1201u);  // t_end = 120 s at output_dt = 0.1 s
  for (const char* c : {"x1", "x2", "theta", "mu1", "s", "d", "alpha", "e2", "e3", "V", "vn_c",
                        "omega_c", "u1", "u2", "y1", "y2"})
    EXPECT_NO_THROW(f.openDataSet(std::string("trajectory/") + c)) << c;
  H5::Group g = f.openGroup("trajectory");
  EXPECT_TRUE(g.attrExists("bound_ratio"));
  EXPECT_TRUE(g.attrExists("contact.eps"));
  EXPECT_TRUE(g.attrExists("outcome"));
  EXPECT_NO_THROW(f.openDataSet("study"));
}

TEST(Cli, SetOverridesAKey) {
  const std::string out = testing::TempDir() + "/t2.h5";
  const Result r =
      run("simulate " + kStudies + "single_circle.ini --set contact.eps=1e-3 --force --out " + out);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("eps = 0.001"), std::string::npos) << r.out;
}

TEST(Cli, BadInputExitsTwoWithOneLineNamingKeyAndValue) {
  struct Case {
    std::string study, set, key, value;
  };
  const std::vector<Case> cases = {
      {"[contact]\nepsilon = 1\n", "", "contact.epsilon", ""},
      {"[contact]\neps = abc\n", "", "contact.eps", "abc"},
      {"[contact]\neps = -1e-3\n", "", "contact.eps", "-1e-3"},
      {"[contact]\nD0 = -2\n", "", "contact.D0", "-2"},
      {"[contact]\nD = 100\nG = -5\n", "", "contact.G", "-5"},
      {"[contact]\neps = 1e-3\nD = 100\nG = 50\n", "", "contact.eps", "1e-3"},
      {"[controller]\nv_star = 0\n", "", "controller.v_star", "0"},
      {"[controller]\nv_star = -0.1\n", "", "controller.v_star", "-0.1"},
      {"[contact]\neps = loguniform(1e-9, 1e-3)\n", "", "contact.eps", "loguniform(1e-9, 1e-3)"},
      {"[nosuch]\nx = 1\n", "", "nosuch", ""},
      {"[path]\nkind = square\n", "", "path.kind", "square"},
      {"", "--set controller.v_star=-1", "controller.v_star", "-1"},
      {"", "--set sim.bogus=3", "sim.bogus", ""},
  };
  int i = 0;
  for (const Case& c : cases) {
    const std::string f = write_study("bad" + std::to_string(i++) + ".ini", c.study);
    const Result r = run("simulate " + f + " " + c.set + " --out " + testing::TempDir() + "/x.h5");
    EXPECT_EQ(r.status, 2) << c.study << c.set << " -> " << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(c.key), std::string::npos) << r.err;
    if (!c.value.empty()) {
      EXPECT_NE(r.err.find("'" + c.value + "'"), std::string::npos) << r.err;
    }
    if (!c.set.empty()) continue;
    EXPECT_NE(r.err.find(f), std::string::npos) << "names the file: " << r.err;
  }
}

TEST(Cli, UnwritableOutputExitsThreeAndMissingStudyToo) {
  const Result a = run("simulate " + kStudies + "single_circle.ini --out /nonexistent/dir/t.h5");
  EXPECT_EQ(a.status, 3) << a.err;
  EXPECT_EQ(lines(a.err), 1);
  EXPECT_NE(a.err.find("/nonexistent/dir"), std::string::npos);
  const Result b = run("simulate /nonexistent/study.ini --out " + testing::TempDir() + "/t.h5");
  EXPECT_EQ(b.status, 3) << b.err;
  const Result c = run("simulate " + kStudies + "single_circle.ini");
  EXPECT_EQ(c.status, 2) << "--out is required: " << c.err;
}

TEST(Cli, FailedRunExitsOneAndStillWritesItsFile) {
  const std::string out = testing::TempDir() + "/paper.h5";
  std::filesystem::remove(out);
  const Result r = run("simulate " + kStudies + "paper_rhombus.ini --out " + out);
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.out.find("left_tube"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::exists(out));
}

// The report `run` and `report` print: compact by default (it fits a
// terminal), every stratum with --full, the same JSON either way.
TEST(Cli, ReportIsCompactByDefaultAndFullOnRequest) {
  const std::string out = testing::TempDir() + "/compact.h5";
  const std::string ini = kStudies + "falsify_example.ini";
  const Result r = run("run " + ini + " --runs 40 --quiet --force --out " + out);
  ASSERT_TRUE(r.status == 0 || r.status == 1) << r.err;
  // The first two lines are run's own summary (within 100 columns too); the
  // report follows.
  const std::size_t nl2 = r.out.find('\n', r.out.find('\n') + 1);
  for (std::size_t start = 0, nl; (nl = r.out.find('\n', start)) != std::string::npos;
       start = nl + 1)
    EXPECT_LE(width(r.out.substr(start, nl - start), {ini, out}), 100u)
        << r.out.substr(start, nl - start);
  const std::string report = r.out.substr(nl2 + 1);
  EXPECT_LE(lines(report), 40) << report;
  EXPECT_NE(report.find("(--full lists all "), std::string::npos) << report;
  EXPECT_NE(report.find("; figures: slipbench plot "), std::string::npos) << report;
  const Result again = run("report " + out);
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_EQ(again.out, report);

  const Result full = run("report " + out + " --full");
  ASSERT_EQ(full.status, 0) << full.err;
  EXPECT_NE(full.out.find("Per stratum, among ok runs"), std::string::npos) << full.out;
  EXPECT_EQ(full.out.find("not shown"), std::string::npos) << full.out;
  const Result json = run("report " + out + " --json");
  const Result json_full = run("report " + out + " --json --full");
  ASSERT_EQ(json.status, 0) << json.err;
  EXPECT_EQ(json.out, json_full.out);
  // One line per stratum key in the JSON, one stratum per "rhombus" line of
  // --full's table (this study has rhombi only).
  std::size_t strata = 0, rows = 0;
  for (std::size_t p = 0; (p = json.out.find("{\"key\": ", p)) != std::string::npos; ++p) ++strata;
  for (std::size_t p = 0; (p = full.out.find("\nrhombus ", p)) != std::string::npos; ++p) ++rows;
  EXPECT_GT(strata, 1u);
  EXPECT_EQ(rows, strata) << full.out;

  const Result run_full = run("run " + ini + " --runs 40 --quiet --force --out " + out + " --full");
  EXPECT_NE(run_full.out.find("Per stratum, among ok runs"), std::string::npos) << run_full.out;
  const Result both = run("report " + out + " --full --compare path.kind");
  EXPECT_EQ(both.status, 2);
  EXPECT_EQ(lines(both.err), 1) << both.err;
}
