// The study runner end to end, through the real binary: determinism across
// thread counts and shards, resume after a real `kill -9`, replay bit for
// bit, and bad inputs that must not corrupt an existing output.
#include "slipbench/run/runner.hpp"

#include <H5Cpp.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>

#include "../support/proc.hpp"
#include "slipbench/io/results_file.hpp"
#include "slipbench/run/boundary.hpp"
#include "slipbench/run/replay.hpp"

extern char** environ;
using namespace slipbench;
using slipbench::test::rows_without_timing;
namespace fs = std::filesystem;

namespace {

std::string tmp(const std::string& name) {
  return testing::TempDir() + "/runner_" + name;
}

int run(const std::string& args, std::string* err = nullptr) {
  const std::string errf = tmp("err.txt");
  const std::string cmd = std::string(SLIPBENCH_BINARY) + " " + args + " >/dev/null 2>" + errf;
  const int st = std::system(cmd.c_str());
  if (err) {
    std::ifstream e(errf);
    err->assign(std::istreambuf_iterator<char>(e), {});
  }
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// A small, fast study: short runs on every path kind, several outcomes.
const char* kStudy = R"(
[study]
name = small
runs = 48
seed = 7
trajectories = 2
[contact]
eps = choice(0, loguniform(1e-9, 1e-3))
D0 = loguniform(0.5, 2)
[controller]
v_star = uniform(0.03, 0.09)
R = 0.3
[path]
kind = choice(rhombus, circle, spline)
fillet = choice(0, 0.5)
radius = uniform(2, 3)
[initial]
d0 = uniform(-0.1, 0.1)
alpha0 = uniform(-0.2, 0.2)
[sim]
t_end = 40
output_dt = 0.5
)";

std::string study_file() {
  const std::string p = tmp("small.ini");
  std::ofstream(p) << kStudy;
  return p;
}

}  // namespace

bool ran(int status) {
  return status == 0 || status == 1;
}  // 1: some runs not ok

TEST(Runner, IdenticalForOneAndTwoThreadsAndForShards) {
  const std::string st = study_file();
  ASSERT_TRUE(ran(run("run " + st + " --threads 1 --force --quiet --out " + tmp("t1.h5"))));
  ASSERT_TRUE(ran(run("run " + st + " --threads 2 --force --quiet --out " + tmp("t2.h5"))));
  const auto a = rows_without_timing(tmp("t1.h5"));
  const auto b = rows_without_timing(tmp("t2.h5"));
  ASSERT_EQ(a.size(), 48u);
  EXPECT_TRUE(a == b) << "threads 1 vs 2 differ";
  // Rows are sorted by index, and trajectories of the 2 worst are stored.
  {
    ResultsReader r(tmp("t1.h5"));
    std::vector<unsigned char> buf;
    r.read(0, r.rows(), buf);
    for (long i = 0; i < r.rows(); ++i)
      EXPECT_EQ(r.schema().index(buf.data() + i * r.schema().row_size()), i);
    EXPECT_EQ(r.trajectory_indices().size(), 2u);
    EXPECT_TRUE(r.meta().complete);
    EXPECT_EQ(r.meta().runs_planned, 48);
  }
  // Three shards as separate processes, then merge: equals the unsharded run.
  for (int i = 0; i < 3; ++i)
    ASSERT_TRUE(ran(run("run " + st + " --shard " + std::to_string(i) +
                        "/3 --force --quiet --out " + tmp("s" + std::to_string(i) + ".h5"))));
  fs::remove(tmp("merged.h5"));
  ASSERT_EQ(run("merge " + tmp("merged.h5") + " " + tmp("s0.h5") + " " + tmp("s1.h5") + " " +
                tmp("s2.h5")),
            0);
  EXPECT_TRUE(rows_without_timing(tmp("merged.h5")) == a) << "shard+merge differs";
  ResultsReader m(tmp("merged.h5")), u(tmp("t1.h5"));
  EXPECT_EQ(m.trajectory_indices(), u.trajectory_indices());
  EXPECT_EQ(m.meta().study_text, u.meta().study_text);
}

TEST(Runner, ResumeAfterKillNineEqualsUninterrupted) {
  const std::string st = study_file();
  const std::string ref = tmp("ref.h5"), out = tmp("killed.h5");
  ASSERT_TRUE(ran(run("run " + st + " --runs 80 --threads 1 --force --quiet --out " + ref)));
  for (int trial = 0; trial < 2; ++trial) {
    fs::remove(out);
    fs::remove(out + ".journal");
    const std::string bin = SLIPBENCH_BINARY;
    std::vector<std::string> argv_s = {bin,         "run", st,        "--runs", "80",
                                       "--threads", "1",   "--quiet", "--out",  out};
    std::vector<char*> argv;
    for (auto& x : argv_s) argv.push_back(x.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    pid_t pid;
    ASSERT_EQ(posix_spawn(&pid, bin.c_str(), &fa, nullptr, argv.data(), environ), 0);
    // Kill -9 once some rows are journaled (a different moment each trial).
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    const std::uintmax_t want = 24 + (10 + 20 * trial) * 1500;
    std::error_code ec;
    while (std::chrono::steady_clock::now() < deadline) {
      if (fs::exists(out + ".journal", ec) && fs::file_size(out + ".journal", ec) > want) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    posix_spawn_file_actions_destroy(&fa);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before it could be killed";
    ASSERT_TRUE(ran(run("run " + st + " --runs 80 --threads 2 --resume --quiet --out " + out)));
    EXPECT_TRUE(rows_without_timing(out) == rows_without_timing(ref)) << "trial " << trial;
    EXPECT_FALSE(fs::exists(out + ".journal"));
  }
}

TEST(Runner, ReplayReproducesRowBitForBit) {
  const std::string st = study_file();
  ASSERT_TRUE(ran(run("run " + st + " --force --quiet --out " + tmp("r.h5"))));
  ResultsReader r(tmp("r.h5"));
  std::vector<unsigned char> buf;
  r.read(0, r.rows(), buf);
  const RowSchema& s = r.schema();
  for (long k : {0L, 17L, 47L}) {
    ASSERT_EQ(run("replay " + tmp("r.h5") + " --run " + std::to_string(k) + " --force --out " +
                  tmp("k.h5")) <= 1,
              true);
    H5::H5File f(tmp("k.h5"), H5F_ACC_RDONLY);
    H5::Group g = f.openGroup("trajectory");
    const unsigned char* row = buf.data() + k * s.row_size();
    int compared = 0;
    for (int i = 0; i < static_cast<int>(s.fields().size()); ++i) {
      const RowField& fd = s.fields()[i];
      if (RowSchema::is_timing(fd.name) || !g.attrExists(fd.name)) continue;
      H5::Attribute a = g.openAttribute(fd.name);
      if (fd.kind == RowField::Kind::kStr) {
        std::string v;
        a.read(a.getStrType(), v);
        EXPECT_EQ(v, s.text(row, i)) << fd.name << " run " << k;
      } else {
        double v;
        a.read(H5::PredType::NATIVE_DOUBLE, &v);
        const double w = s.number(row, i);
        EXPECT_TRUE((std::isnan(v) && std::isnan(w)) || std::memcmp(&v, &w, 8) == 0)
            << fd.name << " run " << k << ": " << v << " vs " << w;
      }
      ++compared;
    }
    EXPECT_GT(compared, 60);
  }
}

TEST(Runner, BadFilesAndStudiesFailCleanlyWithoutTouchingOutput) {
  const std::string st = study_file();
  const std::string good = tmp("good.h5");
  ASSERT_TRUE(ran(run("run " + st + " --runs 4 --force --quiet --out " + good)));
  const auto before = fs::last_write_time(good);
  const auto size = fs::file_size(good);
  std::string err;
  // An existing output is not overwritten without --force.
  EXPECT_EQ(run("run " + st + " --runs 4 --quiet --out " + good, &err), 2) << err;
  EXPECT_NE(err.find("--force"), std::string::npos) << err;
  // Bad study files.
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"[nosuch]\nx = 1\n", "nosuch"},
      {"[contact]\nepsilon = 1\n", "contact.epsilon"},
      {"[contact]\neps = uniform(1e-3)\n", "contact.eps"},
      {"[contact]\neps = uniform(2, 1)\n", "contact.eps"},
      {"[study]\nruns = 0\n", "study.runs"},
      {"[contact]\neps = grid(0, 1e-6)\n", "grid"},
      {"[contact]\neps = lognormal(0, 1)\n", "contact.eps"},
  };
  int i = 0;
  for (const auto& [text, key] : bad) {
    const std::string f = tmp("bad" + std::to_string(i++) + ".ini");
    std::ofstream(f) << text;
    EXPECT_EQ(run("run " + f + " --force --quiet --out " + good, &err), 2) << text << err;
    EXPECT_NE(err.find(key), std::string::npos) << err;
  }
  // Bad files to report/merge/replay: missing (3), not HDF5 (2), HDF5 but not ours (2).
  std::ofstream(tmp("junk.h5")) << "not an hdf5 file";
  {
    H5::H5File foreign(tmp("foreign.h5"), H5F_ACC_TRUNC);
    foreign.createGroup("something");
  }
  EXPECT_EQ(run("report " + tmp("missing.h5"), &err), 3) << err;
  EXPECT_EQ(run("report " + tmp("junk.h5"), &err), 2) << err;
  EXPECT_EQ(run("report " + tmp("foreign.h5"), &err), 2) << err;
  EXPECT_EQ(run("replay " + tmp("foreign.h5") + " --run 0 --out " + tmp("x.h5"), &err), 2) << err;
  EXPECT_EQ(run("merge " + tmp("m.h5") + " " + good + " " + tmp("junk.h5"), &err), 2) << err;
  // Shards of different studies do not merge.
  ASSERT_TRUE(
      ran(run("run " + st + " --runs 4 --seed 99 --force --quiet --out " + tmp("other.h5"))));
  EXPECT_EQ(run("merge " + tmp("m2.h5") + " " + good + " " + tmp("other.h5"), &err), 2) << err;
  EXPECT_FALSE(fs::exists(tmp("m2.h5")));
  // --resume into a file of another study is refused.
  EXPECT_EQ(run("run " + st + " --runs 4 --seed 5 --resume --quiet --out " + good, &err), 2) << err;
  EXPECT_EQ(fs::last_write_time(good), before);
  EXPECT_EQ(fs::file_size(good), size);
  EXPECT_EQ(run("report " + good, &err), 0) << err;
}

// A study in which every run fails still writes a complete file and a report.
TEST(Runner, StudyWhereEveryRunFailsStillWritesFileAndReport) {
  const std::string f = tmp("allfail.ini");
  std::ofstream(f) << "[study]\nruns = 12\n[sim]\nmax_steps = 1\nt_end = 10\n"
                      "[controller]\nv_star = uniform(0.02, 0.05)\n";
  std::string err;
  EXPECT_EQ(run("run " + f + " --force --quiet --out " + tmp("allfail.h5"), &err), 1) << err;
  ResultsReader r(tmp("allfail.h5"));
  EXPECT_EQ(r.rows(), 12);
  EXPECT_TRUE(r.meta().complete);
  std::vector<unsigned char> buf;
  r.read(0, r.rows(), buf);
  const int fo = r.schema().find("outcome");
  for (long i = 0; i < r.rows(); ++i)
    EXPECT_EQ(r.schema().text(buf.data() + i * r.schema().row_size(), fo), "step_limit");
  EXPECT_EQ(run("report " + tmp("allfail.h5") + " --json", &err), 0) << err;
}

// Results format 4 pairs a grid study's replicates; a format-3 file's grid
// runs drew by run index. Such a file keeps its own streams: replay
// re-simulates run K with the draw by index (here the file's rows are
// format 4's, so the replayed record differs and says so), and --resume
// and merge refuse it with one line.
TEST(Runner, Format3GridFileKeepsItsStreamsAndIsNotResumed) {
  const std::string st = tmp("grid.ini"), out = tmp("grid.h5");
  std::ofstream(st) << "[study]\nruns = 4\nseed = 3\nsampler = grid\n[controller]\n"
                       "kv = grid(0.5, 1)\nv_star = uniform(0.03, 0.09)\n[path]\nkind = circle\n"
                       "[sim]\nt_end = 10\n";
  fs::remove(out);
  ASSERT_TRUE(ran(run("run " + st + " --quiet --out " + out)));
  // Replay of the format-4 file: identical.
  const ReplayResult same = replay_run(out, 5, tmp("r5.h5"), true);
  EXPECT_TRUE(same.stored);
  EXPECT_TRUE(same.differing.empty());
  {
    H5::H5File f(out, H5F_ACC_RDWR);
    H5::Attribute a = f.openAttribute("format_version");
    const int three = 3;
    a.write(H5::PredType::NATIVE_INT, &three);
  }
  EXPECT_EQ(ResultsReader(out).meta().format_version, 3);
  // Run 5 is replicate 1 of grid point 1. Replay takes the random keys from
  // the row's stored u point (format 3 has them), and the run's own stream
  // and replicate from the format's rule: format 3's is the run index, so
  // the replayed replicate (5) differs from this format-4 row's (1), and
  // nothing else does.
  const ReplayResult old = replay_run(out, 5, tmp("r5old.h5"), true);
  EXPECT_TRUE(old.stored);
  EXPECT_EQ(old.differing, std::vector<std::string>{"replicate"});
  std::string err;
  EXPECT_EQ(run("run " + st + " --quiet --resume --out " + out, &err), 2);
  EXPECT_NE(err.find("--resume: results format 3 (an earlier slipbench) drew a grid study's"),
            std::string::npos)
      << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1);
  EXPECT_EQ(run("merge " + tmp("m.h5") + " " + out + " --force", &err), 2);
  EXPECT_NE(err.find("results format 3"), std::string::npos) << err;
}
