#!/usr/bin/env python3
"""Simulated seconds per wall second of whole ibrod runs, before and after in turn.

    python3 assets/bench/loop-rate.py [--exe EXE] [--baseline EXE] [--scene loop]
        [--until T] [--threads 1,2] [--pairs 7] [--warmup 1] [--json FILE]
        [--set KEY=VALUE ...] [--baseline-set KEY=VALUE ...]

Each sample is one whole process, `EXE run SCENE --quiet --threads N --out
DIR/run.rrd --summary-json DIR/run.json` (with `--until T` if given; without
it the scene runs to its own end time), so the figure includes start-up, the
recording and the summary. The wall time is taken around the process, the
CPU time from its rusage, and the simulated time from the summary's `time`.
With `--baseline EXE` the two binaries run in turn (baseline first in each
pair, after `--warmup` unrecorded pairs), so both see the same machine state;
printed per thread count: minimum and median wall seconds, simulated s per
wall s at the median and at the best run, and the median over pairs of the
paired wall ratio exe / baseline. `--set` passes `--set KEY=VALUE` to EXE's
runs and `--baseline-set` to the baseline's, so one binary can be run in
turn with two settings (`--baseline` the same EXE, e.g. two schemes).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent


def run_once(exe, scene, until, threads, workdir, sets=()):
    out = Path(workdir) / "run.rrd"
    summary = Path(workdir) / "run.json"
    cmd = [exe, "run", scene, "--quiet", "--threads", str(threads),
           "--out", str(out), "--summary-json", str(summary)]
    for kv in sets:
        cmd += ["--set", kv]
    if until is not None:
        cmd += ["--until", str(until)]
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        sys.exit(f"loop-rate: {' '.join(cmd)} exited with {code}")
    sim = json.loads(summary.read_text())["time"]
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime, "sim": sim}


def describe(samples):
    walls = [s["wall"] for s in samples]
    sim = samples[0]["sim"]
    best, median = min(walls), statistics.median(walls)
    return {
        "wall_min": best,
        "wall_median": median,
        "cpu_median": statistics.median(s["cpu"] for s in samples),
        "sim_seconds": sim,
        "rate_median": sim / median,
        "rate_best": sim / best,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--exe", default=str(ROOT / "target" / "release" / "ibrod"))
    ap.add_argument("--baseline", help="a second ibrod binary, run in turn")
    ap.add_argument("--scene", default="loop")
    ap.add_argument("--until", type=float, help="simulated end time (default: the scene's)")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--pairs", type=int, default=7)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--json", help="write every sample and the summary here")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scene key for EXE's runs (repeatable)")
    ap.add_argument("--baseline-set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scene key for the baseline's runs (repeatable)")
    args = ap.parse_args()
    if args.pairs < 1 or args.warmup < 0:
        sys.exit("loop-rate: --pairs must be at least 1 and --warmup not negative")
    threads = [int(t) for t in args.threads.split(",")]
    binaries = [("after", args.exe, args.set)]
    if args.baseline:
        binaries.insert(0, ("before", args.baseline, args.baseline_set))
    report = {"command": sys.argv, "threads": {}}
    with tempfile.TemporaryDirectory(prefix="ibrod-loop-rate-") as workdir:
        for t in threads:
            samples = {name: [] for name, _, _ in binaries}
            for p in range(args.warmup + args.pairs):
                for name, exe, sets in binaries:
                    s = run_once(exe, args.scene, args.until, t, workdir, sets)
                    if p >= args.warmup:
                        samples[name].append(s)
            row = {name: describe(s) for name, s in samples.items()}
            row["samples"] = samples
            what = f"{args.scene}" + (f" --until {args.until:g}" if args.until else "")
            print(f"{what}, {t} thread(s), {args.pairs} runs each after {args.warmup} warm-up:")
            for name, _, sets in binaries:
                d = row[name]
                if sets:
                    print(f"  {name:6}  --set {' --set '.join(sets)}")
                print(f"  {name:6}  wall min {d['wall_min']:.3f} s, median {d['wall_median']:.3f} s,"
                      f" CPU median {d['cpu_median']:.3f} s: {d['rate_median']:.2f} simulated s"
                      f" per wall s (best {d['rate_best']:.2f}) over {d['sim_seconds']:g} s")
            if args.baseline:
                ratios = [a["wall"] / b["wall"]
                          for a, b in zip(samples["after"], samples["before"])]
                row["paired_wall_ratio_median"] = statistics.median(ratios)
                print(f"  after / before wall, median of pairs: {statistics.median(ratios):.3f}"
                      f" (range {min(ratios):.3f}-{max(ratios):.3f})")
            report["threads"][str(t)] = row
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
