// Issue "Hardening" 3 and 4: hostile results files and injected faults,
// through the real binary (and, for the thousands of bit flips, through the
// same library calls in-process).
//
// The properties, each able to fail:
//  * a truncated, bit-flipped or foreign results file given to report,
//    replay, merge or run --resume ends in exit 2 or 3 with one line on
//    stderr, and the file is byte-for-byte unchanged; a flip that the
//    command does not notice must leave its output identical to the
//    undamaged file's (a silently different answer fails the test);
//  * a full disk (RLIMIT_FSIZE, and a small tmpfs where mount(2) is allowed)
//    ends in exit 3, and --resume then completes the study equal to an
//    uninterrupted run: nothing lost, nothing duplicated;
//  * the output directory removed mid-run: the journal is written back and
//    the study completes;
//  * kill -9 at random moments over many trials, and SIGINT/SIGTERM: every
//    resume chain ends equal to the uninterrupted run.
// Figures (mutants, kills, faults, runs lost) are printed for the issue note.
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/stat.h>

#include <filesystem>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include "../support/files.hpp"
#include "../support/proc.hpp"
#include "io/journal.hpp"
#include "io/results_file_internal.hpp"
#include "slipbench/report/report.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/study/study_file.hpp"

using namespace slipbench;
using namespace slipbench::test;
namespace fs = std::filesystem;

namespace {

// Short runs on every path kind with several outcomes; ~0.5 s on 2 cores.
const char* kStudy = R"(
[study]
name = hard
runs = 40
seed = 11
trajectories = 2
[contact]
eps = choice(0, loguniform(1e-9, 1e-3))
[controller]
v_star = uniform(0.03, 0.09)
R = 0.3
[path]
kind = choice(rhombus, circle, spline)
fillet = choice(0, 0.5)
radius = uniform(2, 3)
[initial]
d0 = uniform(-0.1, 0.1)
[sim]
t_end = 30
output_dt = 0.5
)";

std::string dir_for(const std::string& name) {
  return fresh_dir("hard_", name);
}

/// The reference: the study run once, uninterrupted, plus its report.
struct Reference {
  std::string study, file, report, partial;
  std::vector<std::string> rows;
};

const Reference& reference() {
  static Reference ref = [] {
    Reference r;
    const std::string d = dir_for("ref");
    r.study = write_file(d + "/hard.ini", kStudy);
    r.file = d + "/ref.h5";
    const Exit e = run_child({"run", r.study, "--quiet", "--out", r.file}, d);
    EXPECT_TRUE(ran(e));
    r.rows = rows_without_timing(r.file);
    EXPECT_EQ(r.rows.size(), 40u);
    std::ostringstream os;
    write_report(os, ResultsReader(r.file), ReportOptions{});
    r.report = os.str();
    // A partial file (rows 0..14, complete = 0) as an interrupted run leaves
    // it: what --resume continues.
    ResultsReader in(r.file);
    ResultsMeta m = in.meta();
    m.complete = false;
    std::vector<unsigned char> buf;
    in.read(0, 15, buf);
    r.partial = d + "/partial.h5";
    ResultsWriter w(r.partial, m, in.schema(), true);
    w.append(buf.data(), 15);
    w.commit();
    return r;
  }();
  return ref;
}

/// Rows equal to the reference: the count of runs lost or duplicated.
long rows_lost_or_duplicated(const std::string& file) {
  const auto got = rows_without_timing(file);
  const auto& want = reference().rows;
  std::set<std::string> a(got.begin(), got.end());
  long bad = static_cast<long>(got.size()) - static_cast<long>(a.size());  // duplicates
  for (const auto& w : want) bad += a.count(w) ? 0 : 1;                    // lost or changed
  return bad;
}

// ---------------------------------------------------------------------------
// Hostile results files.

/// Foreign and malformed files: name -> path.
std::vector<std::pair<std::string, std::string>> foreign_files(const std::string& d) {
  const Reference& ref = reference();
  std::vector<std::pair<std::string, std::string>> v;
  auto add = [&](const std::string& name, const std::string& path) { v.push_back({name, path}); };
  add("empty", write_file(d + "/empty.h5", ""));
  add("study text", write_file(d + "/text.h5", kStudy));
  {
    std::mt19937_64 g(1);
    std::string junk(4096, '\0');
    for (char& c : junk) c = static_cast<char>(g());
    add("random bytes", write_file(d + "/random.h5", junk));
    add("HDF5 signature + junk",
        write_file(d + "/sig.h5", std::string("\x89HDF\r\n\x1a\n", 8) + junk));
  }
  add("trajectory file", std::string(SLIPBENCH_TEST_DATA) + "/p1_circle_rigid.h5");
  H5::Exception::dontPrint();
  const ResultsReader good(ref.file);
  const ResultsMeta& m = good.meta();
  auto str_attr = [](H5::H5Object& o, const std::string& k, const std::string& val) {
    H5::StrType t(H5::PredType::C_S1, val.size() + 1);
    o.createAttribute(k, t, H5::DataSpace(H5S_SCALAR)).write(t, val.c_str());
  };
  auto int_attr = [](H5::H5Object& o, const std::string& k, long val) {
    o.createAttribute(k, H5::PredType::NATIVE_LONG, H5::DataSpace(H5S_SCALAR))
        .write(H5::PredType::NATIVE_LONG, &val);
  };
  auto head = [&](const std::string& path, int version, bool fmt_is_int = false) {
    auto f = std::make_unique<H5::H5File>(path, H5F_ACC_TRUNC);
    if (fmt_is_int)
      int_attr(*f, "format", 7);
    else
      str_attr(*f, "format", "slipbench-results");
    if (version > 0) int_attr(*f, "format_version", version);
    str_attr(*f, "slipbench_version", "0");
    str_attr(*f, "created", "now");
    int_attr(*f, "seed", static_cast<long>(m.seed));
    int_attr(*f, "runs_planned", m.runs_planned);
    str_attr(*f, "shard", "");
    int_attr(*f, "complete", 1);
    return f;
  };
  {
    H5::H5File f(d + "/h5empty.h5", H5F_ACC_TRUNC);
    add("empty HDF5", d + "/h5empty.h5");
  }
  { add("format is an integer", (head(d + "/fmtint.h5", 1, true), d + "/fmtint.h5")); }
  { add("no format_version", (head(d + "/nover.h5", 0), d + "/nover.h5")); }
  { add("format_version 4", (head(d + "/v4.h5", 4), d + "/v4.h5")); }
  {
    auto f = head(d + "/noruns.h5", 2);
    H5::StrType t(H5::PredType::C_S1, H5T_VARIABLE);
    f->createDataSet("study", t, H5::DataSpace(H5S_SCALAR)).write(m.study_text, t);
    add("no /runs", d + "/noruns.h5");
  }
  {
    auto f = head(d + "/onefield.h5", 2);
    H5::StrType t(H5::PredType::C_S1, H5T_VARIABLE);
    f->createDataSet("study", t, H5::DataSpace(H5S_SCALAR)).write(m.study_text, t);
    H5::CompType ct(std::size_t{8});
    ct.insertMember("index", 0, H5::PredType::NATIVE_INT64);
    const hsize_t n = 3;
    const std::int64_t idx[3] = {0, 1, 2};
    f->createDataSet("runs", ct, H5::DataSpace(1, &n)).write(idx, ct);
    add("/runs with one field", d + "/onefield.h5");
  }
  {
    auto f = head(d + "/studyint.h5", 2);
    const long x = 5;
    f->createDataSet("study", H5::PredType::NATIVE_LONG, H5::DataSpace(H5S_SCALAR))
        .write(&x, H5::PredType::NATIVE_LONG);
    const hsize_t n = 2;
    const double r[2] = {0, 1};
    f->createDataSet("runs", H5::PredType::NATIVE_DOUBLE, H5::DataSpace(1, &n))
        .write(r, H5::PredType::NATIVE_DOUBLE);
    add("/study is a number, /runs not a table", d + "/studyint.h5");
  }
  {
    // Our attributes and /study, but /runs in chunks of 100000 rows and
    // without checksums (a forged chunk size makes HDF5 allocate it whole).
    auto f = head(d + "/bigchunk.h5", 2);
    str_attr(*f, "study_fnv1a", study_checksum(m.study_text));
    H5::StrType t(H5::PredType::C_S1, m.study_text.size());
    f->createDataSet("study", t, H5::DataSpace(H5S_SCALAR)).write(m.study_text.data(), t);
    H5::CompType ct(good.schema().row_size());
    ct.insertMember("index", 0, H5::PredType::NATIVE_INT64);
    const hsize_t n = 1, maxn = H5S_UNLIMITED, chunk = 100000;
    H5::DSetCreatPropList pl;
    pl.setChunk(1, &chunk);
    f->createDataSet("runs", ct, H5::DataSpace(1, &n, &maxn), pl);
    add("/runs in foreign chunks, no checksums", d + "/bigchunk.h5");
  }
  // Our own writer with rows that break the file's invariants.
  std::vector<unsigned char> buf;
  good.read(0, good.rows(), buf);
  const RowSchema& s = good.schema();
  const std::size_t rs = s.row_size();
  auto set_index = [&](std::vector<unsigned char>& b, long row, std::int64_t idx) {
    std::memcpy(b.data() + row * rs + s.fields()[0].offset, &idx, 8);
  };
  auto crafted = [&](const std::string& name, std::vector<unsigned char> b, ResultsMeta mm) {
    const std::string p = d + "/" + name + ".h5";
    ResultsWriter w(p, mm, s, true);
    w.append(b.data(), b.size() / rs);
    w.commit();
    return p;
  };
  {
    ResultsMeta mm = m;
    mm.runs_planned = 3;
    add("more rows than runs_planned", crafted("toomany", buf, mm));
  }
  {
    auto b = buf;
    set_index(b, 0, 5);
    set_index(b, 5, 0);
    add("rows out of order", crafted("unsorted", b, m));
  }
  {
    auto b = buf;
    set_index(b, 3, 2);
    add("duplicate index", crafted("dup", b, m));
  }
  {
    auto b = buf;
    set_index(b, 0, -1);
    add("negative index", crafted("negative", b, m));
  }
  {
    auto b = buf;
    set_index(b, static_cast<long>(good.rows()) - 1, 1000000);
    add("index beyond the study", crafted("beyond", b, m));
  }
  {
    // /study rewritten by a foreign tool: no longer matches study_fnv1a.
    fs::copy_file(ref.file, d + "/restudied.h5");
    H5::H5File f(d + "/restudied.h5", H5F_ACC_RDWR);
    f.unlink("study");
    H5::StrType t(H5::PredType::C_S1, H5T_VARIABLE);
    f.createDataSet("study", t, H5::DataSpace(H5S_SCALAR))
        .write(m.study_text + "\n[sim]\nt_end = 31\n", t);
    add("/study not matching its checksum", d + "/restudied.h5");
  }
  fs::create_directories(d + "/adir.h5");
  add("a directory", d + "/adir.h5");
  add("/dev/null", "/dev/null");
  mkfifo((d + "/fifo.h5").c_str(), 0644);
  add("a FIFO", d + "/fifo.h5");
  add("missing file", d + "/missing.h5");
  return v;
}

/// In-process: what `report` would do with the file. 0 and the report text,
/// or 2/3 for InputError/IoError; anything else fails the test.
int report_in_process(const std::string& path, std::string* text) {
  try {
    const ResultsReader r(path);
    std::ostringstream os;
    write_report(os, r, ReportOptions{});
    *text = os.str();
    return 0;
  } catch (const IoError&) {
    return 3;
  } catch (const InputError&) {
    return 2;
  }
}

/// Every command on one hostile file through the binary. A command that
/// succeeds must give the undamaged file's answer; one that fails must fail
/// cleanly. The file must not change. Returns the number of refusals.
int check_commands(const std::string& name, const std::string& path, const std::string& work,
                   bool may_be_harmless, const std::string& good,
                   const std::string& intact_report = "") {
  const Reference& ref = reference();
  const bool regular = fs::is_regular_file(path);
  const std::string before = regular ? bytes(path) : "";
  int refused = 0;
  struct Cmd {
    std::string what;
    std::vector<std::string> args;
    std::string out;  // file the command writes (must not exist after a refusal)
  };
  const std::string traj = work + "/replay.h5", merged = work + "/merged.h5";
  std::vector<Cmd> cmds = {
      {"report", {"report", path}, ""},
      {"report --json", {"report", path, "--json"}, ""},
      {"replay", {"replay", path, "--run", "3", "--out", traj}, traj},
      {"merge", {"merge", merged, path}, merged},
      {"merge with a good shard", {"merge", merged, good, path}, merged},
  };
  for (const Cmd& c : cmds) {
    fs::remove(c.out.empty() ? work + "/none" : c.out);
    std::string out, err;
    const Exit e = run_child(c.args, work, &out, &err, -1, 60);
    EXPECT_FALSE(e.timed_out) << name << ": " << c.what << " hung";
    EXPECT_TRUE(e.exited) << name << ": " << c.what << " killed by signal " << e.signal;
    if (e.is(2) || e.is(3)) {
      ++refused;
      EXPECT_TRUE(one_line_error(err)) << name << ": " << c.what;
      if (!c.out.empty()) {
        EXPECT_FALSE(fs::exists(c.out)) << name << ": " << c.what;
      }
    } else {
      EXPECT_TRUE(may_be_harmless)
          << name << ": " << c.what << " accepted it (exit " << e.code << "): " << err;
      if (c.what == "report") {
        // `report FILE` names FILE in the commands it suggests, where the
        // in-process reference (no file given) says RESULTS.h5.
        std::string same = out;
        for (std::size_t p = 0; (p = same.find(path, p)) != std::string::npos;)
          same.replace(p, path.size(), "RESULTS.h5");
        EXPECT_EQ(same, intact_report) << name << ": a different report";
      }
    }
    if (regular) {
      EXPECT_TRUE(bytes(path) == before) << name << ": " << c.what << " modified it";
    }
  }
  // --resume into (a copy of) the file: the copy must survive a refusal
  // untouched, with no journal or temporary file left beside it.
  if (regular) {
    const std::string rd = work + "/resume";
    fs::remove_all(rd);
    fs::create_directories(rd);
    const std::string copy = rd + "/out.h5";
    fs::copy_file(path, copy);
    std::string err;
    const Exit e = run_child({"run", ref.study, "--resume", "--quiet", "--out", copy}, work,
                             nullptr, &err, -1, 120);
    EXPECT_FALSE(e.timed_out) << name << ": --resume hung";
    if (e.is(2) || e.is(3)) {
      ++refused;
      EXPECT_TRUE(one_line_error(err)) << name << ": --resume";
      EXPECT_TRUE(bytes(copy) == before) << name << ": --resume modified it";
      EXPECT_EQ(listing(rd), std::set<std::string>{"out.h5"}) << name << ": --resume left files";
    } else {
      EXPECT_TRUE(may_be_harmless && ran(e))
          << name << ": --resume (exit " << e.code << "): " << err;
      if (ran(e)) {
        EXPECT_EQ(rows_lost_or_duplicated(copy), 0) << name;
      }
    }
  }
  return refused;
}

}  // namespace

TEST(HostileResults, ForeignAndMalformedFilesAreRefusedUnchanged) {
  const std::string d = dir_for("foreign");
  int files = 0, refusals = 0;
  for (const auto& [name, path] : foreign_files(d)) {
    SCOPED_TRACE(name);
    std::string text;
    EXPECT_NE(report_in_process(path, &text), 0) << name << " was accepted";
    refusals += check_commands(name, path, d, false, reference().file);
    ++files;
  }
  std::printf("[figures] foreign/malformed results files: %d, refusals: %d (all commands)\n", files,
              refusals);
  EXPECT_GE(files, 20);
}

TEST(HostileResults, TruncatedFilesAreRefusedUnchanged) {
  const Reference& ref = reference();
  const std::string d = dir_for("trunc");
  const std::string full = bytes(ref.partial);
  int refusals = 0, n = 0;
  for (const double frac : {0.0, 0.001, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 0.999}) {
    const std::size_t len = std::max<std::size_t>(1, static_cast<std::size_t>(frac * full.size()));
    const std::string p = write_file(d + "/t" + std::to_string(n++) + ".h5", full.substr(0, len));
    SCOPED_TRACE("truncated to " + std::to_string(len) + " of " + std::to_string(full.size()));
    std::string text;
    EXPECT_NE(report_in_process(p, &text), 0);
    refusals += check_commands("truncated", p, d, false, ref.file);
  }
  // One byte short: the end-of-file check alone must catch it.
  const std::string p = write_file(d + "/short1.h5", full.substr(0, full.size() - 1));
  refusals += check_commands("one byte short", p, d, false, ref.file);
  std::printf("[figures] truncated results files: %d, refusals: %d\n", n + 1, refusals);
}

// Thousands of single- and multi-bit flips in-process (the reader and the
// report, exactly what `report` runs), a sample of them through every
// command of the binary.
TEST(HostileResults, BitFlippedFilesAreRefusedOrHarmless) {
  const Reference& ref = reference();
  const std::string d = dir_for("flip");
  const std::string full = bytes(ref.file), partial = bytes(ref.partial);
  std::mt19937_64 g(2026);
  const int n_inproc = kSanitized ? 600 : 3000, n_cli = kSanitized ? 12 : 40;
  int refused = 0, harmless = 0;
  for (int t = 0; t < n_inproc; ++t) {
    std::string m = full;
    const int flips = t % 4 == 3 ? 8 : 1;
    for (int k = 0; k < flips; ++k) m[g() % m.size()] ^= static_cast<char>(1u << (g() % 8));
    const std::string p = write_file(d + "/m.h5", m);
    std::string text;
    const int st = report_in_process(p, &text);
    if (st == 0) {
      ++harmless;
      ASSERT_EQ(text, ref.report) << "flip trial " << t << ": a different report, not an error";
    } else {
      ++refused;
    }
    ASSERT_TRUE(bytes(p) == m) << "trial " << t << ": the reader modified the file";
  }
  std::string partial_report;
  ASSERT_EQ(report_in_process(ref.partial, &partial_report), 0);
  int cli_refused = 0;
  for (int t = 0; t < n_cli; ++t) {
    // Half of them in the partial file, which --resume would continue.
    std::string m = t % 2 ? partial : full;
    m[g() % m.size()] ^= static_cast<char>(1u << (g() % 8));
    const std::string p = write_file(d + "/c" + std::to_string(t) + ".h5", m);
    cli_refused += check_commands("flip " + std::to_string(t), p, d, true, ref.file,
                                  t % 2 ? partial_report : ref.report);
  }
  std::printf(
      "[figures] bit-flipped results files: %d in-process (%d refused, %d harmless: report "
      "identical), %d through all 6 commands (%d refusals)\n",
      n_inproc, refused, harmless, n_cli, cli_refused);
  // Most of the file is trajectory data that report does not read; a flip
  // in the metadata or /runs must be refused (asserted above per trial).
  EXPECT_GT(refused, n_inproc / 10);
}

// ---------------------------------------------------------------------------
// Faults.

namespace {

/// Resumes (no limits) until the study completes; the final file must equal
/// the reference with no journal or temporary file left.
void finish_and_compare(const std::string& dir, const std::string& out, long* lost,
                        const std::string& what) {
  const Exit e = run_child({"run", reference().study, "--resume", "--quiet", "--out", out}, dir);
  ASSERT_TRUE(ran(e)) << what << ": resume failed";
  const long bad = rows_lost_or_duplicated(out);
  *lost += bad;
  EXPECT_EQ(bad, 0) << what;
  EXPECT_FALSE(fs::exists(out + ".journal")) << what;
  EXPECT_FALSE(fs::exists(out + ".tmp")) << what;
  EXPECT_TRUE(ResultsReader(out).meta().complete) << what;
}

}  // namespace

// A full disk at every stage: a file-size limit from a few kB (the journal
// fills up) to past the results file (the final assembly fails).
TEST(Faults, DiskFullStopsWithExit3AndLosesNothing) {
  const Reference& ref = reference();
  const std::string d = dir_for("full");
  const long journal_size =
      24 + 40 * static_cast<long>(ResultsReader(ref.file).schema().row_size() + 16);
  const long results_size = static_cast<long>(fs::file_size(ref.file));
  std::vector<long> limits;
  for (long l = 2048; l < journal_size; l += journal_size / 8) limits.push_back(l);
  for (double f : {0.3, 0.6, 0.9, 0.99}) limits.push_back(static_cast<long>(f * results_size));
  // Between the journal's size and the results file's: the journal fits,
  // the final assembly (rows, trajectories, HDF5's last flush) does not.
  for (double f : {0.05, 0.2, 0.4, 0.6, 0.8, 0.95})
    if (results_size > journal_size + 1000)
      limits.push_back(journal_size + static_cast<long>(f * (results_size - journal_size)));
  int faults = 0;
  long lost = 0;
  for (long limit : limits) {
    const std::string out = d + "/out.h5";
    fs::remove(out);
    fs::remove(out + ".journal");
    std::string err;
    const Exit e = run_child({"run", ref.study, "--quiet", "--out", out}, d, nullptr, &err, limit);
    SCOPED_TRACE("limit " + std::to_string(limit));
    EXPECT_TRUE(e.exited) << "killed by signal " << e.signal;
    if (ran(e)) {
      // The limit was not reached (the results file is smaller than the journal).
      EXPECT_EQ(rows_lost_or_duplicated(out), 0);
      continue;
    }
    ++faults;
    EXPECT_TRUE(e.is(3)) << err;
    EXPECT_TRUE(one_line_error(err));
    EXPECT_NE(err.find("--resume"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(out)) << "a partial results file was left";
    finish_and_compare(d, out, &lost, "limit " + std::to_string(limit));
  }
  std::printf("[figures] disk full (RLIMIT_FSIZE): %zu limits, %d faults hit, runs lost %ld\n",
              limits.size(), faults, lost);
  EXPECT_GE(faults, 8);
}

// The same on a real full file system, where mount(2) is permitted (root
// with CAP_SYS_ADMIN); skipped elsewhere.
TEST(Faults, DiskFullOnSmallTmpfs) {
  const Reference& ref = reference();
  const std::string d = dir_for("tmpfs");
  if (mount("tmpfs", d.c_str(), "tmpfs", 0, "size=16k") != 0)
    GTEST_SKIP() << "mount(2) not permitted here: " << std::strerror(errno);
  std::string err;
  const std::string out = d + "/out.h5";
  const Exit e =
      run_child({"run", ref.study, "--quiet", "--out", out}, testing::TempDir(), nullptr, &err);
  EXPECT_TRUE(e.is(3)) << err;
  EXPECT_TRUE(one_line_error(err));
  EXPECT_NE(err.find("No space left"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out));
  // Move the journal to a roomy directory and finish there.
  const std::string d2 = dir_for("tmpfs_after");
  fs::copy_file(out + ".journal", d2 + "/out.h5.journal");
  umount(d.c_str());
  long lost = 0;
  finish_and_compare(d2, d2 + "/out.h5", &lost, "tmpfs");
  std::printf("[figures] disk full (16 kB tmpfs): 1 fault, runs lost %ld\n", lost);
}

TEST(Faults, OutputDirectoryRemovedMidRun) {
  const Reference& ref = reference();
  long lost = 0;
  int trials = 0, completed = 0;
  for (const long after : {1L, 10L, 30L}) {
    const std::string base = dir_for("rmdir" + std::to_string(after));
    const std::string d = base + "/out", out = d + "/out.h5";
    fs::create_directories(d);
    Child c({"run", ref.study, "--threads", "1", "--quiet", "--out", out}, base + "/o",
            base + "/e");
    const long rs = static_cast<long>(ResultsReader(ref.file).schema().row_size() + 16);
    std::error_code ec;
    while (c.running() &&
           !(fs::file_size(out + ".journal", ec) >= static_cast<std::uintmax_t>(24 + after * rs) &&
             !ec))
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    fs::remove_all(d);
    const Exit e = c.wait();
    ++trials;
    if (ran(e)) {
      // Removed while runs were being computed: the journal was written
      // back and the study finished.
      ++completed;
      ASSERT_TRUE(fs::exists(out)) << "after " << after << " runs: " << c.err();
      EXPECT_NE(c.err().find("re-created"), std::string::npos) << c.err();
      const long bad = rows_lost_or_duplicated(out);
      lost += bad;
      EXPECT_EQ(bad, 0) << "removed after " << after << " runs";
      EXPECT_FALSE(fs::exists(out + ".journal"));
    } else {
      // Removed during the final assembly (a loaded machine delayed this
      // thread): exit 3 and the journal written back, then --resume.
      ASSERT_TRUE(e.is(3)) << c.err();
      EXPECT_NE(c.err().find("are kept in"), std::string::npos) << c.err();
      ASSERT_TRUE(fs::exists(out + ".journal"));
      finish_and_compare(d, out, &lost, "removed during assembly");
    }
  }
  std::printf(
      "[figures] output directory removed mid-run: %d trials (%d completed in place), runs "
      "lost %ld\n",
      trials, completed, lost);
  EXPECT_GE(completed, 1);
}

// kill -9 at uniformly random moments of a run (including its start-up and
// the final assembly), then resume, possibly killed again, until done.
TEST(Faults, KillNineAtRandomMomentsLosesNothing) {
  const Reference& ref = reference();
  const std::string d = dir_for("kill");
  const std::string out = d + "/out.h5";
  // The uninterrupted wall time sets the kill window.
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(ran(run_child({"run", ref.study, "--quiet", "--force", "--out", out}, d)));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int trials = kSanitized ? 6 : 25;
  std::mt19937_64 g(99);
  int kills = 0, launches = 0;
  long lost = 0;
  for (int t = 0; t < trials; ++t) {
    fs::remove(out);
    fs::remove(out + ".journal");
    for (int attempt = 0;; ++attempt) {
      ASSERT_LT(attempt, 60) << "trial " << t << " never completed";
      Child c({"run", ref.study, "--resume", "--quiet", "--out", out}, d + "/o", d + "/e");
      ++launches;
      const double at = std::uniform_real_distribution<double>(0, 1.2 * wall)(g);
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(at);
      while (c.running() && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      if (c.running()) {
        c.signal(SIGKILL);
        const Exit e = c.wait();
        if (e.signal == SIGKILL) {
          ++kills;
          continue;
        }
      }
      const Exit e = c.wait();
      ASSERT_TRUE(ran(e)) << "trial " << t << ": " << c.err();
      break;
    }
    const long bad = rows_lost_or_duplicated(out);
    lost += bad;
    EXPECT_EQ(bad, 0) << "trial " << t;
    std::set<std::string> left;
    for (const auto& n : listing(d))
      if (n.rfind("out", 0) == 0) left.insert(n);
    EXPECT_EQ(left, std::set<std::string>{"out.h5"}) << "trial " << t;
  }
  std::printf("[figures] kill -9: %d trials, %d launches, %d kills survived, runs lost %ld\n",
              trials, launches, kills, lost);
  // The property is "lost 0" in every chain; the kill count only shows the
  // test exercised something (later launches of a chain have less left to
  // do and often finish first: 49 kills here alone, 18 under a loaded ctest).
  EXPECT_GE(kills, trials / 3);
}

// SIGINT and SIGTERM: a clean stop (exit 130, a results file with complete =
// 0 and the runs done, no journal), and --resume finishes it. A second
// signal falls back to the default action; the journal still resumes.
TEST(Faults, SigintAndSigtermStopCleanlyAndResume) {
  const Reference& ref = reference();
  long lost = 0;
  const long rs = static_cast<long>(ResultsReader(ref.file).schema().row_size() + 16);
  for (const int sig : {SIGINT, SIGTERM}) {
    for (const bool twice : {false, true}) {
      const std::string what =
          std::string(sig == SIGINT ? "SIGINT" : "SIGTERM") + (twice ? " twice" : "");
      const std::string d = dir_for(std::to_string(sig) + (twice ? "b" : "a"));
      const std::string out = d + "/out.h5";
      Child c({"run", ref.study, "--threads", "1", "--quiet", "--out", out}, d + "/o", d + "/e");
      std::error_code ec;
      while (
          c.running() &&
          !(fs::file_size(out + ".journal", ec) >= static_cast<std::uintmax_t>(24 + 2 * rs) && !ec))
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      ASSERT_TRUE(c.running()) << what << ": finished before the signal";
      c.signal(sig);
      if (twice) c.signal(sig);
      const Exit e = c.wait();
      if (!twice) {
        EXPECT_TRUE(e.is(130)) << what << ": exit " << e.code << " " << c.err();
        EXPECT_NE(c.out().find("--resume"), std::string::npos) << c.out();
        ResultsReader r(out);
        EXPECT_FALSE(r.meta().complete);
        EXPECT_GE(r.rows(), 2);
        EXPECT_LT(r.rows(), 40);
        EXPECT_FALSE(fs::exists(out + ".journal"));
      } else {
        // Killed by the signal, or (if the first one was handled long enough
        // before the second) a clean 130.
        EXPECT_TRUE(e.signal == sig || e.is(130)) << what;
      }
      finish_and_compare(d, out, &lost, what);
    }
  }
  std::printf("[figures] SIGINT/SIGTERM: 4 stops (single and double), runs lost %ld\n", lost);
}

// Two runs into one output at once: the second is refused while the first
// holds the journal, and the first is not disturbed.
TEST(Faults, SecondRunOnTheSameOutputIsRefused) {
  const Reference& ref = reference();
  const std::string d = dir_for("twice");
  const std::string out = d + "/out.h5";
  Child c({"run", ref.study, "--threads", "1", "--quiet", "--out", out}, d + "/o", d + "/e");
  std::error_code ec;
  while (c.running() && !fs::exists(out + ".journal", ec))
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  for (const char* mode : {"--resume", "--force"}) {
    std::string err;
    const Exit e = run_child({"run", ref.study, mode, "--quiet", "--out", out}, d, nullptr, &err);
    if (!c.running()) break;  // the first finished meanwhile: nothing to refuse
    EXPECT_TRUE(e.is(2)) << mode << ": " << err;
    EXPECT_NE(err.find("another slipbench run"), std::string::npos) << err;
  }
  ASSERT_TRUE(ran(c.wait())) << c.err();
  EXPECT_EQ(rows_lost_or_duplicated(out), 0);
}

// replay compares its record with the stored row: a row the model no longer
// reproduces (here: a stored bound_ratio altered) is named, exit 1.
TEST(Replay, ComparesWithTheStoredRow) {
  const Reference& ref = reference();
  const std::string d = dir_for("replay");
  std::string out, err;
  Exit e = run_child({"replay", ref.file, "--run", "3", "--out", d + "/a.h5"}, d, &out, &err);
  EXPECT_TRUE(ran(e)) << err;
  EXPECT_NE(out.find("(identical to the stored row)"), std::string::npos) << out;
  // Reproduced bit for bit: 0 if the run is ok, else 1 (docs/INTERFACE.md 2.4).
  EXPECT_TRUE(e.is(out.find(": ok -> ") != std::string::npos ? 0 : 1)) << out;
  e = run_child({"replay", ref.partial, "--run", "30", "--out", d + "/b.h5"}, d, &out, &err);
  EXPECT_TRUE(ran(e)) << err;
  EXPECT_NE(out.find("holds no row"), std::string::npos) << out;
  // A run that is invalid_scenario (here t_end / output_dt beyond 1e6
  // samples for half the runs) replays as such, identical to its row.
  {
    const std::string inv = write_file(d + "/inv.ini",
                                       "[study]\nruns = 6\n[sim]\nt_end = 20\n"
                                       "output_dt = choice(0.1, 1e-6)\n");
    ASSERT_TRUE(ran(run_child({"run", inv, "--quiet", "--out", d + "/inv.h5"}, d)));
    const ResultsReader ri(d + "/inv.h5");
    std::vector<unsigned char> rb;
    ri.read(0, ri.rows(), rb);
    long k = -1;
    for (long i = 0; i < ri.rows() && k < 0; ++i)
      if (ri.schema().text(rb.data() + i * ri.schema().row_size(), ri.schema().find("outcome")) ==
          "invalid_scenario")
        k = i;
    ASSERT_GE(k, 0) << "no invalid_scenario run in the study";
    e = run_child({"replay", d + "/inv.h5", "--run", std::to_string(k), "--out", d + "/i.h5"}, d,
                  &out, &err);
    EXPECT_TRUE(e.is(1)) << err;
    EXPECT_NE(out.find("invalid_scenario"), std::string::npos) << out;
    EXPECT_NE(out.find("(identical to the stored row)"), std::string::npos) << out;
    // Never over the results file itself.
    e = run_child({"replay", d + "/inv.h5", "--run", "0", "--out", d + "/inv.h5"}, d, &out, &err);
    EXPECT_TRUE(e.is(2)) << err;
    EXPECT_EQ(ResultsReader(d + "/inv.h5").rows(), 6);
  }
  // Alter run 3's stored bound_ratio and e_ult.
  const ResultsReader good(ref.file);
  std::vector<unsigned char> buf;
  good.read(0, good.rows(), buf);
  const RowSchema& s = good.schema();
  for (const char* f : {"bound_ratio", "e_ult"}) {
    const double v = 0.123456;
    std::memcpy(buf.data() + 3 * s.row_size() + s.fields()[s.find(f)].offset, &v, 8);
  }
  {
    ResultsWriter w(d + "/altered.h5", good.meta(), s, true);
    w.append(buf.data(), static_cast<std::size_t>(good.rows()));
    w.commit();
  }
  e = run_child({"replay", d + "/altered.h5", "--run", "3", "--out", d + "/c.h5"}, d, &out, &err);
  // Not reproduced: 5, whatever the run's outcome (1 is a reproduced run that is not ok).
  EXPECT_TRUE(e.is(5)) << err;
  EXPECT_NE(out.find("DIFFERS"), std::string::npos) << out;
  EXPECT_TRUE(one_line_error(err));
  EXPECT_NE(err.find("e_ult"), std::string::npos) << err;
  EXPECT_NE(err.find("bound_ratio"), std::string::npos) << err;
}

// Issue "Hardening" 2 through the binary: mutated study files end in exit 0
// or 1 (the study ran) or 2 with one line naming the file; never a crash,
// a hang or another status.
TEST(HostileStudies, MutatedStudyFilesThroughTheBinary) {
  const std::string d = dir_for("studies");
  const char* nasty[] = {"nan",      "inf",      "-1",       "1e308",        "1e-320",
                         "uniform(", "choice()", "grid(1,2", "normal(0,-1)", "\"",
                         "[",        "=",        "é",        "\xff",         "1e12"};
  std::mt19937_64 g(4242);
  const int n = kSanitized ? 40 : 150;
  int ran_ok = 0, refused = 0;
  for (int t = 0; t < n; ++t) {
    std::string s = kStudy;
    for (int k = 0, m = 1 + static_cast<int>(g() % 3); k < m; ++k) {
      const std::size_t at = g() % s.size();
      switch (g() % 4) {
        case 0:
          s[at] = static_cast<char>(g() % 256);
          break;
        case 1:
          s.erase(at, 1 + g() % 30);
          break;
        case 2: {
          const auto eq = s.find('=', at);
          if (eq != std::string::npos) {
            const auto nl = s.find('\n', eq);
            const std::size_t len = (nl == std::string::npos ? s.size() : nl) - eq - 1;
            s.replace(eq + 1, len, std::string(" ") + nasty[g() % (sizeof nasty / sizeof *nasty)]);
          }
          break;
        }
        default:
          s.insert(at, g() % 2 ? "\n[bogus]\nx = 1\n" : "\nruns = 1e12\n");
      }
      if (s.empty()) s.push_back('x');
    }
    const std::string f = write_file(d + "/m.ini", s);
    std::string err;
    const Exit e = run_child({"run", f, "--runs", "2", "--threads", "1", "--quiet", "--force",
                              "--set", "sim.max_steps=20000", "--out", d + "/m.h5"},
                             d, nullptr, &err, -1, 120);
    ASSERT_FALSE(e.timed_out) << "hung on:\n" << s;
    ASSERT_TRUE(e.exited) << "signal " << e.signal << " on:\n" << s;
    if (e.is(2)) {
      ++refused;
      EXPECT_TRUE(one_line_error(err)) << s;
      EXPECT_TRUE(err.find(f) != std::string::npos || err.find("--set") != std::string::npos)
          << "the message does not name the file: " << err;
    } else {
      EXPECT_TRUE(ran(e)) << "exit " << e.code << ": " << err << "\non:\n" << s;
      ++ran_ok;
    }
  }
  std::printf("[figures] mutated study files through the binary: %d (%d ran, %d exit 2)\n", n,
              ran_ok, refused);
  EXPECT_GT(refused, n / 4);
}

// Issue "Hardening" 5 in one study: a grid whose points fail in different
// ways, each classified as reasoned from its parameters (fault_test.cpp has
// the single-run cases), and the file and report still complete.
TEST(NumericalFaults, MixedFailuresInOneStudyAreClassified) {
  const std::string d = dir_for("mixed");
  const std::string f = write_file(d + "/mixed.ini", R"([study]
name = mixed
runs = 1
sampler = grid
trajectories = 2
[contact]
eps = grid(0, 1e-2)
[controller]
v_star = 0.09
[path]
kind = rhombus
[initial]
d0 = grid(0.05, 0.6)
[sim]
d_limit = 0.5
max_steps = grid(5, 2000000)
laps = 1
)");
  std::string out, err;
  Exit e = run_child({"run", f, "--quiet", "--out", d + "/mixed.h5"}, d, &out, &err);
  ASSERT_TRUE(e.is(1)) << "every run fails: exit 1; " << err;
  const ResultsReader r(d + "/mixed.h5");
  ASSERT_EQ(r.rows(), 8);
  EXPECT_TRUE(r.meta().complete);
  EXPECT_EQ(r.trajectory_indices().size(), 2u);
  std::vector<unsigned char> buf;
  r.read(0, 8, buf);
  const RowSchema& s = r.schema();
  std::map<std::string, int> count;
  for (long i = 0; i < 8; ++i) {
    const unsigned char* row = buf.data() + i * s.row_size();
    const double eps = s.number(row, s.find("contact.eps"));
    const double d0 = s.number(row, s.find("initial.d0"));
    const double steps = s.number(row, s.find("sim.max_steps"));
    const std::string oc = s.text(row, s.find("outcome"));
    ++count[oc];
    SCOPED_TRACE("eps " + std::to_string(eps) + " d0 " + std::to_string(d0) + " max_steps " +
                 std::to_string(steps));
    if (d0 > 0.5) {
      // Starts beyond d_limit: out at the first accepted step.
      EXPECT_EQ(oc, "left_tube");
      EXPECT_LT(s.number(row, s.find("t_reached")), 0.01);
    } else if (steps == 5) {
      EXPECT_EQ(oc, "step_limit");
    } else if (eps > 0) {
      // Soft contact at 9 cm/s on a sharp corner: the slip dynamics blow
      // the velocities up at the first vertex (one eighth of the lap).
      EXPECT_EQ(oc, "diverged");
      const double lap = s.number(row, s.find("path_length"));
      EXPECT_NEAR(s.number(row, s.find("t_reached")), lap / 8 / 0.09, 0.02 * lap / 8 / 0.09);
    } else {
      // Rigid, sharp corner, k_v = 1: sliding along the vertex's bisector.
      EXPECT_EQ(oc, "chattering");
    }
    EXPECT_NE(oc, "integrator_failure");
  }
  EXPECT_EQ(count["left_tube"], 4);
  // The report of an all-failed study: every outcome counted, no headline.
  e = run_child({"report", d + "/mixed.h5", "--json"}, d, &out, &err);
  EXPECT_TRUE(e.is(0)) << err;
  EXPECT_NE(out.find("\"outcomes\": {\"left_tube\": 4, \"diverged\": 1, \"step_limit\": 2, "
                     "\"chattering\": 1}"),
            std::string::npos)
      << out.substr(0, 300);
  EXPECT_NE(out.find("\"headline\": {\"inside\": 0, \"n\": 0"), std::string::npos);
}
