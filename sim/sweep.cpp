#include "sim/sweep.h"

#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "common/config.h"
#include "common/output_file.h"
#include "common/rng.h"

namespace quadland::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kTrialsFile = "trials.jsonl";
constexpr const char* kManifestFile = "sweep.json";
constexpr const char* kSummaryFile = "summary.json";
constexpr const char* kLockFile = ".lock";
constexpr const char* kPlanFile = "plan.json";
constexpr int kManifestFormat = 1;
// A worker that dies this many times on one trial gets the trial recorded as a crash.
constexpr int kMaxWorkerDeathsPerTrial = 2;
// Upper bound of one message from a worker; a trial record is a few hundred bytes.
constexpr std::uint32_t kMaxMessage = 64u << 20;

std::string Errno() { return std::strerror(errno); }

std::string JoinPath(const std::string& dir, const char* name) {
  return (fs::path(dir) / name).string();
}

// ---------- files ----------

void MakeOutDir(const std::string& dir) {
  if (dir.empty()) throw SweepInputError("--out: empty directory name");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    throw SweepInputError("--out " + dir + ": cannot create directory: " + ec.message());
  }
  if (!fs::is_directory(dir, ec)) {
    throw SweepInputError("--out " + dir + ": not a directory");
  }
  // Permission bits do not tell (root ignores them, read-only mounts do not show): try.
  const std::string probe = JoinPath(dir, ".write_test");
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0 && (errno == ENOSPC || errno == EIO || errno == EDQUOT)) {
    throw OutputError("--out " + dir, "cannot create a file", errno);  // a failure, not bad input
  }
  if (fd < 0) throw SweepInputError("--out " + dir + ": not writable: " + Errno());
  ::close(fd);
  ::unlink(probe.c_str());
}

bool ReadWholeFile(const std::string& path, std::string* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  *out = ss.str();
  return true;
}

// Exclusive lock on DIR/.lock for the lifetime of the object.
class DirLock {
 public:
  explicit DirLock(const std::string& dir) {
    const std::string path = JoinPath(dir, kLockFile);
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw SweepInputError(path + ": cannot open: " + Errno());
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd_);
      throw SweepInputError("--out " + dir + ": another sweep is running in this directory");
    }
  }
  ~DirLock() { ::close(fd_); }
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
};

// ---------- records on disk ----------

struct LoadedRecords {
  std::vector<TrialResult> records;
  std::uint64_t torn_bytes = 0;
};

enum class TornLine { kCut, kSkip, kSkipQuietly };

// Reads DIR/trials.jsonl (missing file: no records). Checks every complete line against the
// manifest. A last line without its newline is torn: cut off the file (kCut) or only skipped.
LoadedRecords LoadRecords(const std::string& dir, const SweepManifest& m, TornLine torn) {
  LoadedRecords out;
  const std::string path = JoinPath(dir, kTrialsFile);
  std::string text;
  if (!ReadWholeFile(path, &text)) {
    if (fs::exists(path)) throw SweepInputError(path + ": cannot read");
    return out;
  }
  const std::size_t last_nl = text.rfind('\n');
  const std::size_t complete = last_nl == std::string::npos ? 0 : last_nl + 1;
  if (complete < text.size()) {
    out.torn_bytes = text.size() - complete;
    if (torn == TornLine::kCut) {
      if (::truncate(path.c_str(), static_cast<off_t>(complete)) != 0) {
        throw std::runtime_error(path + ": cannot cut off the torn last line: " + Errno());
      }
      std::cerr << "quadland sweep: " << path << ": cut off a torn last line (" << out.torn_bytes
                << " bytes); that trial runs again\n";
    } else if (torn == TornLine::kSkip) {
      std::cerr << "quadland sweep: " << path << ": ignoring a torn last line (" << out.torn_bytes
                << " bytes)\n";
    }
    text.resize(complete);
  }
  std::set<std::uint64_t> seen;
  std::size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    const std::string where = path + ":" + std::to_string(line_no) + ": ";
    TrialResult r;
    try {
      r = TrialResultFromJson(json::parse(line));
    } catch (const std::exception& e) {
      throw SweepInputError(where + "not a trial record (" + e.what() + ")");
    }
    if (r.index >= m.trials) {
      throw SweepInputError(where + "trial index " + std::to_string(r.index) + " is outside 0.." +
                            std::to_string(m.trials - 1));
    }
    if (!m.shard.Contains(r.index)) {
      throw SweepInputError(where + "trial index " + std::to_string(r.index) + " is not in shard " +
                            m.shard.ToString());
    }
    if (r.seed != TrialSeed(m.base_seed, r.index)) {
      throw SweepInputError(where + "seed of trial " + std::to_string(r.index) +
                            " is not TrialSeed(" + std::to_string(m.base_seed) + ", index)");
    }
    if (!seen.insert(r.index).second) {
      throw SweepInputError(where + "trial " + std::to_string(r.index) + " recorded twice");
    }
    out.records.push_back(std::move(r));
  }
  return out;
}

std::optional<SweepManifest> LoadManifest(const std::string& dir) {
  const std::string path = JoinPath(dir, kManifestFile);
  std::string text;
  if (!ReadWholeFile(path, &text)) return std::nullopt;
  try {
    return SweepManifestFromJson(json::parse(text));
  } catch (const std::exception& e) {
    throw SweepInputError(path + ": not a sweep manifest (" + e.what() + ")");
  }
}

// What differs between two manifests, as "what (a vs b)" items; the scene path is not compared.
std::vector<std::string> ManifestDiffs(const SweepManifest& a, const SweepManifest& b,
                                       bool with_shard) {
  std::vector<std::string> diffs;
  if (a.scene_hash != b.scene_hash) {
    diffs.push_back("scene content (" + a.scene_path + " " + a.scene_hash + " vs " + b.scene_path +
                    " " + b.scene_hash + ")");
  }
  if (a.base_seed != b.base_seed) {
    diffs.push_back("--seed (" + std::to_string(a.base_seed) + " vs " +
                    std::to_string(b.base_seed) + ")");
  }
  if (a.trials != b.trials) {
    diffs.push_back("--trials (" + std::to_string(a.trials) + " vs " + std::to_string(b.trials) +
                    ")");
  }
  if (with_shard && !(a.shard == b.shard)) {
    diffs.push_back("--shard (" + a.shard.ToString() + " vs " + b.shard.ToString() + ")");
  }
  return diffs;
}

std::string JoinDiffs(const std::vector<std::string>& diffs) {
  std::string out;
  for (const std::string& d : diffs) out += " " + d + ";";
  return out;
}

// Trials of shard K/M of N: the indices K-1, K-1+M, ... below N.
std::uint64_t TrialsInShard(const SweepManifest& m) {
  return m.trials > m.shard.k - 1 ? (m.trials - (m.shard.k - 1) + m.shard.m - 1) / m.shard.m : 0;
}

// Refuses a request whose directory holds records of another sweep.
void CheckSameSweep(const std::string& dir, const SweepManifest& old, std::size_t records,
                    const SweepManifest& m) {
  if (records == 0) return;
  const std::vector<std::string> diffs = ManifestDiffs(old, m, /*with_shard=*/true);
  if (diffs.empty()) return;
  throw SweepInputError("--out " + dir + " holds " + std::to_string(records) +
                        " trials of a different sweep; differs in:" + JoinDiffs(diffs) +
                        " use another --out directory");
}

std::string Dump(const json& j) { return j.dump(2) + "\n"; }

// ---------- worker processes ----------

// Message from a worker: 1 byte kind, 4 bytes length (host order), payload.
enum : char {
  kMsgResult = 'R',       // payload: a trial record (JSON)
  kMsgConfigError = 'C',  // payload: {"file", "line", "key", "rule"}
  kMsgFatal = 'F',        // payload: text
};

bool ReadFull(int fd, void* buf, std::size_t n) {
  char* p = static_cast<char*>(buf);
  while (n > 0) {
    const ssize_t r = ::read(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

bool SendFull(int fd, const void* buf, std::size_t n) {
  const char* p = static_cast<const char*>(buf);
  while (n > 0) {
    // MSG_NOSIGNAL: a closed peer gives EPIPE here instead of killing us with SIGPIPE.
    const ssize_t r = ::send(fd, p, n, MSG_NOSIGNAL);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

TrialResult ErrorRecord(std::uint64_t index, std::uint64_t seed, const std::string& error) {
  TrialResult r;
  r.index = index;
  r.seed = seed;
  r.outcome = Outcome::kCrash;
  r.error = error;
  return r;
}

// The worker's life: read an index, run the trial, send the result; until the parent closes
// the socket. Never returns.
[[noreturn]] void WorkerMain(int fd, std::uint64_t base_seed, const TrialFunction& trial) {
  for (;;) {
    std::uint64_t index = 0;
    if (!ReadFull(fd, &index, sizeof index)) ::_exit(0);
    const std::uint64_t seed = TrialSeed(base_seed, index);
    char kind = kMsgResult;
    std::string payload;
    try {
      TrialResult r = trial(index, seed);
      r.index = index;
      r.seed = seed;
      try {
        payload = ToJson(r).dump();
      } catch (const std::exception& e) {
        payload =
            ToJson(ErrorRecord(index, seed, std::string("invalid result: ") + e.what())).dump();
      }
    } catch (const config::ConfigError& e) {
      kind = kMsgConfigError;
      payload =
          json{{"file", e.file()}, {"line", e.line()}, {"key", e.key()}, {"rule", e.rule()}}.dump();
    } catch (const FatalTrialError& e) {
      kind = kMsgFatal;
      payload = e.what();
    } catch (const std::exception& e) {
      payload = ToJson(ErrorRecord(index, seed, std::string("exception: ") + e.what())).dump();
    } catch (...) {
      payload = ToJson(ErrorRecord(index, seed, "exception of unknown type")).dump();
    }
    const std::uint32_t len = static_cast<std::uint32_t>(payload.size());
    if (!SendFull(fd, &kind, 1) || !SendFull(fd, &len, sizeof len) ||
        !SendFull(fd, payload.data(), payload.size())) {
      ::_exit(1);
    }
  }
}

std::string DescribeExit(int status) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = ::strsignal(sig);
    return "killed by signal " + std::to_string(sig) + " (" + (name ? name : "?") + ")";
  }
  if (WIFEXITED(status)) return "exited with status " + std::to_string(WEXITSTATUS(status));
  return "ended with wait status " + std::to_string(status);
}

struct Worker {
  pid_t pid = -1;
  int fd = -1;
  bool busy = false;
  std::uint64_t index = 0;  // the trial in flight when busy
  std::string inbox;        // bytes received, not yet a whole message
};

// The set of live workers. The destructor kills (SIGKILL) and reaps any still running, so an
// exception in the parent leaves no process behind.
class WorkerPool {
 public:
  WorkerPool(std::uint64_t base_seed, const TrialFunction& trial, std::vector<int> close_in_child)
      : base_seed_(base_seed), trial_(trial), close_in_child_(std::move(close_in_child)) {}
  ~WorkerPool() {
    for (Worker& w : workers_) {
      if (w.pid > 0) {
        ::kill(w.pid, SIGKILL);
        int status = 0;
        ::waitpid(w.pid, &status, 0);
      }
      if (w.fd >= 0) ::close(w.fd);
    }
  }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  std::vector<Worker>& workers() { return workers_; }

  Worker& Spawn() {
    int sv[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) {
      throw std::runtime_error("socketpair: " + Errno());
    }
    // Anything buffered in stdio would otherwise be written twice, by parent and child.
    std::fflush(nullptr);
    std::cout.flush();
    std::cerr.flush();
    const pid_t parent = ::getpid();
    const pid_t pid = ::fork();
    if (pid < 0) {
      ::close(sv[0]);
      ::close(sv[1]);
      throw std::runtime_error("fork: " + Errno());
    }
    if (pid == 0) {
      // Child. Die with the parent; close every descriptor that belongs to the parent's role.
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(0);  // the parent died before prctl
      ::close(sv[0]);
      for (const Worker& w : workers_) {
        if (w.fd >= 0) ::close(w.fd);
      }
      for (int fd : close_in_child_) ::close(fd);
      WorkerMain(sv[1], base_seed_, trial_);
    }
    ::close(sv[1]);
    Worker w;
    w.pid = pid;
    w.fd = sv[0];
    workers_.push_back(std::move(w));
    return workers_.back();
  }

  // Closes the socket (the worker then exits) and reaps it.
  void Retire(std::size_t i) {
    Worker& w = workers_[i];
    ::close(w.fd);
    w.fd = -1;
    int status = 0;
    ::waitpid(w.pid, &status, 0);
    w.pid = -1;
    workers_.erase(workers_.begin() + static_cast<std::ptrdiff_t>(i));
  }

  // The worker's socket closed on its own: reap it and say how it ended.
  std::string Bury(std::size_t i) {
    Worker& w = workers_[i];
    ::close(w.fd);
    w.fd = -1;
    int status = 0;
    ::waitpid(w.pid, &status, 0);
    w.pid = -1;
    workers_.erase(workers_.begin() + static_cast<std::ptrdiff_t>(i));
    return DescribeExit(status);
  }

 private:
  std::uint64_t base_seed_;
  const TrialFunction& trial_;
  std::vector<int> close_in_child_;
  std::vector<Worker> workers_;
};

// ---------- progress ----------

std::string FormatDuration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  } else if (t >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%lds", t);
  }
  return buf;
}

class ProgressBar {
 public:
  ProgressBar(bool enabled, std::uint64_t done_before, std::uint64_t total)
      : enabled_(enabled && ::isatty(STDERR_FILENO)),
        done_before_(done_before),
        total_(total),
        start_(std::chrono::steady_clock::now()) {}

  void Update(std::uint64_t done_now, bool force = false) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const std::uint64_t done = done_before_ + done_now;
    const double frac = total_ ? static_cast<double>(done) / static_cast<double>(total_) : 1.0;
    const int width = 30;
    const int filled = static_cast<int>(frac * width);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.resize(width, '.');
    const double rate = elapsed > 0 ? static_cast<double>(done_now) / elapsed : 0.0;
    const double eta = rate > 0 ? static_cast<double>(total_ - done) / rate : NAN;
    char line[200];
    std::snprintf(line, sizeof line, "\r[%s] %llu/%llu %5.1f%%  %.2f trials/s  ETA %s   ",
                  bar.c_str(), static_cast<unsigned long long>(done),
                  static_cast<unsigned long long>(total_), 100.0 * frac, rate,
                  done_now ? FormatDuration(eta).c_str() : "?");
    std::fputs(line, stderr);
    std::fflush(stderr);
    drawn_ = true;
  }
  void Finish() {
    if (enabled_ && drawn_) std::fputs("\n", stderr);
  }

 private:
  bool enabled_;
  std::uint64_t done_before_;
  std::uint64_t total_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_{};
  bool drawn_ = false;
};

// ---------- statistics helpers ----------

json Num(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

json Stats(const std::vector<double>& v, std::initializer_list<std::pair<const char*, double>> ps,
           bool with_max) {
  json j = json::object();
  j["n"] = v.size();
  for (const auto& [name, p] : ps) j[name] = Num(Percentile(v, p));
  if (with_max) {
    j["max"] = v.empty() ? json(nullptr) : json(*std::max_element(v.begin(), v.end()));
  }
  return j;
}

}  // namespace

// ---------- public ----------

std::string Shard::ToString() const { return std::to_string(k) + "/" + std::to_string(m); }

Shard ParseShard(const std::string& text) {
  const auto bad = [&](const std::string& rule) -> SweepInputError {
    return SweepInputError("--shard '" + text + "': " + rule);
  };
  const std::size_t slash = text.find('/');
  if (slash == std::string::npos) throw bad("expected K/M, e.g. 1/4");
  const std::string ks = text.substr(0, slash);
  const std::string ms = text.substr(slash + 1);
  const auto digits = [](const std::string& s) {
    return !s.empty() && s.size() <= 10 &&
           std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  if (!digits(ks) || !digits(ms)) throw bad("expected K/M with K and M positive integers");
  Shard s;
  s.k = std::stoull(ks);
  s.m = std::stoull(ms);
  if (s.m < 1 || s.m > 1000000000ull) throw bad("M must be in 1..1000000000");
  if (s.k < 1 || s.k > s.m) {
    throw bad("K must be in 1.." + std::to_string(s.m) + " (K is 1-based)");
  }
  return s;
}

json ToJson(const SweepManifest& m) {
  return json{{"format", kManifestFormat}, {"scene", m.scene_path}, {"scene_hash", m.scene_hash},
              {"base_seed", m.base_seed},  {"trials", m.trials},    {"shard", m.shard.ToString()}};
}

SweepManifest SweepManifestFromJson(const json& j) {
  if (!j.is_object()) throw std::invalid_argument("not a JSON object");
  if (j.value("format", 0) != kManifestFormat) {
    throw std::invalid_argument("unknown manifest format");
  }
  SweepManifest m;
  m.scene_path = j.at("scene").get<std::string>();
  m.scene_hash = j.at("scene_hash").get<std::string>();
  m.base_seed = j.at("base_seed").get<std::uint64_t>();
  m.trials = j.at("trials").get<std::uint64_t>();
  try {
    m.shard = ParseShard(j.at("shard").get<std::string>());
  } catch (const SweepInputError& e) {
    throw std::invalid_argument(e.what());
  }
  return m;
}

std::optional<double> Percentile(std::vector<double> values, double p) {
  if (values.empty()) return std::nullopt;
  if (!(p >= 0.0 && p <= 1.0)) throw std::invalid_argument("percentile outside [0, 1]");
  std::sort(values.begin(), values.end());
  const double h = static_cast<double>(values.size() - 1) * p;
  const std::size_t lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (h - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

Interval WilsonInterval(std::uint64_t k, std::uint64_t n, double z) {
  if (n == 0 || k > n) throw std::invalid_argument("WilsonInterval: need 0 <= k <= n, n > 0");
  const double nn = static_cast<double>(n);
  const double p = static_cast<double>(k) / nn;
  const double z2 = z * z;
  const double denom = 1.0 + z2 / nn;
  const double centre = (p + z2 / (2.0 * nn)) / denom;
  const double half = z / denom * std::sqrt(p * (1.0 - p) / nn + z2 / (4.0 * nn * nn));
  // Clamp the rounding residue at the ends (k = 0 or k = n gives exactly 0 or 1 in theory).
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

json Summarize(const SweepManifest& manifest, std::vector<TrialResult> records) {
  std::sort(records.begin(), records.end(),
            [](const TrialResult& a, const TrialResult& b) { return a.index < b.index; });
  json s = json::object();
  s["scene"] = manifest.scene_path;
  s["scene_hash"] = manifest.scene_hash;
  s["base_seed"] = manifest.base_seed;
  s["trials_planned"] = manifest.trials;
  s["shard"] = manifest.shard.ToString();
  // Trials of the shard: indices K−1, K−1+M, ... below N.
  const std::uint64_t in_shard = TrialsInShard(manifest);
  s["trials"] = records.size();
  s["complete"] = records.size() == in_shard;

  std::map<Outcome, std::uint64_t> counts;
  std::uint64_t errors = 0;
  std::vector<double> td, tx, ty, ttl, yaw, vv, vh, tilt, excursion, frames;
  bool all_xy = true;
  for (const TrialResult& r : records) {
    ++counts[r.outcome];
    if (!r.error.empty()) {
      ++errors;
      continue;
    }
    if (r.touchdown_error_m) {
      td.push_back(*r.touchdown_error_m);
      if (r.touchdown_xy_D_m) {
        tx.push_back((*r.touchdown_xy_D_m)[0]);
        ty.push_back((*r.touchdown_xy_D_m)[1]);
      } else {
        all_xy = false;
      }
    }
    if (r.time_to_land_s) ttl.push_back(*r.time_to_land_s);
    if (r.yaw_error_rad) yaw.push_back(std::abs(*r.yaw_error_rad));
    if (r.v_vertical_contact_mps) vv.push_back(*r.v_vertical_contact_mps);
    if (r.v_horizontal_contact_mps) vh.push_back(*r.v_horizontal_contact_mps);
    tilt.push_back(r.max_tilt_rad);
    excursion.push_back(r.max_excursion_m);
    frames.push_back(static_cast<double>(r.frames_used));
  }
  json outcomes = json::object();
  for (Outcome o : kAllOutcomes) outcomes[OutcomeName(o)] = counts[o];
  s["outcomes"] = outcomes;
  s["trials_with_error"] = errors;

  const std::uint64_t ok = counts[Outcome::kLandedOnTarget];
  json success = json::object();
  success["count"] = ok;
  if (records.empty()) {
    success["rate"] = nullptr;
    success["wilson95"] = nullptr;
  } else {
    const Interval w = WilsonInterval(ok, records.size());
    success["rate"] = static_cast<double>(ok) / static_cast<double>(records.size());
    success["wilson95"] = json::array({w.lo, w.hi});
  }
  s["success"] = success;

  json tdj = Stats(td, {{"p50", 0.50}, {"p95", 0.95}, {"p99", 0.99}}, true);
  tdj["cep50"] = Num(Percentile(td, 0.5));
  if (all_xy && !tx.empty()) {
    // Summation in index order: the same records give the same bits.
    double mx = 0.0, my = 0.0;
    for (std::size_t i = 0; i < tx.size(); ++i) {
      mx += tx[i];
      my += ty[i];
    }
    mx /= static_cast<double>(tx.size());
    my /= static_cast<double>(tx.size());
    std::vector<double> about_mean;
    for (std::size_t i = 0; i < tx.size(); ++i)
      about_mean.push_back(std::hypot(tx[i] - mx, ty[i] - my));
    tdj["mean_point_G_m"] = json::array({mx, my});
    tdj["cep50_about_mean_m"] = Num(Percentile(about_mean, 0.5));
  }
  s["touchdown_error_m"] = tdj;
  s["time_to_land_s"] = Stats(ttl, {{"p50", 0.50}, {"p95", 0.95}}, false);
  s["yaw_error_abs_rad"] = Stats(yaw, {{"p50", 0.50}, {"p95", 0.95}}, false);
  s["v_vertical_contact_mps"] = Stats(vv, {{"p50", 0.50}, {"p95", 0.95}}, true);
  s["v_horizontal_contact_mps"] = Stats(vh, {{"p50", 0.50}, {"p95", 0.95}}, true);
  s["max_tilt_rad"] = Stats(tilt, {{"p50", 0.50}, {"p95", 0.95}}, true);
  s["max_excursion_m"] = Stats(excursion, {{"p50", 0.50}, {"p99", 0.99}}, true);
  s["frames_used"] = Stats(frames, {{"p50", 0.50}}, false);
  return s;
}

std::string HashFileContent(const std::vector<std::string>& paths) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  const auto feed = [&h](unsigned char c) {
    h ^= c;
    h *= 0x100000001b3ull;
  };
  for (const std::string& path : paths) {
    std::string text;
    if (!ReadWholeFile(path, &text)) throw SweepInputError(path + ": cannot read");
    // The length first, so that moving bytes from one file to the next changes the hash.
    std::uint64_t len = text.size();
    for (int b = 0; b < 8; ++b) feed(static_cast<unsigned char>((len >> (8 * b)) & 0xff));
    for (unsigned char c : text) feed(c);
  }
  char buf[40];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return buf;
}

int DefaultJobs() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof set, &set) == 0) {
    const int n = CPU_COUNT(&set);
    if (n > 0) return n;
  }
  const unsigned n = std::thread::hardware_concurrency();
  return n > 0 ? static_cast<int>(n) : 1;
}

SweepReport ExecuteSweep(const SweepConfig& config, const TrialFunction& trial) {
  const auto t0 = std::chrono::steady_clock::now();
  const SweepManifest& m = config.manifest;
  if (m.trials == 0) throw SweepInputError("--trials must be at least 1");
  if (m.shard.m < 1 || m.shard.k < 1 || m.shard.k > m.shard.m) {
    throw SweepInputError("shard " + m.shard.ToString() + " is not K/M with 1 <= K <= M");
  }
  if (config.jobs < 0) throw SweepInputError("--jobs must be >= 0 (0: number of cores)");
  const std::string& dir = config.out_dir;
  MakeOutDir(dir);
  DirLock lock(dir);

  // Resume: the records and the manifest must belong to this sweep.
  const std::optional<SweepManifest> old = LoadManifest(dir);
  const std::string trials_path = JoinPath(dir, kTrialsFile);
  LoadedRecords loaded;
  if (old) {
    loaded = LoadRecords(dir, *old, TornLine::kCut);
    CheckSameSweep(dir, *old, loaded.records.size(), m);
  } else {
    std::error_code ec;
    if (fs::exists(trials_path, ec) && fs::file_size(trials_path, ec) > 0) {
      throw SweepInputError("--out " + dir + ": " + kTrialsFile + " exists but " + kManifestFile +
                            " does not; not a sweep directory of ours");
    }
  }
  // Keep the recorded manifest when there are records (its scene path is what they were run
  // with); otherwise record this request's.
  SweepManifest manifest = m;
  if (old && !loaded.records.empty()) manifest.scene_path = old->scene_path;
  WriteFileAtomic(JoinPath(dir, kManifestFile), Dump(ToJson(manifest)));

  SweepReport report;
  report.resumed = loaded.records.size();
  report.torn_bytes = loaded.torn_bytes;
  std::vector<TrialResult> records = std::move(loaded.records);
  std::set<std::uint64_t> have;
  for (const TrialResult& r : records) have.insert(r.index);

  std::deque<std::uint64_t> todo;
  for (std::uint64_t i = m.shard.k - 1; i < m.trials; i += m.shard.m) {
    if (!have.count(i)) todo.push_back(i);
  }
  const std::uint64_t total = have.size() + todo.size();

  if (!todo.empty()) {
    const int trials_fd =
        ::open(trials_path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
    if (trials_fd < 0 && (errno == ENOSPC || errno == EIO || errno == EDQUOT)) {
      throw OutputError(trials_path, "cannot open", errno);
    }
    if (trials_fd < 0) throw SweepInputError(trials_path + ": cannot open: " + Errno());
    struct FdCloser {
      int fd;
      ~FdCloser() { ::close(fd); }
    } closer{trials_fd};

    const int jobs_wanted = config.jobs == 0 ? DefaultJobs() : config.jobs;
    const std::size_t jobs =
        std::min<std::size_t>(static_cast<std::size_t>(jobs_wanted), todo.size());
    WorkerPool pool(m.base_seed, trial, {trials_fd, lock.fd()});
    std::map<std::uint64_t, int> deaths;  // worker deaths per trial index
    ProgressBar bar(config.progress, have.size(), total);
    bar.Update(0, true);

    const auto record = [&](TrialResult r) {
      try {
        AppendRecord(trials_fd, ToJson(r).dump() + "\n", trials_path, config.fsync_each_trial);
      } catch (const OutputError& e) {
        // Stop: the records written so far stay whole; this trial and those still running
        // are not recorded and run again when the same command is repeated.
        throw OutputError(trials_path,
                          "cannot record trial " + std::to_string(r.index) + " (" +
                              std::to_string(records.size()) +
                              " trials recorded and kept; rerun the same command to resume)",
                          e.error_number());
      }
      records.push_back(std::move(r));
      ++report.ran;
      bar.Update(report.ran);
    };
    const auto assign = [&](Worker& w) -> bool {
      while (!todo.empty()) {
        const std::uint64_t i = todo.front();
        todo.pop_front();
        if (SendFull(w.fd, &i, sizeof i)) {
          w.busy = true;
          w.index = i;
          return true;
        }
        todo.push_front(i);  // the worker is gone; its EOF will be seen by poll
        return false;
      }
      return false;
    };

    for (std::size_t j = 0; j < jobs; ++j) assign(pool.Spawn());

    while (!pool.workers().empty()) {
      std::vector<pollfd> pfds;
      for (const Worker& w : pool.workers()) pfds.push_back({w.fd, POLLIN, 0});
      const int n = ::poll(pfds.data(), pfds.size(), -1);
      if (n < 0) {
        if (errno == EINTR) continue;
        throw std::runtime_error("poll: " + Errno());
      }
      // Walk backwards: Retire/Bury erase from the vector.
      for (std::size_t k = pfds.size(); k-- > 0;) {
        if (pfds[k].revents == 0) continue;
        Worker& w = pool.workers()[k];
        char buf[65536];
        const ssize_t got = ::read(w.fd, buf, sizeof buf);
        if (got < 0 && errno == EINTR) continue;
        if (got > 0) {
          w.inbox.append(buf, static_cast<std::size_t>(got));
          constexpr std::size_t kHeader = 1 + sizeof(std::uint32_t);
          bool idle = false;
          while (w.inbox.size() >= kHeader) {
            std::uint32_t len = 0;
            std::memcpy(&len, w.inbox.data() + 1, sizeof len);
            if (len > kMaxMessage) throw std::runtime_error("worker sent an oversized message");
            if (w.inbox.size() < kHeader + len) break;
            const char kind = w.inbox[0];
            const std::string payload = w.inbox.substr(kHeader, len);
            w.inbox.erase(0, kHeader + len);
            if (!w.busy) throw std::runtime_error("worker sent a message it was not asked for");
            const std::uint64_t index = w.index;
            const std::uint64_t seed = TrialSeed(m.base_seed, index);
            w.busy = false;
            idle = true;
            if (kind == kMsgConfigError) {
              const json e = json::parse(payload);
              throw config::ConfigError(e.at("file").get<std::string>(), e.at("line").get<int>(),
                                        e.at("key").get<std::string>(),
                                        e.at("rule").get<std::string>());
            }
            if (kind == kMsgFatal) {
              throw FatalTrialError("trial " + std::to_string(index) + ": " + payload);
            }
            TrialResult r;
            try {
              r = TrialResultFromJson(json::parse(payload));
              if (r.index != index || r.seed != seed) throw std::invalid_argument("index/seed");
            } catch (const std::exception& e) {
              r = ErrorRecord(index, seed,
                              std::string("malformed result from worker: ") + e.what());
            }
            record(std::move(r));
          }
          if (idle && !assign(w)) {
            if (todo.empty()) pool.Retire(k);
          }
          continue;
        }
        // EOF or error: the worker died.
        const bool was_busy = w.busy;
        const std::uint64_t index = w.index;
        const std::string how = pool.Bury(k);
        ++report.worker_deaths;
        if (was_busy) {
          const int d = ++deaths[index];
          std::cerr << "quadland sweep: worker running trial " << index << " " << how
                    << (d < kMaxWorkerDeathsPerTrial ? "; retrying it once" : "") << "\n";
          if (d < kMaxWorkerDeathsPerTrial) {
            todo.push_front(index);
          } else {
            record(ErrorRecord(index, TrialSeed(m.base_seed, index),
                               "worker process died " + std::to_string(d) +
                                   " times running this trial; last " + how));
          }
        }
        if (!todo.empty() && pool.workers().size() < jobs) assign(pool.Spawn());
      }
    }
    bar.Update(report.ran, true);
    bar.Finish();
  }

  for (const TrialResult& r : records) report.errors += r.error.empty() ? 0 : 1;
  report.summary = Summarize(manifest, records);
  WriteFileAtomic(JoinPath(dir, kSummaryFile), Dump(report.summary));
  report.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

namespace {

json ShardStatus(const std::string& name, const std::string& dir, const SweepManifest& m,
                 bool started) {
  json j = json::object();
  j["dir"] = name;
  j["shard"] = m.shard.ToString();
  j["planned"] = TrialsInShard(m);
  std::uint64_t done = 0, success = 0, errors = 0;
  if (started) {
    for (const TrialResult& r : LoadRecords(dir, m, TornLine::kSkipQuietly).records) {
      ++done;
      if (!r.error.empty()) ++errors;
      if (r.outcome == Outcome::kLandedOnTarget) ++success;
    }
  }
  j["done"] = done;
  j["success"] = success;
  j["errors"] = errors;
  j["state"] = !started ? "not started" : done == TrialsInShard(m) ? "complete" : "incomplete";
  return j;
}

std::uint64_t NaturalKey(const std::string& name, std::string* stem) {
  std::size_t i = name.size();
  while (i > 0 && std::isdigit(static_cast<unsigned char>(name[i - 1]))) --i;
  *stem = name.substr(0, i);
  return i < name.size() && name.size() - i < 19 ? std::stoull(name.substr(i)) : 0;
}

}  // namespace

json SweepStatus(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw SweepInputError("--status " + dir + ": not a directory");
  json shards = json::array();
  json total = json::object();
  const std::string plan_path = JoinPath(dir, kPlanFile);
  std::string plan_text;
  if (ReadWholeFile(plan_path, &plan_text)) {
    SweepManifest base;
    try {
      const json plan = json::parse(plan_text);
      base.trials = plan.at("trials").get<std::uint64_t>();
      base.shard.m = plan.at("shards").get<std::uint64_t>();
      base.base_seed = plan.at("seed").get<std::uint64_t>();
      if (base.trials == 0 || base.shard.m == 0) throw std::invalid_argument("zero trials/shards");
    } catch (const std::exception& e) {
      throw SweepInputError(plan_path + ": not a sweep plan (" + e.what() + ")");
    }
    for (std::uint64_t k = 0; k < base.shard.m; ++k) {
      const std::string name = "shard-" + std::to_string(k);
      const std::string sub = JoinPath(dir, name.c_str());
      SweepManifest m = base;
      m.shard.k = k + 1;
      const std::optional<SweepManifest> found = LoadManifest(sub);
      if (found) {
        if (found->trials != base.trials || found->base_seed != base.base_seed ||
            !(found->shard == m.shard)) {
          throw SweepInputError(sub + ": its sweep.json (trials " + std::to_string(found->trials) +
                                ", seed " + std::to_string(found->base_seed) + ", shard " +
                                found->shard.ToString() + ") does not match " + plan_path);
        }
        m = *found;
      }
      shards.push_back(ShardStatus(name, sub, m, found.has_value()));
    }
    total["planned"] = base.trials;
    std::string summary_text;
    bool merged = false;
    if (ReadWholeFile(JoinPath(dir, kSummaryFile), &summary_text)) {
      try {
        const json summary = json::parse(summary_text);
        merged = summary.value("complete", false) && summary.value("shard", "") == "1/1";
      } catch (const std::exception&) {
      }
    }
    total["merged"] = merged;
  } else {
    std::vector<std::pair<std::string, std::string>> found;  // name, path
    if (LoadManifest(dir)) {
      found.emplace_back(fs::path(dir).filename().string(), dir);
    } else {
      for (const auto& e : fs::directory_iterator(dir, ec)) {
        if (e.is_directory() && fs::exists(e.path() / kManifestFile)) {
          found.emplace_back(e.path().filename().string(), e.path().string());
        }
      }
      std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
        std::string sa, sb;
        const std::uint64_t ka = NaturalKey(a.first, &sa), kb = NaturalKey(b.first, &sb);
        return sa != sb ? sa < sb : ka != kb ? ka < kb : a.first < b.first;
      });
    }
    if (found.empty()) {
      throw SweepInputError("--status " + dir + ": no sweep here (no " + kManifestFile + " in " +
                            dir + " or its subdirectories, no " + kPlanFile + ")");
    }
    std::uint64_t planned = 0;
    for (const auto& [name, path] : found) {
      const SweepManifest m = *LoadManifest(path);
      shards.push_back(ShardStatus(name, path, m, true));
      planned += TrialsInShard(m);
    }
    total["planned"] = planned;
  }
  std::uint64_t done = 0, success = 0, errors = 0, complete = 0;
  for (const json& sh : shards) {
    done += sh["done"].get<std::uint64_t>();
    success += sh["success"].get<std::uint64_t>();
    errors += sh["errors"].get<std::uint64_t>();
    complete += sh["state"] == "complete" ? 1 : 0;
  }
  total["done"] = done;
  total["success"] = success;
  total["errors"] = errors;
  total["shards"] = shards.size();
  total["shards_complete"] = complete;
  return json{{"dir", dir}, {"shards", shards}, {"total", total}};
}

std::uint64_t CheckSweepDir(const SweepManifest& m, const std::string& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return 0;
  if (!fs::is_directory(dir, ec)) throw SweepInputError("--out " + dir + ": not a directory");
  const std::optional<SweepManifest> old = LoadManifest(dir);
  if (!old) {
    const std::string trials_path = JoinPath(dir, kTrialsFile);
    if (fs::exists(trials_path, ec) && fs::file_size(trials_path, ec) > 0) {
      throw SweepInputError("--out " + dir + ": " + kTrialsFile + " exists but " + kManifestFile +
                            " does not; not a sweep directory of ours");
    }
    return 0;
  }
  const LoadedRecords loaded = LoadRecords(dir, *old, TornLine::kSkipQuietly);
  CheckSameSweep(dir, *old, loaded.records.size(), m);
  return loaded.records.size();
}

SweepReport MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir,
                        bool require_complete) {
  const auto t0 = std::chrono::steady_clock::now();
  if (dirs.empty()) throw SweepInputError("--merge: no input directories");
  std::optional<SweepManifest> first;
  std::map<std::uint64_t, std::pair<TrialResult, std::string>> all;  // index -> record, dir
  std::map<std::uint64_t, std::string> shard_dir;                    // K -> dir (complete mode)
  SweepReport report;
  for (const std::string& d : dirs) {
    const std::optional<SweepManifest> m = LoadManifest(d);
    if (!m) {
      throw SweepInputError("--merge " + d + ": not a sweep directory (no " + kManifestFile +
                            (require_complete ? "; the shard has not run" : "") + ")");
    }
    if (!first) {
      first = m;
    } else {
      const std::vector<std::string> diffs = ManifestDiffs(*first, *m, /*with_shard=*/false);
      if (!diffs.empty()) {
        std::string what = JoinDiffs(diffs);
        what.pop_back();  // the last ';'
        throw SweepInputError("--merge " + d + ": a different sweep from " + dirs.front() +
                              "; differs in:" + what);
      }
      if (require_complete && m->shard.m != first->shard.m) {
        throw SweepInputError("--merge " + d + ": shard " + m->shard.ToString() +
                              " is not one of the " + std::to_string(first->shard.m) +
                              " shards of " + dirs.front() + " (" + first->shard.ToString() + ")");
      }
    }
    if (require_complete) {
      const auto [it, fresh] = shard_dir.emplace(m->shard.k, d);
      if (!fresh) {
        throw SweepInputError("--merge: " + it->second + " and " + d + " are both shard " +
                              m->shard.ToString());
      }
    }
    LoadedRecords loaded = LoadRecords(d, *m, TornLine::kSkip);
    report.torn_bytes += loaded.torn_bytes;
    if (require_complete && loaded.records.size() != TrialsInShard(*m)) {
      std::set<std::uint64_t> have;
      for (const TrialResult& r : loaded.records) have.insert(r.index);
      std::uint64_t missing = m->shard.k - 1;
      while (have.count(missing)) missing += m->shard.m;
      throw SweepInputError("--merge " + d + ": shard " + m->shard.ToString() +
                            " is incomplete: " + std::to_string(loaded.records.size()) + " of " +
                            std::to_string(TrialsInShard(*m)) + " trials recorded (trial " +
                            std::to_string(missing) + " missing); rerun the shard to finish it");
    }
    for (TrialResult& r : loaded.records) {
      auto it = all.find(r.index);
      if (it != all.end()) {
        if (ToJson(it->second.first) != ToJson(r)) {
          throw SweepInputError("--merge: trial " + std::to_string(r.index) + " differs between " +
                                it->second.second + " and " + d);
        }
        continue;
      }
      all.emplace(r.index, std::make_pair(std::move(r), d));
    }
  }
  if (require_complete && shard_dir.size() != first->shard.m) {
    std::string missing;
    int listed = 0;
    for (std::uint64_t k = 1; k <= first->shard.m && listed < 10; ++k) {
      if (!shard_dir.count(k)) {
        missing +=
            (listed++ ? ", " : "") + std::to_string(k) + "/" + std::to_string(first->shard.m);
      }
    }
    throw SweepInputError("--merge: " + std::to_string(first->shard.m - shard_dir.size()) +
                          " of the " + std::to_string(first->shard.m) +
                          " shards are not among the inputs (" + missing +
                          (first->shard.m - shard_dir.size() > 10 ? ", ..." : "") + ")");
  }

  MakeOutDir(out_dir);
  std::error_code ec;
  const bool out_is_input = std::any_of(dirs.begin(), dirs.end(), [&](const std::string& d) {
    return fs::equivalent(d, out_dir, ec);
  });
  if (!out_is_input && fs::exists(JoinPath(out_dir, kTrialsFile), ec)) {
    throw SweepInputError("--out " + out_dir + " already holds " + kTrialsFile +
                          "; merge into a new directory");
  }
  DirLock lock(out_dir);
  SweepManifest manifest = *first;
  manifest.shard = Shard{};
  std::vector<TrialResult> records;
  std::string lines;
  records.reserve(all.size());
  for (auto& [index, rec] : all) {
    lines += ToJson(rec.first).dump() + "\n";
    records.push_back(std::move(rec.first));
  }
  all.clear();
  // Records first, manifest second: a kill in between leaves records whose manifest check
  // fails loudly rather than records that look like another sweep's.
  WriteFileAtomic(JoinPath(out_dir, kTrialsFile), lines);
  WriteFileAtomic(JoinPath(out_dir, kManifestFile), Dump(ToJson(manifest)));
  report.resumed = records.size();
  for (const TrialResult& r : records) report.errors += r.error.empty() ? 0 : 1;
  report.summary = Summarize(manifest, records);
  WriteFileAtomic(JoinPath(out_dir, kSummaryFile), Dump(report.summary));
  report.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace quadland::sim
