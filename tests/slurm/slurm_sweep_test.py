#!/usr/bin/env python3
"""scripts/slurm-sweep on the private cluster of tests/slurm/cluster, with real trials.

  slurm_sweep_test.py match  --quadland BIN --cluster DIR --work DIR
      a 4-shard sweep through `slurm-sweep --wait`: the merged summary and records equal
      `quadland sweep --jobs 2` with the same seed.
  slurm_sweep_test.py cancel --quadland BIN --cluster DIR --work DIR
      one array task cancelled mid-run (after its first trial), a preemption (requeue) of
      another mid-run, then the same command again: finished trials are not rerun, every trial is
      recorded exactly once, the same summary as the local run.
  slurm_sweep_test.py bad-input --quadland BIN --work DIR
      bad arguments exit 2 with a clear message (no cluster needed).
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENE = os.path.join(ROOT, "tests", "regression", "scene.yaml")
SLURM_SWEEP = os.path.join(ROOT, "scripts", "slurm-sweep")
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        failures.append(what)
    return cond


def run(cmd, env=None, timeout=600):
    t0 = time.monotonic()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr, time.monotonic() - t0


def cluster_env(cluster):
    env = dict(os.environ)
    with open(os.path.join(cluster, "env")) as f:
        for line in f:
            m = re.match(r"export (\w+)=(.*)", line.strip())
            if m:
                env[m.group(1)] = m.group(2)
    env["QL_SLURM_POLL_S"] = "0.5"
    env.setdefault("LP_NUM_THREADS", "1")
    return env


def records(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.endswith("\n")]


def local_sweep(q, work, trials, seed):
    out = os.path.join(work, "local")
    shutil.rmtree(out, ignore_errors=True)
    rc, _, err, wall = run([q, "sweep", SCENE, "--trials", str(trials), "--seed", str(seed),
                            "--jobs", "2", "--out", out])
    if not check(rc == 0, f"local sweep --jobs 2 ({wall:.1f} s)"):
        print(err)
        sys.exit(1)
    return out


def same_as_local(out, local, trials):
    with open(os.path.join(out, "summary.json")) as f:
        merged = json.load(f)
    with open(os.path.join(local, "summary.json")) as f:
        ref = json.load(f)
    check(merged == ref, "merged summary.json equals the local --jobs 2 summary")
    if merged != ref:
        for k in sorted(set(merged) | set(ref)):
            if merged.get(k) != ref.get(k):
                print(f"  {k}: slurm {merged.get(k)!r} local {ref.get(k)!r}")
    got = records(os.path.join(out, "trials.jsonl"))
    idx = [r["index"] for r in got]
    check(sorted(idx) == list(range(trials)), f"merged trials.jsonl holds trials 0..{trials - 1} "
          "exactly once each")
    want = {r["index"]: r for r in records(os.path.join(local, "trials.jsonl"))}
    check(all(r == want.get(r["index"]) for r in got), "every merged record equals the local one")


def squeue_ids(env, job):
    rc, out, _, _ = run(["squeue", "-h", "-j", job, "-o", "%i %T"], env=env)
    return [line.split() for line in out.splitlines() if line.strip()] if rc == 0 else []


def job_field(env, job, field):
    _, out, _, _ = run(["scontrol", "-o", "show", "job", job], env=env)
    m = re.search(field + r"=(\S+)", out)
    return m.group(1) if m else ""


def wait_until(cond, timeout, what):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():
            return True
        time.sleep(0.1)
    check(False, f"{what} within {timeout} s")
    return False


def line_count(path):
    try:
        with open(path) as f:
            return sum(1 for line in f if line.endswith("\n"))
    except FileNotFoundError:
        return 0


def test_match(a):
    env = cluster_env(a.cluster)
    trials, seed = 8, 20261213
    local = local_sweep(a.quadland, a.work, trials, seed)
    out = os.path.join(a.work, "slurm")
    shutil.rmtree(out, ignore_errors=True)
    rc, so, se, wall = run([SLURM_SWEEP, SCENE, "--trials", str(trials), "--shards", "4",
                            "--seed", str(seed), "--out", out, "--wait",
                            "--quadland", a.quadland], env=env)
    print(so + se)
    check(rc == 0, f"slurm-sweep --shards 4 --wait exits 0 ({wall:.1f} s)")
    check(re.search(r"array job \d+: shards 0-3 of 4", so) is not None, "one array of 4 tasks")
    for k in range(4):
        check(line_count(os.path.join(out, f"shard-{k}", "trials.jsonl")) == 2,
              f"shard-{k} recorded its 2 trials")
        with open(os.path.join(out, "logs", f"shard-{k}.log")) as f:
            check(re.search(r"job \d+", f.read()) is not None, f"shard-{k} ran as a Slurm job")
    same_as_local(out, local, trials)
    rc, so, _, _ = run([a.quadland, "sweep", "--status", out])
    check(rc == 0 and "8/8 trials done" in so and "4/4 shards complete, merged" in so,
          "quadland sweep --status reads the finished sweep")
    print(so)

    # More shards than the cluster's MaxArraySize (1001 by default).
    rc, _, se, _ = run([SLURM_SWEEP, SCENE, "--trials", "2000", "--shards", "1002", "--out",
                        os.path.join(a.work, "too_many"), "--quadland", a.quadland], env=env)
    check(rc == 2 and "more than this cluster's MaxArraySize (1001)" in se,
          "--shards 1002 -> exit 2: " + se.strip())

    # A task that fails at run time: shard-1's output path is a file.
    bad = os.path.join(a.work, "slurm_failing")
    shutil.rmtree(bad, ignore_errors=True)
    os.makedirs(bad)
    with open(os.path.join(bad, "shard-1"), "w") as f:
        f.write("not a directory\n")
    rc, so, se, wall = run([SLURM_SWEEP, SCENE, "--trials", str(trials), "--shards", "4",
                            "--seed", str(seed), "--out", bad, "--wait",
                            "--quadland", a.quadland], env=env)
    print(so + se)
    check(rc == 1 and "shard-1: FAILED (exit 2:0)" in se and "cannot create directory" in se and
          not os.path.exists(os.path.join(bad, "summary.json")),
          f"--wait exits 1 naming the failed shard-1 and its error, nothing merged ({wall:.1f} s)")


def test_cancel(a):
    env = cluster_env(a.cluster)
    trials, shards, seed = 16, 4, 7
    local = local_sweep(a.quadland, a.work, trials, seed)
    out = os.path.join(a.work, "slurm")
    shutil.rmtree(out, ignore_errors=True)
    cmd = [SLURM_SWEEP, SCENE, "--trials", str(trials), "--shards", str(shards), "--seed",
           str(seed), "--out", out, "--max-running", "2", "--quadland", a.quadland]
    rc, so, se, _ = run(cmd, env=env)
    print(so + se)
    if not check(rc == 0, "first submission accepted"):
        return
    with open(os.path.join(out, "jobs")) as f:
        array, merge = f.read().split()
    # The first task seen mid-run (a trial recorded, two or more left) is cancelled, the next
    # one requeued as a preemption would.
    per_shard = trials // shards
    cancelled = requeued = None

    def act():
        nonlocal cancelled, requeued
        for k in range(shards):
            n = line_count(os.path.join(out, f"shard-{k}", "trials.jsonl"))
            if k in (cancelled, requeued) or not 1 <= n <= per_shard - 2:
                continue
            state = job_field(env, f"{array}_{k}", "JobState")
            if state != "RUNNING":
                continue
            verb = "scancel" if cancelled is None else "requeue"
            if verb == "scancel":
                rc_ = run(["scancel", f"{array}_{k}"], env=env)[0]
                cancelled = k
            else:
                rc_ = run(["scontrol", "requeue", f"{array}_{k}"], env=env)[0]
                requeued = k
            n_after = line_count(os.path.join(out, f"shard-{k}", "trials.jsonl"))
            check(rc_ == 0 and n_after < per_shard,
                  f"{verb} task {k} mid-run ({n} of {per_shard} trials recorded)")
        return requeued is not None

    if not wait_until(act, 120, "two tasks caught mid-run"):
        return
    wait_until(lambda: not squeue_ids(env, array), 300, "the rest of the array ends")
    check(job_field(env, f"{array}_{cancelled}", "JobState") == "CANCELLED",
          f"task {cancelled} is CANCELLED")
    check(job_field(env, f"{array}_{requeued}", "Restarts") == "1",
          f"task {requeued} was requeued once")
    wait_until(lambda: not squeue_ids(env, merge), 30, "the merge job leaves the queue")
    check(job_field(env, merge, "JobState") == "CANCELLED",
          "the merge job was cancelled (its dependency failed)")
    check(not os.path.exists(os.path.join(out, "summary.json")), "nothing merged yet")
    before = {}
    for k in range(shards):
        p = os.path.join(out, f"shard-{k}", "trials.jsonl")
        before[k] = records(p) if os.path.exists(p) else []
    c = cancelled
    check(len(before[c]) < per_shard, f"shard-{c} is incomplete ({len(before[c])} trials)")

    rc, so, se, wall = run(cmd + ["--wait"], env=env)
    print(so + se)
    check(rc == 0, f"the resubmitted command --wait exits 0 ({wall:.1f} s)")
    check(re.search(rf"array job \d+: shards {c} of 4", so) is not None,
          f"the resubmission runs only the incomplete shard-{c}")
    for k in range(shards):
        now = records(os.path.join(out, f"shard-{k}", "trials.jsonl"))
        check(now[:len(before[k])] == before[k] and len(now) == per_shard,
              f"shard-{k}: its {len(before[k])} finished trials kept, not rerun, "
              f"{len(now)} in all")
    with open(os.path.join(out, "logs", f"shard-{c}.log")) as f:
        log_c = f.read()
    left = per_shard - len(before[c])
    check(f"{left} trials run now, {len(before[c])} already recorded" in log_c,
          f"shard-{c}'s rerun ran only its {left} missing trials")
    r = requeued
    with open(os.path.join(out, "logs", f"shard-{r}.log")) as f:
        runs = f.read().split(f"== shard-{r}")[1:]
    resumed = re.search(r"(\d+) trials run now, (\d+) already recorded", runs[-1]) if runs else None
    check(len(runs) == 2 and resumed is not None and int(resumed.group(2)) >= 1 and
          int(resumed.group(1)) + int(resumed.group(2)) == per_shard,
          f"shard-{r} ran twice (requeued) and the second run resumed: " +
          (resumed.group(0) if resumed else "?"))
    same_as_local(out, local, trials)


def test_bad_input(a):
    env = dict(os.environ)
    base = [SLURM_SWEEP, SCENE, "--seed", "1", "--quadland", a.quadland]
    out = os.path.join(a.work, "bad")

    def expect(args, message, env=env):
        rc, so, se, _ = run(base + args, env=env)
        ok = rc == 2 and message in se
        check(ok, f"slurm-sweep {' '.join(args)} -> exit 2, '{message}'")
        print("     " + se.strip().replace("\n", "\n     "))

    # No Slurm client on PATH: every executable of the system but Slurm's.
    nobin = os.path.join(a.work, "bin-without-slurm")
    shutil.rmtree(nobin, ignore_errors=True)
    os.makedirs(nobin)
    for d in ("/usr/local/bin", "/usr/bin", "/bin"):
        for name in os.listdir(d):
            if name.startswith(("sbatch", "squeue", "scancel", "scontrol", "srun", "salloc")):
                continue
            dst = os.path.join(nobin, name)
            if not os.path.lexists(dst):
                os.symlink(os.path.join(d, name), dst)
    no_slurm = dict(env, PATH=nobin)
    expect(["--trials", "8", "--shards", "0", "--out", out], "--shards 0: must be an integer >= 1")
    expect(["--trials", "8", "--shards", "9", "--out", out], "--shards 9 is more than --trials 8")
    expect(["--trials", "0", "--shards", "1", "--out", out], "--trials 0")
    expect(["--trials", "8", "--shards", "2", "--max-running", "0", "--out", out],
           "--max-running 0")
    expect(["--trials", "8", "--shards", "2", "--out", out], "sbatch not found on PATH", no_slurm)
    expect(["--trials", "8", "--shards", "2", "--out", out], "apt-get install slurm-client",
           no_slurm)
    # A rerun that asks for another sweep in the same directory.
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    with open(os.path.join(out, "plan.json"), "w") as f:
        f.write(json.dumps({"scene": SCENE, "trials": 8, "shards": 2, "seed": 1}) + "\n")
    expect(["--trials", "8", "--shards", "4", "--out", out], "holds another sweep")
    # A shard directory of another sweep (seed 2) is refused before anything is submitted.
    rc = run([a.quadland, "sweep", SCENE, "--trials", "8", "--seed", "2", "--shard", "2/2",
              "--jobs", "1", "--out", os.path.join(out, "shard-1")])[0]
    check(rc == 0, "a foreign shard-1 prepared")
    expect(["--trials", "8", "--shards", "2", "--out", out],
           "shard-1: its sweep.json (trials 8, seed 2, shard 2/2) does not match")

    # The merge refuses mismatched or incomplete shards, naming the shard.
    q = a.quadland
    d = os.path.join(a.work, "shards")
    shutil.rmtree(d, ignore_errors=True)

    def sweep(shard, seed, trials, name):
        rc, _, se, _ = run([q, "sweep", SCENE, "--trials", str(trials), "--seed", str(seed),
                            "--shard", shard, "--jobs", "1", "--out", os.path.join(d, name)])
        check(rc == 0, f"sweep shard {shard} seed {seed} N {trials}")

    sweep("1/2", 1, 2, "s1")
    sweep("2/2", 2, 2, "s2_seed2")
    sweep("2/4", 1, 2, "s2_of4")
    sweep("2/2", 1, 2, "s2")

    def merge(inputs, message):
        rc, _, se, _ = run([q, "sweep", "--merge"] + [os.path.join(d, x) for x in inputs] +
                           ["--require-complete", "--out", os.path.join(d, "m")])
        check(rc == 2 and message in se, f"merge {' '.join(inputs)} -> exit 2, '{message}'")
        print("     " + se.strip())

    merge(["s1", "s2_seed2"], "s2_seed2: a different sweep")
    merge(["s1", "s2_of4"], "s2_of4: shard 2/4 is not one of the 2 shards")
    merge(["s1"], "1 of the 2 shards are not among the inputs (2/2)")
    merge(["s1", "s1"], "are both shard 1/2")
    # Incomplete: drop shard 2/2's only record.
    os.makedirs(os.path.join(d, "s2_empty"))
    shutil.copy(os.path.join(d, "s2", "sweep.json"), os.path.join(d, "s2_empty", "sweep.json"))
    merge(["s1", "s2_empty"], "s2_empty: shard 2/2 is incomplete: 0 of 1 trials recorded")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=["match", "cancel", "bad-input"])
    p.add_argument("--quadland", required=True)
    p.add_argument("--cluster")
    p.add_argument("--work", required=True)
    a = p.parse_args()
    a.quadland = os.path.abspath(a.quadland)
    a.work = os.path.abspath(a.work)
    os.makedirs(a.work, exist_ok=True)
    t0 = time.monotonic()
    {"match": test_match, "cancel": test_cancel, "bad-input": test_bad_input}[a.mode](a)
    print(f"{a.mode}: {time.monotonic() - t0:.1f} s, {len(failures)} failure(s)")
    for f in failures:
        print("  failed: " + f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
