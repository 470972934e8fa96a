// worker.hpp: the worker protocol, `slipbench worker` (serve_worker) and the
// coordinator's pool of workers (WorkerPool).
//
// Frames, both ways: a 16-byte header (magic "SLPW", protocol u32, type u32,
// payload length u32; little-endian: the machines of one allocation share
// the architecture), the payload and a newline byte (0x0a). Strings are u32
// length + bytes. The newline is for srun: slurmstepd forwards a step's
// stdout line by line (up to 1024 bytes at a time), holding back the bytes
// after the last newline until more come or the output ends, so a frame
// without one would wait there forever (protocol 1 did: its workers hung
// under srun before their READY).
//   HELLO  coordinator → worker: version, study text, seed u64, paired_grid
//          u8, the extra /runs columns (u32 count + strings), row size u64
//   READY  worker → coordinator: version, threads u32, row size u64
//   BATCH  coordinator → worker: n u32, dim u32, n × (index i64, dim × f64)
//   ROWS   worker → coordinator: n u32, n × (index i64, row bytes)
//   ERROR  either way: a message (the frame before a worker exits, or a bug
//          of ours in an evaluation)
#include "run/worker.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "run/engine.hpp"
#include "run/tasks.hpp"
#include "slipbench/study/study_file.hpp"
#include "slipbench/util/error.hpp"

extern char** environ;

namespace slipbench {

namespace {

enum FrameType : std::uint32_t { kHello = 1, kReady = 2, kBatch = 3, kRows = 4, kError = 5 };
constexpr std::size_t kHeader = 16;
// Every frame's last byte, after its payload (see the top: srun).
constexpr char kEnd = '\n';
// A batch is at most a few hundred runs: a larger length is a stream that
// is not this protocol, refused before anything is allocated for it.
constexpr std::uint32_t kMaxPayload = 1u << 28;
// A chunk that takes down this many workers in a row is a crash of ours on
// those runs, not bad luck with nodes: re-dispatching it again would take
// down every worker in turn.
constexpr int kMaxLosses = 3;

struct ProtocolError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Out {
  std::string b;
  void raw(const void* p, std::size_t n) { b.append(static_cast<const char*>(p), n); }
  void u32(std::uint32_t v) { raw(&v, 4); }
  void u64(std::uint64_t v) { raw(&v, 8); }
  void i64(std::int64_t v) { raw(&v, 8); }
  void f64(double v) { raw(&v, 8); }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
};

struct In {
  const char* p;
  const char* e;
  void raw(void* to, std::size_t n) {
    if (static_cast<std::size_t>(e - p) < n) throw ProtocolError("a frame shorter than its fields");
    std::memcpy(to, p, n);
    p += n;
  }
  const char* skip(std::size_t n) {
    if (static_cast<std::size_t>(e - p) < n) throw ProtocolError("a frame shorter than its fields");
    const char* at = p;
    p += n;
    return at;
  }
  std::uint32_t u32() {
    std::uint32_t v;
    raw(&v, 4);
    return v;
  }
  std::uint64_t u64() {
    std::uint64_t v;
    raw(&v, 8);
    return v;
  }
  std::int64_t i64() {
    std::int64_t v;
    raw(&v, 8);
    return v;
  }
  double f64() {
    double v;
    raw(&v, 8);
    return v;
  }
  std::string str() {
    const std::uint32_t n = u32();
    const char* at = skip(n);
    return {at, n};
  }
};

std::string frame(std::uint32_t type, const std::string& payload) {
  Out o;
  o.raw("SLPW", 4);
  o.u32(kWorkerProtocol);
  o.u32(type);
  o.u32(static_cast<std::uint32_t>(payload.size()));
  o.b += payload;
  o.b += kEnd;
  return o.b;
}

struct Header {
  std::uint32_t protocol, type, length;
};

/// The header at `p` (kHeader bytes); throws ProtocolError naming what is wrong.
Header parse_header(const char* p) {
  if (std::memcmp(p, "SLPW", 4) != 0)
    throw ProtocolError("not the slipbench worker protocol (no SLPW frame)");
  Header h;
  std::memcpy(&h.protocol, p + 4, 4);
  std::memcpy(&h.type, p + 8, 4);
  std::memcpy(&h.length, p + 12, 4);
  if (h.protocol != kWorkerProtocol)
    throw ProtocolError("worker protocol " + std::to_string(h.protocol) + ", this slipbench " +
                        SLIPBENCH_VERSION + " speaks protocol " + std::to_string(kWorkerProtocol));
  if (h.length > kMaxPayload)
    throw ProtocolError("a frame of " + std::to_string(h.length) + " bytes (not this protocol)");
  return h;
}

/// Writes all of `s`; false if the peer is gone. send(MSG_NOSIGNAL) on the
/// coordinator's socket: a lost worker is EPIPE here, never a SIGPIPE that
/// would kill the coordinator. (A worker's stdout may be a pipe, srun's:
/// write, and SIGPIPE then ends the worker, which has nobody to answer.)
bool write_all(int fd, const std::string& s, bool socket) {
  std::size_t off = 0;
  while (off < s.size()) {
    const ssize_t w = socket ? ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL)
                             : ::write(fd, s.data() + off, s.size() - off);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    off += static_cast<std::size_t>(w);
  }
  return true;
}

/// Reads exactly n bytes: n on success, 0 at a clean end of input (no byte
/// read), else throws ProtocolError (a truncated frame).
std::size_t read_exact(int fd, char* to, std::size_t n) {
  std::size_t off = 0;
  while (off < n) {
    const ssize_t r = ::read(fd, to + off, n - off);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) {
      if (off == 0) return 0;
      throw ProtocolError("the input ended inside a frame");
    }
    off += static_cast<std::size_t>(r);
  }
  return n;
}

/// Test seam (tests/run/worker_test.cpp): SLIPBENCH_TEST_WORKER_DIE=N:PATH
/// makes the one worker that first creates PATH kill itself (SIGKILL) after
/// computing its N-th row, before answering: a worker lost mid-batch, once.
struct DieHook {
  long after = -1;
  std::string path;
  std::atomic<long> rows{0};
  DieHook() {
    const char* e = std::getenv("SLIPBENCH_TEST_WORKER_DIE");
    if (!e) return;
    const std::string s = e;
    const auto c = s.find(':');
    if (c == std::string::npos) return;
    after = std::atol(s.substr(0, c).c_str());
    path = s.substr(c + 1);
  }
  void row_done() {
    if (after < 0 || ++rows != after) return;
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd < 0) return;
    ::close(fd);
    ::raise(SIGKILL);
  }
};

}  // namespace

int serve_worker(int in, int out, int threads) {
  std::optional<Study> study;
  RowSchema schema;
  std::size_t rs = 0;
  DieHook die;
  const int nt = worker_threads(threads, nullptr);
  tbb::task_arena arena(nt);
  auto fail = [&](const std::string& msg) {
    std::fprintf(stderr, "slipbench worker: %s\n", msg.c_str());
    Out o;
    o.str(msg);
    write_all(out, frame(kError, o.b), false);
    return 2;
  };
  std::vector<char> buf;
  for (;;) {
    char head[kHeader];
    Header h{};
    try {
      if (read_exact(in, head, kHeader) == 0) return 0;
      h = parse_header(head);
      buf.resize(h.length + 1);
      if (read_exact(in, buf.data(), h.length + 1) == 0)
        throw ProtocolError("the input ended inside a frame");
      if (buf[h.length] != kEnd) throw ProtocolError("a frame without its end byte");
      buf.pop_back();
    } catch (const ProtocolError& e) {
      return fail(e.what());
    }
    In r{buf.data(), buf.data() + buf.size()};
    try {
      if (h.type == kHello) {
        const std::string version = r.str();
        if (version != SLIPBENCH_VERSION)
          return fail("this worker is slipbench " + std::string(SLIPBENCH_VERSION) +
                      ", the coordinator slipbench " + version +
                      " (every node must run the same build)");
        const std::string text = r.str();
        const std::uint64_t seed = r.u64();
        const bool paired = r.u32() != 0;
        std::vector<std::string> cols(r.u32());
        for (auto& c : cols) c = r.str();
        const std::uint64_t want_rs = r.u64();
        try {
          study.emplace(make_study(parse_study_text(text, "<coordinator's study>")));
        } catch (const InputError& e) {
          return fail(std::string("the coordinator's study: ") + e.what());
        }
        study->paired_grid = paired;
        schema = RowSchema::with_columns(cols);
        rs = schema.row_size();
        // The study re-read must be the coordinator's, byte for byte: then
        // every row is the one it would compute itself.
        if (study->text != text || study->seed != seed || rs != want_rs)
          return fail("the coordinator's study does not read back identically here");
        Out o;
        o.str(SLIPBENCH_VERSION);
        o.u32(static_cast<std::uint32_t>(nt));
        o.u64(rs);
        if (!write_all(out, frame(kReady, o.b), false)) return 0;
      } else if (h.type == kBatch) {
        if (!study) return fail("a batch before the hello");
        const std::uint32_t n = r.u32(), dim = r.u32();
        if (dim != study->dimensions())
          return fail("a batch of " + std::to_string(dim) + "-dimensional points for " +
                      std::to_string(study->dimensions()) + " random keys");
        std::vector<long> index(n);
        std::vector<std::vector<double>> us(n, std::vector<double>(dim));
        for (std::uint32_t k = 0; k < n; ++k) {
          index[k] = r.i64();
          for (auto& x : us[k]) x = r.f64();
        }
        std::vector<unsigned char> rows(static_cast<std::size_t>(n) * rs, 0);
        std::atomic<std::uint32_t> next{0};
        std::mutex em;
        std::string error;
        tasks::run_tasks(arena, static_cast<std::size_t>(nt), [&](std::size_t) {
          for (std::uint32_t k; (k = next++) < n;) {
            try {
              evaluate_row(*study, index[k], us[k], schema, rows.data() + k * rs);
              die.row_done();
            } catch (const std::exception& e) {
              const std::lock_guard<std::mutex> lock(em);
              if (error.empty()) error = "in run " + std::to_string(index[k]) + ": " + e.what();
              next = n;
            }
          }
        });
        Out o;
        if (!error.empty()) {
          // A bug of ours: the coordinator stops the study with it.
          o.str(error);
          if (!write_all(out, frame(kError, o.b), false)) return 0;
          continue;
        }
        o.u32(n);
        for (std::uint32_t k = 0; k < n; ++k) {
          o.i64(index[k]);
          o.raw(rows.data() + k * rs, rs);
        }
        if (!write_all(out, frame(kRows, o.b), false)) return 0;
      } else {
        return fail("an unexpected frame (type " + std::to_string(h.type) + ")");
      }
    } catch (const ProtocolError& e) {
      return fail(e.what());
    }
  }
}

struct WorkerPool::Impl {
  struct Chunk {
    std::vector<RemoteTask> tasks;
    int losses = 0;
  };
  enum class State { kDown, kStarting, kIdle, kBusy };
  struct Slot {
    int fd = -1;
    pid_t pid = -1;
    State state = State::kDown;
    bool ever_ready = false;
    int threads = 1;
    std::string in;  // bytes received, not yet a whole frame
    Chunk chunk;
  };

  const Study& study;
  const RowSchema& schema;
  std::string cmd;
  std::vector<std::string>& warnings;
  std::string hello;
  std::vector<Slot> slots;
  std::deque<Chunk> lost;
  bool started = false;
  int restarts = 0;
  std::string last_loss;

  Impl(const Study& s, const RowSchema& sc, int n, std::string c, std::vector<std::string>& w)
      : study(s), schema(sc), cmd(std::move(c)), warnings(w), slots(static_cast<std::size_t>(n)) {
    Out o;
    o.str(SLIPBENCH_VERSION);
    o.str(study.text);
    o.u64(study.seed);
    o.u32(study.paired_grid ? 1 : 0);
    const auto& fields = schema.fields();
    const std::size_t first = RowSchema::standard().fields().size();
    o.u32(static_cast<std::uint32_t>(fields.size() - first));
    for (std::size_t f = first; f < fields.size(); ++f) o.str(fields[f].name);
    o.u64(schema.row_size());
    hello = frame(kHello, o.b);
  }

  std::string name(std::size_t k) const { return "worker " + std::to_string(k + 1); }

  void start(std::size_t k) {
    Slot& s = slots[k];
    int sv[2];
    // CLOEXEC: no other worker inherits this one's end, so its EOF is seen.
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
      throw IoError(std::string("cannot make a worker's socket: ") + std::strerror(errno));
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, sv[1], 0);
    posix_spawn_file_actions_adddup2(&fa, sv[1], 1);
    posix_spawnattr_t at;
    posix_spawnattr_init(&at);
    // Its own process group: Ctrl-C reaches the coordinator only, which
    // writes what is done; the workers end when their input closes.
    posix_spawnattr_setflags(&at, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&at, 0);
    std::string sh = "/bin/sh", dash_c = "-c", c = cmd;
    char* argv[] = {sh.data(), dash_c.data(), c.data(), nullptr};
    pid_t pid = -1;
    const int e = posix_spawn(&pid, "/bin/sh", &fa, &at, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&at);
    ::close(sv[1]);
    if (e != 0) {
      ::close(sv[0]);
      throw IoError("cannot start a worker (" + cmd + "): " + std::strerror(e));
    }
    s.fd = sv[0];
    s.pid = pid;
    s.in.clear();
    s.state = State::kStarting;
    // A worker gone at once shows as the end of its input, read below.
    write_all(s.fd, hello, true);
  }

  /// Reaps slot k's process: "exited with status 9", "killed by signal 9".
  std::string reap(Slot& s, double wait_s) {
    std::string how = "still running; killed";
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
    int st = 0;
    for (;;) {
      const pid_t r = ::waitpid(s.pid, &st, WNOHANG);
      if (r == s.pid || r < 0) break;
      if (std::chrono::steady_clock::now() > end) {
        ::kill(s.pid, SIGKILL);
        ::waitpid(s.pid, &st, 0);
        s.pid = -1;
        return how;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    s.pid = -1;
    if (WIFEXITED(st)) return "exited with status " + std::to_string(WEXITSTATUS(st));
    if (WIFSIGNALED(st)) return "killed by signal " + std::to_string(WTERMSIG(st));
    return "ended";
  }

  /// Slot k's connection closed: its chunk goes back to the queue (or stops
  /// the study after kMaxLosses), and the slot is restarted if it had
  /// worked before.
  void lose(std::size_t k) {
    Slot& s = slots[k];
    ::close(s.fd);
    s.fd = -1;
    const std::string how = reap(s, 2);
    const State was = s.state;
    s.state = State::kDown;
    if (was == State::kStarting) {
      // Never answered its hello: a command that does not start a worker
      // (its own message is on stderr above). Not restarted.
      if (!s.in.empty() && s.in.size() >= 4 && std::memcmp(s.in.data(), "SLPW", 4) != 0)
        throw InputError("--worker-cmd '" + cmd + "': " + name(k) +
                         " wrote something else than the worker protocol on its stdout (" + how +
                         ")");
      last_loss = name(k) + " " + how + " before its hello";
      warnings.push_back(last_loss + " (--worker-cmd '" + cmd + "'); continued without it");
      return;
    }
    last_loss = name(k) + " " + how;
    if (was == State::kBusy) {
      Chunk c = std::move(s.chunk);
      s.chunk = {};
      const long a = c.tasks.front().index, b = c.tasks.back().index;
      if (++c.losses >= kMaxLosses)
        throw std::runtime_error("runs " + std::to_string(a) + ".." + std::to_string(b) +
                                 " were lost with " + std::to_string(kMaxLosses) +
                                 " workers in a row (the last: " + last_loss +
                                 "): a crash of slipbench on these runs?");
      warnings.push_back(name(k) + " was lost (" + how + ") with runs " + std::to_string(a) + ".." +
                         std::to_string(b) + " in flight; they were computed again");
      lost.push_front(std::move(c));
    } else {
      warnings.push_back(name(k) + " was lost (" + how + ") while idle");
    }
    if (s.ever_ready && restarts < 4 * static_cast<int>(slots.size())) {
      ++restarts;
      start(k);
    }
  }

  /// Handles the whole frames in slot k's input; returns false if the
  /// worker must be treated as lost (it said so with an ERROR frame first:
  /// never; that throws).
  void take_frames(std::size_t k,
                   const std::function<void(const RemoteTask&, const unsigned char*)>& done) {
    Slot& s = slots[k];
    std::size_t off = 0;
    while (s.in.size() - off >= kHeader) {
      Header h{};
      try {
        h = parse_header(s.in.data() + off);
      } catch (const ProtocolError& e) {
        if (s.state == State::kStarting)
          throw InputError("--worker-cmd '" + cmd + "': " + name(k) + ": " + e.what());
        throw std::runtime_error(name(k) + ": " + e.what());
      }
      if (s.in.size() - off - kHeader < h.length + 1) break;
      if (s.in[off + kHeader + h.length] != kEnd) {
        const std::string what = name(k) + ": a frame without its end byte";
        if (s.state == State::kStarting) throw InputError("--worker-cmd '" + cmd + "': " + what);
        throw std::runtime_error(what);
      }
      In r{s.in.data() + off + kHeader, s.in.data() + off + kHeader + h.length};
      off += kHeader + h.length + 1;
      try {
        if (h.type == kError) {
          const std::string msg = r.str();
          if (s.state == State::kStarting) throw InputError(name(k) + " refused: " + msg);
          throw std::runtime_error(name(k) + ": " + msg);
        }
        if (h.type == kReady && s.state == State::kStarting) {
          const std::string v = r.str();
          if (v != SLIPBENCH_VERSION)
            throw InputError(name(k) + " is slipbench " + v + ", this coordinator slipbench " +
                             SLIPBENCH_VERSION + " (every node must run the same build)");
          s.threads = static_cast<int>(std::max<std::uint32_t>(1, r.u32()));
          if (r.u64() != schema.row_size())
            throw InputError(name(k) + " packs rows of another size (another build?)");
          s.state = State::kIdle;
          s.ever_ready = true;
        } else if (h.type == kRows && s.state == State::kBusy) {
          const std::uint32_t n = r.u32();
          if (n != s.chunk.tasks.size())
            throw std::runtime_error(name(k) + " answered " + std::to_string(n) +
                                     " rows to a batch of " + std::to_string(s.chunk.tasks.size()));
          for (const RemoteTask& t : s.chunk.tasks) {
            const long idx = r.i64();
            const auto* row = reinterpret_cast<const unsigned char*>(r.skip(schema.row_size()));
            if (idx != t.index || schema.index(row) != t.index)
              throw std::runtime_error(name(k) + " answered run " + std::to_string(idx) +
                                       " for run " + std::to_string(t.index));
            done(t, row);
          }
          s.chunk = {};
          s.state = State::kIdle;
        } else {
          throw std::runtime_error(name(k) + " sent an unexpected frame (type " +
                                   std::to_string(h.type) + ")");
        }
      } catch (const ProtocolError& e) {
        throw std::runtime_error(name(k) + ": " + e.what());
      }
    }
    s.in.erase(0, off);
  }

  bool dispatch(std::size_t k, Chunk c) {
    Slot& s = slots[k];
    Out o;
    o.u32(static_cast<std::uint32_t>(c.tasks.size()));
    o.u32(static_cast<std::uint32_t>(study.dimensions()));
    for (const RemoteTask& t : c.tasks) {
      o.i64(t.index);
      for (const double x : t.u) o.f64(x);
    }
    s.chunk = std::move(c);
    s.state = State::kBusy;
    return write_all(s.fd, frame(kBatch, o.b), true);
  }

  ~Impl() {
    // The end of input ends a worker (and srun's step with it).
    for (Slot& s : slots)
      if (s.fd >= 0) {
        ::close(s.fd);
        s.fd = -1;
      }
    for (Slot& s : slots)
      if (s.pid > 0) reap(s, 10);
  }
};

WorkerPool::WorkerPool(const Study& study, const RowSchema& schema, int workers, std::string cmd,
                       std::vector<std::string>& warnings)
    : impl_(std::make_unique<Impl>(study, schema, workers, std::move(cmd), warnings)) {}

WorkerPool::~WorkerPool() = default;

bool WorkerPool::run(const std::function<void(std::vector<RemoteTask>&, std::size_t)>& next,
                     const std::function<void(const RemoteTask&, const unsigned char*)>& done,
                     const StopToken& stop) {
  Impl& m = *impl_;
  using State = Impl::State;
  if (!m.started) {
    m.started = true;
    for (std::size_t k = 0; k < m.slots.size(); ++k) m.start(k);
  }
  bool exhausted = false;
  std::vector<pollfd> fds;
  std::vector<std::size_t> who;
  char buf[65536];
  for (;;) {
    // Hand out work to every idle worker: a lost chunk first.
    for (std::size_t k = 0; k < m.slots.size() && !stop.stop_requested(); ++k) {
      if (m.slots[k].state != State::kIdle) continue;
      Impl::Chunk c;
      if (!m.lost.empty()) {
        c = std::move(m.lost.front());
        m.lost.pop_front();
      } else if (!exhausted) {
        // A few runs per thread of the worker: small enough to balance
        // heavy-tailed run costs and to lose little with a worker.
        next(c.tasks, static_cast<std::size_t>(2 * m.slots[k].threads));
        if (c.tasks.empty()) exhausted = true;
      }
      if (c.tasks.empty()) continue;
      if (!m.dispatch(k, std::move(c))) m.lose(k);
    }
    bool busy = false, starting = false;
    for (const auto& s : m.slots) {
      busy |= s.state == State::kBusy;
      starting |= s.state == State::kStarting;
    }
    if (!busy) {
      if (stop.stop_requested()) return false;
      if (exhausted && m.lost.empty()) return true;
      if (!starting) {
        bool any_ready = false;
        for (const auto& s : m.slots) any_ready |= s.ever_ready;
        if (!any_ready)
          throw InputError("--worker-cmd '" + m.cmd + "': no worker started (" + m.last_loss +
                           "; its messages are above)");
        throw IoError("every worker is lost (the last: " + m.last_loss + ")");
      }
    }
    fds.clear();
    who.clear();
    for (std::size_t k = 0; k < m.slots.size(); ++k)
      if (m.slots[k].fd >= 0) {
        fds.push_back({m.slots[k].fd, POLLIN, 0});
        who.push_back(k);
      }
    // A timeout, to see a stop request between answers.
    const int r = ::poll(fds.data(), fds.size(), 200);
    if (r < 0 && errno != EINTR)
      throw IoError(std::string("waiting for the workers: ") + std::strerror(errno));
    if (r <= 0) continue;
    for (std::size_t j = 0; j < fds.size(); ++j) {
      if (!(fds[j].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const std::size_t k = who[j];
      const ssize_t got = ::read(m.slots[k].fd, buf, sizeof buf);
      if (got < 0 && errno == EINTR) continue;
      if (got <= 0) {
        m.lose(k);
        continue;
      }
      m.slots[k].in.append(buf, static_cast<std::size_t>(got));
      m.take_frames(k, done);
    }
  }
}

}  // namespace slipbench
