// falsify and estimate --workers (issue 25, point 3) on this machine, the
// workers `slipbench worker` processes: the results file is the one the
// single process writes (every object, /runs' timing field and the creation
// time apart) for 1, 2 and 3 workers, with a worker killed mid-batch (its
// chunk computed again), after kill -9 of the coordinator and --resume, and
// after SIGINT and --resume; a worker of another version or protocol, a
// command that starts none, a bug inside a worker and bad --workers values
// are refused with one line.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/stat.h>

#include <filesystem>
#include <map>
#include <random>

#include "../support/files.hpp"
#include "../support/proc.hpp"

using namespace slipbench;
using namespace slipbench::test;
namespace fs = std::filesystem;

namespace {

// falsify_test's study: rhombi of 20 s, about 25 ms a run.
const char* kStudy = R"([study]
name = wk
seed = 3
[controller]
v_star = uniform(0.02, 0.1)
R = 0.2
[path]
kind = rhombus
fillet = uniform(0.25, 1)
diag1 = uniform(5, 8)
[initial]
d0 = uniform(-0.1, 0.1)
alpha0 = uniform(-0.2, 0.2)
[sim]
t_end = 20
output_dt = 0.5
)";

std::string dir_for(const std::string& name) {
  return fresh_dir("worker_", name);
}

/// The bytes of a dataset or attribute's value (a variable-length string as
/// its text: its pointer would differ between files).
template <class Read>
std::string value_bytes(hid_t type, hid_t space, Read read) {
  if (H5Tis_variable_str(type) > 0) {
    char* s = nullptr;
    hid_t mt = H5Tcopy(H5T_C_S1);
    H5Tset_size(mt, H5T_VARIABLE);
    read(mt, &s);
    std::string v = s ? s : "";
    H5free_memory(s);
    H5Tclose(mt);
    return v;
  }
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  std::string v(static_cast<std::size_t>(n) * H5Tget_size(type), '\0');
  if (!v.empty()) read(type, v.data());
  return v;
}

herr_t on_attr(hid_t o, const char* name, const H5A_info_t*, void* data) {
  auto& out = *static_cast<std::map<std::string, std::string>*>(data);
  // The file's creation time, and a stored run's timing, differ between any
  // two runs of a study.
  if (std::string(name) == "created" || RowSchema::is_timing(name)) return 0;
  const hid_t a = H5Aopen(o, name, H5P_DEFAULT);
  const hid_t t = H5Aget_type(a), s = H5Aget_space(a);
  out[std::string("@") + name] =
      value_bytes(t, s, [&](hid_t mt, void* buf) { return H5Aread(a, mt, buf); });
  H5Sclose(s);
  H5Tclose(t);
  H5Aclose(a);
  return 0;
}

herr_t on_link(hid_t g, const char* name, const H5L_info_t*, void* data) {
  auto& out = *static_cast<std::map<std::string, std::string>*>(data);
  const hid_t o = H5Oopen(g, name, H5P_DEFAULT);
  std::map<std::string, std::string> attrs;
  H5Aiterate2(o, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, on_attr, &attrs);
  for (const auto& [k, v] : attrs) out[name + k] = v;
  // /runs is compared without its timing field (rows_without_timing).
  if (H5Iget_type(o) == H5I_DATASET && std::string(name) != "runs") {
    const hid_t t = H5Dget_type(o), s = H5Dget_space(o);
    out[name] = value_bytes(t, s, [&](hid_t mt, void* buf) {
      return H5Dread(o, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
    });
    H5Sclose(s);
    H5Tclose(t);
  }
  H5Oclose(o);
  return 0;
}

/// Every object of a results file as bytes: /search or /levels, the stored
/// trajectories, every attribute, /runs without its timing field.
std::map<std::string, std::string> contents(const std::string& path) {
  std::map<std::string, std::string> out;
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) {
    ADD_FAILURE() << "cannot open " << path;
    return out;
  }
  H5Aiterate2(f, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr, on_attr, &out);
  H5Lvisit(f, H5_INDEX_NAME, H5_ITER_NATIVE, on_link, &out);
  H5Fclose(f);
  long k = 0;
  for (const std::string& row : rows_without_timing(path)) out["runs/" + std::to_string(k++)] = row;
  return out;
}

/// "" if the files are the same (contents), else the first object that differs.
std::string first_difference(const std::string& a, const std::string& b) {
  const auto x = contents(a), y = contents(b);
  for (const auto& [k, v] : x) {
    const auto it = y.find(k);
    if (it == y.end()) return k + " only in " + a;
    if (it->second != v) return k;
  }
  for (const auto& [k, v] : y)
    if (!x.count(k)) return k + " only in " + b;
  return "";
}

std::vector<std::string> with(std::vector<std::string> a, const std::vector<std::string>& extra) {
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

/// The two adaptive commands of these tests: a CMA-ES of 77 evaluations
/// (not a multiple of its population), a subset simulation of two levels.
std::vector<std::vector<std::string>> commands(const std::string& study) {
  return {{"falsify", study, "--budget", "77", "--method", "cmaes", "--quiet"},
          {"estimate", study, "--event", "envelope_ratio > 0.95", "--per-level", "100", "--quiet"}};
}

/// A fake worker (Python, Debian's): reads the hello, then answers as
/// `script` says, to see how the coordinator takes a foreign peer.
std::string fake_worker(const std::string& d, const std::string& name, const std::string& body) {
  const std::string p = write_file(d + "/" + name + ".py", R"(import struct, sys
inp, out = sys.stdin.buffer, sys.stdout.buffer
def frame(proto, typ, payload):
    out.write(b"SLPW" + struct.pack("<III", proto, typ, len(payload)) + payload + b"\n")
    out.flush()
def s(t):
    b = t.encode()
    return struct.pack("<I", len(b)) + b
def read_frame():
    h = inp.read(16)
    if len(h) < 16:
        sys.exit(0)
    n = struct.unpack("<I", h[12:16])[0]
    return struct.unpack("<I", h[8:12])[0], inp.read(n + 1)[:-1]
def hello_row_size():
    typ, p = read_frame()
    return struct.unpack("<Q", p[-8:])[0]
)" + body);
  return "/usr/bin/python3 " + p;
}

}  // namespace

TEST(Workers, SameFileForAnyNumberOfWorkers) {
  const std::string d = dir_for("same");
  const std::string study = write_file(d + "/wk.ini", kStudy);
  for (const auto& cmd : commands(study)) {
    const std::string ref = d + "/" + cmd[0] + ".h5";
    std::string err;
    ASSERT_TRUE(run_child(with(cmd, {"--out", ref}), d, nullptr, &err).is(0)) << err;
    for (const char* w : {"1", "2", "3"}) {
      const std::string out = d + "/" + cmd[0] + w + ".h5";
      ASSERT_TRUE(run_child(with(cmd, {"--workers", w, "--out", out}), d, nullptr, &err).is(0))
          << cmd[0] << " " << w << ": " << err;
      EXPECT_EQ(first_difference(ref, out), "") << cmd[0] << " with " << w << " workers";
    }
  }
  // The comparison sees a difference: another seed's search.
  const std::string other = d + "/other.h5";
  ASSERT_TRUE(
      run_child(with(commands(study)[0], {"--seed", "4", "--workers", "2", "--out", other}), d)
          .is(0));
  EXPECT_NE(first_difference(d + "/falsify.h5", other), "");
  // The estimate had a second level (its /levels rows say so): the workers
  // computed conditional samples, not only the first crude level.
  EXPECT_GT(ResultsReader(d + "/estimate.h5").rows(), 100);
}

TEST(Workers, AWorkerKilledMidBatchLosesNothing) {
  const std::string d = dir_for("kill");
  const std::string study = write_file(d + "/wk.ini", kStudy);
  for (const auto& cmd : commands(study)) {
    const std::string ref = d + "/" + cmd[0] + ".h5";
    ASSERT_TRUE(run_child(with(cmd, {"--out", ref}), d).is(0));
    // The worker that computes the 5th row of its life, wherever it is in a
    // batch, kills itself (SIGKILL) before answering: its chunk is lost,
    // computed again by another worker and the slot restarted.
    const std::string mark = d + "/" + cmd[0] + ".died";
    setenv("SLIPBENCH_TEST_WORKER_DIE", ("5:" + mark).c_str(), 1);
    std::string err;
    const std::string out = d + "/" + cmd[0] + "_k.h5";
    const Exit e = run_child(with(cmd, {"--workers", "2", "--out", out}), d, nullptr, &err);
    unsetenv("SLIPBENCH_TEST_WORKER_DIE");
    ASSERT_TRUE(e.is(0)) << err;
    EXPECT_TRUE(fs::exists(mark)) << "no worker was killed";
    EXPECT_NE(err.find("was lost (killed by signal 9"), std::string::npos) << err;
    EXPECT_NE(err.find("they were computed again"), std::string::npos) << err;
    EXPECT_EQ(first_difference(ref, out), "") << cmd[0];
  }
}

// srun's I/O forwarding: slurmstepd passes a step's stdout on line by line,
// at most 1024 bytes at a time, and holds the bytes after the last newline
// until more come or the output ends. A relay that does the same (in Python)
// stands between the coordinator and each worker here: protocol 1, whose
// frames had no end byte, hung there before the first READY (as it did
// under a real srun, tests/slurm/test_slurm.sh); every frame now ends with
// a newline, and the file is the single process's.
TEST(Workers, ALineBufferingForwarderAsSrunsPassesEveryFrame) {
  const std::string d = dir_for("linebuf");
  const std::string study = write_file(d + "/wk.ini", kStudy);
  const std::string relay = write_file(d + "/relay.py", R"(import os, subprocess, sys, threading
# stdin passes as it comes; stdout line by line, the partial line held back.
p = subprocess.Popen(sys.argv[1:], stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)
def feed():
    # The worker's stdin is closed however the coordinator's end goes (EOF,
    # or ECONNRESET when it closed with bytes unread): left open, worker and
    # relay would wait on each other for ever.
    try:
        while True:
            b = os.read(0, 65536)
            if not b:
                break
            p.stdin.write(b)
    except OSError:
        pass
    finally:
        p.stdin.close()
threading.Thread(target=feed, daemon=True).start()
held = b""
while True:
    b = os.read(p.stdout.fileno(), 65536)
    if not b:
        break
    held += b
    while True:
        nl = held.find(b"\n", 0, 1024)
        if nl < 0 and len(held) < 1024:
            break
        n = nl + 1 if nl >= 0 else 1024
        os.write(1, held[:n])
        held = held[n:]
if held:
    os.write(1, held)
sys.exit(p.wait())
)");
  const std::string wcmd = "/usr/bin/python3 " + relay + " '" + binary_under_test() + "' worker";
  for (const auto& cmd : commands(study)) {
    const std::string ref = d + "/" + cmd[0] + ".h5", out = d + "/" + cmd[0] + "_lb.h5";
    ASSERT_TRUE(run_child(with(cmd, {"--out", ref}), d).is(0));
    std::string err;
    const Exit e = run_child(with(cmd, {"--workers", "2", "--worker-cmd", wcmd, "--out", out}), d,
                             nullptr, &err, -1, 120);
    ASSERT_TRUE(e.is(0)) << cmd[0] << ": exit " << e.code << ": " << err;
    EXPECT_EQ(first_difference(ref, out), "") << cmd[0];
  }
}

TEST(Workers, KillNineOfTheCoordinatorThenResumeWithWorkers) {
  const std::string d = dir_for("resume");
  const std::string study = write_file(d + "/wk.ini", kStudy);
  std::mt19937_64 g(11);
  int kills = 0;
  for (const auto& cmd : commands(study)) {
    const std::string ref = d + "/" + cmd[0] + ".h5", out = d + "/" + cmd[0] + "_r.h5";
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_TRUE(run_child(with(cmd, {"--workers", "2", "--out", ref}), d).is(0));
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    kills += kill_until_done(with(cmd, {"--workers", "2", "--resume", "--out", out}), d, wall, g);
    EXPECT_EQ(first_difference(ref, out), "") << cmd[0];
#if !defined(__SANITIZE_THREAD__)
    // SIGINT (Ctrl-C): the workers, in their own process group, are not hit;
    // the coordinator takes back the chunks in flight, writes what is done
    // (exit 130), and --resume completes the same file. (Not under TSan,
    // which defers signals: falsify_test says why.)
    const std::string si = d + "/" + cmd[0] + "_si.h5";
    Child c(with(cmd, {"--workers", "2", "--out", si}), d + "/o", d + "/e");
    std::error_code ec;
    while (c.running() && !(fs::file_size(si + ".journal", ec) > 20000 && !ec))
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ASSERT_TRUE(c.running()) << cmd[0] << ": finished before the signal";
    c.signal(SIGINT);
    ASSERT_TRUE(c.wait().is(130)) << c.err();
    EXPECT_FALSE(ResultsReader(si).meta().complete);
    ASSERT_TRUE(run_child(with(cmd, {"--workers", "2", "--resume", "--out", si}), d).is(0));
    EXPECT_EQ(first_difference(ref, si), "") << cmd[0];
#endif
  }
  EXPECT_GE(kills, 1);
}

TEST(Workers, ForeignWorkersAndBadOptionsAreRefusedWithOneLine) {
  const std::string d = dir_for("refuse");
  const std::string study = write_file(d + "/wk.ini", kStudy);
  const std::vector<std::string> f = {"falsify", study, "--budget", "20", "--quiet"};
  std::string version;
  ASSERT_TRUE(run_child({"--version"}, d, &version).is(0));
  version = version.substr(version.find(' ') + 1);
  version.pop_back();
  struct Case {
    std::vector<std::string> args;
    int status;
    std::string says;
  };
  const std::vector<Case> cases = {
      {{"--workers", "-1"}, 2, "--workers -1: expected 0 to 1024"},
      {{"--workers", "5000"}, 2, "--workers 5000: expected 0 to 1024"},
      {{"--workers", "two"}, 2, "--workers"},
      {{"--workers", "2", "--worker-cmd", " "}, 2, "--worker-cmd: expected the command"},
      {{"--workers", "2", "--worker-cmd", "exit 3"}, 2, "no worker started (worker "},
      {{"--workers", "1", "--worker-cmd", "echo not a worker"},
       2,
       "wrote something else than the worker protocol"},
      // Another slipbench's worker: its READY names another version.
      {{"--workers", "2", "--worker-cmd",
        fake_worker(d, "old",
                    "hello_row_size()\nframe(2, 2, s('0.0.1') + struct.pack('<IQ', 1, 0))\n"
                    "inp.read()\n")},
       2,
       "is slipbench 0.0.1, this coordinator slipbench " + version},
      // Another protocol: refused whatever it says.
      {{"--workers", "1", "--worker-cmd",
        fake_worker(d, "proto", "hello_row_size()\nframe(7, 2, b'')\ninp.read()\n")},
       2,
       "worker protocol 7, this slipbench " + version + " speaks protocol 2"},
      // A worker's exception (a bug of ours, not an outcome) stops the study.
      {{"--workers", "1", "--worker-cmd",
        fake_worker(d, "bug",
                    "rs = hello_row_size()\nframe(2, 2, s('" + version +
                        "') + struct.pack('<IQ', 1, rs))\nread_frame()\n"
                        "frame(2, 5, s('in run 0: boom'))\ninp.read()\n")},
       4,
       "worker 1: in run 0: boom"},
      // A worker that dies on every batch: the chunk is lost 3 times.
      {{"--workers", "2", "--worker-cmd",
        fake_worker(d, "crash",
                    "rs = hello_row_size()\nframe(2, 2, s('" + version +
                        "') + struct.pack('<IQ', 1, rs))\nread_frame()\nsys.exit(1)\n")},
       4,
       "were lost with 3 workers in a row"},
  };
  for (const Case& c : cases) {
    std::string err;
    fs::remove(d + "/x.h5");
    fs::remove(d + "/x.h5.journal");
    const Exit e = run_child(with(f, with(c.args, {"--out", d + "/x.h5", "--force"})), d, nullptr,
                             &err, -1, 60);
    EXPECT_TRUE(e.is(c.status)) << c.args.back() << ": exit " << e.code << ": " << err;
    EXPECT_NE(err.find(c.says), std::string::npos) << c.args.back() << ": " << err;
    // The coordinator's own message is one line; a worker's stderr (the
    // command's own, shown for the user) may come before it.
    const std::string last =
        err.substr(err.rfind("slipbench: ") == std::string::npos ? 0 : err.rfind("slipbench: "));
    EXPECT_TRUE(one_line_error(last)) << c.args.back();
    EXPECT_FALSE(fs::exists(d + "/x.h5")) << c.args.back();
  }
  // `slipbench worker` itself: not for a terminal, and a stream that is not
  // the protocol ends it with exit 2 and one line.
  const std::string junk = write_file(d + "/junk", "GET / HTTP/1.0\r\n\r\n");
  std::string sh = "'";  // (one + chain from "'" made GCC 12 warn falsely, -Wrestrict)
  sh += binary_under_test();
  sh += "' worker < " + junk + " > " + d + "/w.out 2> " + d + "/w.err";
  std::string err;
  const int st = std::system(sh.c_str());
  EXPECT_EQ(WEXITSTATUS(st), 2);
  err = Child::slurp(d + "/w.err");
  EXPECT_NE(err.find("slipbench worker: not the slipbench worker protocol"), std::string::npos)
      << err;
  EXPECT_EQ(lines(err), 1) << err;
}
