#!/usr/bin/python3
"""CI regression on landing error (issue 5, item 7): a fixed-seed sweep compared with the
committed baseline tests/regression/baseline.json.

  regression.py check      --quadland BIN [--out DIR] [--jobs J]
      Runs `BIN sweep tests/regression/scene.yaml --trials N --seed S --jobs J --out DIR`
      (N, S from baseline.json; DIR is emptied first, so nothing is resumed from an older run)
      and compares DIR/summary.json with the baseline. Exit 0: no regression; 1: regression
      (or the sweep failed, or the baseline does not describe this scene); 2: bad input.
  regression.py rebaseline --quadland BIN [--out DIR] [--jobs J] [--trials N] [--seed S]
      Runs the same sweep and rewrites baseline.json from its summary (keeping the stated
      tolerances). scripts/rebaseline is the documented front end.

The test fails when (tolerances stated in baseline.json, "tolerance"):
  success rate  < baseline rate - success_rate_drop        (landed_on_target / trials)
  p95 error     > baseline p95 + max(p95_rise_abs_m, p95_rise_rel * baseline p95)
  any trial recorded an error (exception, dead worker), or the summary is incomplete.
The sweep is deterministic (same scene, seed, binary => identical records whatever --jobs), so
the tolerances are not for run-to-run noise: they let a change of the controller or estimator
that reshuffles individual trials pass as long as the figures the project gates on do not get
worse. A scene or asset change (scene_hash) or a different trial count/seed is reported as a
stale baseline (exit 1): rebaseline deliberately.
Standard library only (no matplotlib): CI needs nothing beyond the build.
"""
import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCENE = os.path.join(HERE, "scene.yaml")
BASELINE = os.path.join(HERE, "baseline.json")
ARGS_BASELINE = None  # --baseline FILE (tests of this script)

# Defaults for a first baseline; once baseline.json exists its own values are kept.
DEFAULT_TRIALS = 40
DEFAULT_SEED = 20261213
DEFAULT_TOLERANCE = {
    "success_rate_drop": 0.03,  # one trial in 40 (llvmpipe rounding on another CPU)
    "p95_rise_abs_m": 0.003,
    "p95_rise_rel": 0.15,
}


def die(msg, code):
    print("regression: " + msg, file=sys.stderr)
    sys.exit(code)


def load_baseline(required):
    global BASELINE
    if ARGS_BASELINE:
        BASELINE = ARGS_BASELINE
    if not os.path.exists(BASELINE):
        if required:
            die("%s missing: run scripts/rebaseline" % BASELINE, 2)
        return None
    try:
        with open(BASELINE) as f:
            b = json.load(f)
        for k in ("trials", "seed", "scene_hash", "success_rate", "touchdown_error_p95_m",
                  "tolerance"):
            if k not in b:
                raise ValueError("key %r missing" % k)
        for k in DEFAULT_TOLERANCE:
            if not isinstance(b["tolerance"].get(k), (int, float)):
                raise ValueError("tolerance.%s missing or not a number" % k)
        return b
    except (OSError, ValueError) as e:
        die("%s: %s" % (BASELINE, e), 2)


def run_sweep(quadland, out, trials, seed, jobs):
    if os.path.exists(out):
        shutil.rmtree(out)
    os.makedirs(out)
    cmd = [quadland, "sweep", SCENE, "--trials", str(trials), "--seed", str(seed), "--jobs",
           str(jobs), "--out", out]
    env = dict(os.environ)
    env.setdefault("LP_NUM_THREADS", "1")
    print("regression: " + " ".join(cmd), flush=True)
    t0 = time.monotonic()
    rc = subprocess.call(cmd, env=env)
    wall = time.monotonic() - t0
    print("regression: sweep took %.1f s wall (%d trials, %d jobs)" % (wall, trials, jobs),
          flush=True)
    if rc == 2:
        die("the sweep rejected its input (exit 2)", 2)
    try:
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
    except (OSError, ValueError) as e:
        die("no summary from the sweep (exit %d): %s" % (rc, e), 1)
    return rc, summary, wall


def figures(summary):
    ok = summary.get("success") or {}
    te = summary.get("touchdown_error_m") or {}
    return ok.get("rate"), te.get("p95")


def mm(v):
    return "n/a" if v is None else "%.2f mm" % (1000 * v)


def pct(v):
    return "n/a" if v is None else "%.1f %%" % (100 * v)


def check(args):
    b = load_baseline(required=True)
    out = args.out or os.path.join(ROOT, "build", "regression")
    rc, s, wall = run_sweep(args.quadland, out, b["trials"], b["seed"], args.jobs)
    failures = []
    if s.get("scene_hash") != b["scene_hash"]:
        failures.append("stale baseline: the scene or its assets changed (hash %s, baseline %s);"
                        " if intended, run scripts/rebaseline" % (s.get("scene_hash"),
                                                                  b["scene_hash"]))
    if s.get("trials") != b["trials"] or not s.get("complete"):
        failures.append("the sweep recorded %s of %d trials" % (s.get("trials"), b["trials"]))
    if rc != 0 or s.get("trials_with_error", 0):
        failures.append("%s trial(s) failed to run (sweep exit %d; see %s/trials.jsonl)"
                        % (s.get("trials_with_error"), rc, out))
    rate, p95 = figures(s)
    tol = b["tolerance"]
    rate_min = b["success_rate"] - tol["success_rate_drop"]
    p95_max = b["touchdown_error_p95_m"] + max(tol["p95_rise_abs_m"],
                                               tol["p95_rise_rel"] * b["touchdown_error_p95_m"])
    if rate is None or rate < rate_min - 1e-12:
        failures.append("success rate %s < %s (baseline %s - %s)"
                        % (pct(rate), pct(rate_min), pct(b["success_rate"]),
                           pct(tol["success_rate_drop"])))
    if p95 is None or p95 > p95_max + 1e-12:
        failures.append("touchdown error p95 %s > %s (baseline %s + tolerance)"
                        % (mm(p95), mm(p95_max), mm(b["touchdown_error_p95_m"])))
    print("regression: success %s (baseline %s, min %s); touchdown error p95 %s (baseline %s, "
          "max %s); outcomes %s" % (pct(rate), pct(b["success_rate"]), pct(rate_min), mm(p95),
                                    mm(b["touchdown_error_p95_m"]), mm(p95_max),
                                    json.dumps(s.get("outcomes"))))
    if failures:
        for f in failures:
            print("regression: FAIL: " + f, file=sys.stderr)
        print("regression: an intended change of these figures is re-baselined with "
              "scripts/rebaseline (commit tests/regression/baseline.json)", file=sys.stderr)
        sys.exit(1)
    print("regression: OK")


def rebaseline(args):
    old = load_baseline(required=False)
    trials = args.trials or (old["trials"] if old else DEFAULT_TRIALS)
    seed = args.seed if args.seed is not None else (old["seed"] if old else DEFAULT_SEED)
    if trials < 30:
        die("--trials must be >= 30 (issue 5: the CI sweep has at least 30 trials)", 2)
    out = args.out or os.path.join(ROOT, "build", "regression-rebaseline")
    rc, s, wall = run_sweep(args.quadland, out, trials, seed, args.jobs)
    if rc != 0 or s.get("trials_with_error", 0) or not s.get("complete"):
        die("the sweep did not complete cleanly (exit %d, %s trial(s) with error); baseline not "
            "written" % (rc, s.get("trials_with_error")), 1)
    rate, p95 = figures(s)
    if rate is None or p95 is None:
        die("the sweep has no success rate or p95 (no trial touched down?); baseline not "
            "written", 1)
    tol = dict(DEFAULT_TOLERANCE)
    if old:
        tol.update(old["tolerance"])
    b = {
        "about": "CI regression baseline (issue 5, item 7). Written by scripts/rebaseline; "
                 "checked by the ctest test regression_landing (tests/regression/regression.py). "
                 "The check fails when success_rate < baseline - tolerance.success_rate_drop, or "
                 "touchdown_error_p95_m > baseline + max(tolerance.p95_rise_abs_m, "
                 "tolerance.p95_rise_rel * baseline), or any trial failed to run.",
        "scene": os.path.relpath(SCENE, ROOT),
        "scene_hash": s["scene_hash"],
        "trials": trials,
        "seed": seed,
        "success_rate": rate,
        "touchdown_error_p95_m": p95,
        "tolerance": tol,
        "recorded": {
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
            "git_head": git_head(),
            "sweep_wall_s": round(wall, 1),
            "jobs": args.jobs,
            "outcomes": s.get("outcomes"),
            "success_wilson95": (s.get("success") or {}).get("wilson95"),
            "touchdown_error_m": s.get("touchdown_error_m"),
            "time_to_land_s": s.get("time_to_land_s"),
            "max_tilt_rad": s.get("max_tilt_rad"),
        },
    }
    tmp = BASELINE + ".tmp"
    with open(tmp, "w") as f:
        json.dump(b, f, indent=2, sort_keys=False)
        f.write("\n")
    os.replace(tmp, BASELINE)
    print("regression: wrote %s: success %s, touchdown error p95 %s over %d trials (seed %d)"
          % (os.path.relpath(BASELINE, ROOT), pct(rate), mm(p95), trials, seed))


def git_head():
    try:
        head = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return head + ("+uncommitted" if dirty else "") if head else None
    except (OSError, subprocess.SubprocessError):
        return None


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mode", choices=["check", "rebaseline"])
    p.add_argument("--quadland", required=True, help="the quadland binary")
    p.add_argument("--out", help="sweep directory (emptied first)")
    p.add_argument("--jobs", type=int, default=2, help="sweep workers (default 2, CI's cores)")
    p.add_argument("--trials", type=int, help="rebaseline: trial count (>= 30)")
    p.add_argument("--seed", type=int, help="rebaseline: base seed")
    p.add_argument("--baseline", help="baseline file (default tests/regression/baseline.json)")
    args = p.parse_args()
    global ARGS_BASELINE
    ARGS_BASELINE = args.baseline
    if not (os.path.isfile(args.quadland) and os.access(args.quadland, os.X_OK)):
        die("--quadland %s: not an executable file" % args.quadland, 2)
    if args.jobs < 1:
        die("--jobs must be >= 1", 2)
    check(args) if args.mode == "check" else rebaseline(args)


if __name__ == "__main__":
    main()
