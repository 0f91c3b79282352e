// Monte Carlo sweep engine (issue 5, build item 4; SPEC §7 `quadland sweep`).
//
// Runs trials 0..N−1 of a trial function in forked worker processes and records each one as it
// ends, so that a sweep can be killed at any instant and resumed, split over machines, and gives
// the same numbers whatever the number of workers or shards.
//
// Contract
//  - Seeds: trial i runs with seed TrialSeed(base_seed, i) (common/rng.h), a function of the base
//    seed and the index only. The trial function must be a pure function of (index, seed): no
//    clock, no state carried from one trial to the next in the same worker.
//  - Shards: shard K/M (K is 1-based, 1 ≤ K ≤ M) runs exactly the indices i with i % M == K−1.
//    Shards 1/M..M/M partition 0..N−1; 1/1 is the whole sweep.
//  - Workers: `jobs` worker processes made with fork() (not threads: a trial that crashes takes
//    only its worker down, and per-process state such as an OSMesa/GL context stays private to
//    its worker). Each worker runs one trial at a time, as the parent hands out indices in
//    ascending order, and sends the result back over a socket. Workers are forked before any
//    trial runs; the caller must not hold threads or GL contexts at that point. Workers die with
//    the parent (PR_SET_PDEATHSIG), so `kill -9` of the sweep leaves no orphans behind.
//  - Recording: only the parent writes. DIR/trials.jsonl gets one JSON line per trial
//    (sim/trial_result.h), appended with a single write() as soon as the trial ends (so it is in
//    the kernel when the next trial starts; `fsync_each_trial` also forces it to disk). Lines are
//    in completion order; every figure derived from them sorts by index first.
//    A write that fails (ENOSPC, EIO, a file size limit) stops the sweep with OutputError
//    (common/output_file.h; the CLI exits 1): the half-written line is cut off again, so every
//    line in the file is a whole record; the trial whose record failed and those still running
//    are not recorded and run when the same command is repeated.
//  - Failures of a trial:
//      * the trial function throws std::exception (other than the two kinds below): recorded at
//        once as outcome kCrash with `error` = "exception: <what>" (deterministic, so no retry);
//      * the trial returns a result with a non-finite number: recorded the same way;
//      * the worker process dies (signal, exit, abort): the trial is retried once in a fresh
//        worker; if that worker dies too, it is recorded as kCrash with `error` naming how the
//        worker died. Nothing is lost, nothing is recorded twice.
//      * config::ConfigError (the scene or its randomisation is invalid): bad input, not an
//        outcome. The sweep stops, the trial is not recorded and the error is rethrown (the CLI
//        exits 2).
//      * FatalTrialError: the trial cannot run at all (e.g. no GL context). The sweep stops, the
//        trial is not recorded, FatalTrialError is rethrown (the CLI exits 1).
//  - Resume: at start DIR/sweep.json (the manifest: scene path, scene content hash, base seed,
//    N, shard) is compared with the request; if DIR already holds records of a different scene
//    hash, seed, N or shard, the sweep refuses (SweepInputError). A manifest with no records yet
//    is simply replaced. Records already in trials.jsonl are checked (index in range and in the
//    shard, seed = TrialSeed(base, index), no index twice, strict JSON form) and skipped. A torn
//    last line (no final newline: the process died inside the write) is cut off the file; any
//    other malformed line is an error (SweepInputError), never silently dropped. One sweep at a
//    time per DIR (flock on DIR/.lock; released by the kernel when the process dies).
//  - Summary: DIR/summary.json is Summarize() of the manifest and all records (see below),
//    rewritten (atomically) at the end of every run, including a rerun with nothing left to do.
//  - Progress: a bar with counts, rate and ETA on stderr, only when stderr is a terminal.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/trial_result.h"

namespace quadland::sim {

// The trial run by the sweep: (index, seed) -> result. The engine sets result.index and
// result.seed itself.
using TrialFunction = std::function<TrialResult(std::uint64_t index, std::uint64_t seed)>;

// Bad input to a sweep or merge (bad shard text, unwritable or foreign output directory,
// malformed records): the CLI exits 2 with what().
class SweepInputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Thrown by a trial function when no trial can run (not an outcome of this trial): stops the
// sweep; the CLI exits 1.
class FatalTrialError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Shard K/M, K 1-based.
struct Shard {
  std::uint64_t k = 1;
  std::uint64_t m = 1;
  bool Contains(std::uint64_t index) const { return index % m == k - 1; }
  std::string ToString() const;  // "K/M"
  bool operator==(const Shard& o) const { return k == o.k && m == o.m; }
};
// Parses "K/M": two decimal integers, 1 ≤ K ≤ M ≤ 1e9, nothing else (no spaces or signs).
// Throws SweepInputError naming the text and the rule.
Shard ParseShard(const std::string& text);

// What identifies a sweep's records (DIR/sweep.json).
struct SweepManifest {
  std::string scene_path;  // as given by the user (informative; not compared)
  std::string scene_hash;  // HashFileContent of the scene and its assets
  std::uint64_t base_seed = 1;
  std::uint64_t trials = 0;  // N, the whole sweep (not the shard's share)
  Shard shard;
};
nlohmann::json ToJson(const SweepManifest& m);
SweepManifest SweepManifestFromJson(const nlohmann::json& j);  // throws std::invalid_argument

struct SweepConfig {
  SweepManifest manifest;
  int jobs = 0;  // worker processes; 0: DefaultJobs(). Never more than the trials left to run.
  std::string out_dir;            // created (with parents) if missing
  bool fsync_each_trial = false;  // fsync trials.jsonl after every line
  bool progress = true;           // draw the bar (still only if stderr is a terminal)
};

struct SweepReport {
  std::uint64_t resumed = 0;        // records found in trials.jsonl at start
  std::uint64_t ran = 0;            // trials run (and recorded) by this call
  std::uint64_t errors = 0;         // records (all, resumed or not) with a non-empty error
  std::uint64_t worker_deaths = 0;  // worker processes that died during this call
  std::uint64_t torn_bytes = 0;     // bytes of a torn last line cut off at start
  double wall_s = 0.0;              // wall time of this call [s]
  nlohmann::json summary;           // as written to DIR/summary.json
};

// Runs (or resumes) the sweep described by `config`; see the contract above.
SweepReport ExecuteSweep(const SweepConfig& config, const TrialFunction& trial);

// Merges the records of sweep directories (typically the shards 1/M..M/M of one sweep) into
// `out_dir`: trials.jsonl (sorted by index), sweep.json (shard 1/1, so the result is an ordinary
// sweep directory that ExecuteSweep can resume to fill in missing trials) and summary.json.
// All inputs must have the same scene hash, base seed and N (else SweepInputError naming the
// input and what differs). An index found in two inputs must have identical records. Inputs are
// only read (a torn last line in an input is ignored with a warning). out_dir must be one of the
// inputs or hold no trials.jsonl. The merged summary equals that of one unsharded run.
// With `require_complete` the inputs must also be exactly the shards 1/M..M/M of one M, each
// once and each complete; the error names the shard that is missing, repeated or incomplete.
SweepReport MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir,
                        bool require_complete = false);

// Checks, without writing or locking, that a sweep of `manifest` could run or resume in `dir`
// (as ExecuteSweep would: SweepInputError for a foreign directory or malformed records).
// Returns the number of trials already recorded there.
std::uint64_t CheckSweepDir(const SweepManifest& manifest, const std::string& dir);

// Progress of a sweep, read-only and without the lock, so it works while the shards run.
// `dir` is one sweep directory, or a directory of shard directories: with dir/plan.json
// ({"trials": N, "shards": M, "seed": S, ...}, written by scripts/slurm-sweep) the shards are
// dir/shard-0 .. dir/shard-(M-1), those not started yet included; otherwise every
// subdirectory holding a sweep.json. Returns
//   {"dir", "shards": [{"dir", "shard", "planned", "done", "success", "errors", "state"}],
//    "total": {"planned", "done", "success", "errors", "shards", "shards_complete"[, "merged"]}}
// with state "not started", "incomplete" or "complete"; success counts landed_on_target.
// Throws SweepInputError when there is no sweep or a record is malformed.
nlohmann::json SweepStatus(const std::string& dir);

// ---- Statistics (pure functions) ----

// Percentile p ∈ [0, 1] by linear interpolation between order statistics (Hyndman & Fan 1996,
// type 7; numpy's default): with x sorted ascending and h = (n−1)·p,
// Q(p) = x[⌊h⌋] + (h − ⌊h⌋)·(x[⌊h⌋+1] − x[⌊h⌋]). Empty input: nullopt.
std::optional<double> Percentile(std::vector<double> values, double p);

// Wilson score interval for a binomial proportion k/n (Wilson 1927; Brown, Cai & DasGupta 2001,
// Eq. 4): centre (p̂ + z²/2n)/(1 + z²/n), half width z/(1 + z²/n)·√(p̂(1−p̂)/n + z²/4n²).
// z = 1.959963984540054 gives 95 %. Precondition k ≤ n, n > 0.
struct Interval {
  double lo = 0.0;
  double hi = 0.0;
};
Interval WilsonInterval(std::uint64_t k, std::uint64_t n, double z = 1.959963984540054);

// summary.json from the manifest and the records (any order; sorted by index inside):
//  scene, scene_hash, base_seed, trials_planned (N), shard, trials (records present), complete
//  (every index of the shard present), outcomes {name: count} for all five outcomes,
//  trials_with_error;
//  success {count, rate, wilson95 [lo, hi]}: landed_on_target over all records (a trial with
//  an error counts as a failure);
//  touchdown_error_m {n, p50, p95, p99, max, cep50}: over the records that have a touchdown
//  error (they touched down and came to rest: landed on or off target, crashed at contact).
//  cep50 is the circular error probable about the reference point: the radius of the circle
//  around it that holds half the touchdown points, i.e. the median of the touchdown errors
//  (equal to p50 by definition). When every such record has touchdown_xy_D_m, also
//  mean_point_G_m [x, y] and cep50_about_mean_m (the same about the mean point of impact:
//  dispersion without bias);
//  time_to_land_s {n, p50, p95}: over records with a time to land;
//  yaw_error_abs_rad {n, p50, p95}, v_vertical_contact_mps and v_horizontal_contact_mps
//  {n, p50, p95, max}, max_tilt_rad {n, p50, p95, max} and frames_used {n, p50} over the records
//  without error.
//  Statistics of an empty set are null. Nothing here depends on jobs, shards, timing or the
//  order of the records, so equal record sets give byte-identical summaries.
nlohmann::json Summarize(const SweepManifest& manifest, std::vector<TrialResult> records);

// ---- Helpers ----

// "fnv1a64:<16 hex digits>" of the files' bytes, in order, each preceded by its length as 8
// little-endian bytes (FNV-1a, 64 bit: offset basis 0xcbf29ce484222325, prime 0x100000001b3;
// Fowler, Noll, Vo). A change detector for the scene file and the assets it names, not a
// cryptographic hash. Throws SweepInputError if a file cannot be read.
std::string HashFileContent(const std::vector<std::string>& paths);

// Worker count for jobs = 0: the CPUs this process may run on (sched_getaffinity), ≥ 1.
int DefaultJobs();

}  // namespace quadland::sim
