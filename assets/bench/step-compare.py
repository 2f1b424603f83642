#!/usr/bin/env python3
"""ibrod's step before and after a change, `ibrod bench` rounds in turn.

    python3 assets/bench/step-compare.py --baseline EXE [--exe EXE] [--rounds 4]
        [--out DIR] -- BENCH-ARGS...

Each round runs `EXE bench BENCH-ARGS --json` for the baseline, then for the
new binary (default target/release/ibrod), so both see the same machine
state; e.g. `-- --grid 64 --threads 1,2 --schemes euler,midpoint --steps 40`.
Printed per grid, scheme and thread count: the minimum step over the rounds
before and after, the median over rounds of the paired ratio after / before,
the minimum step / floor (each the median of one run's step-floor pairs),
the FFT floor and the simulated seconds per wall second of the step with its
recording (best round). With `--out DIR` every round's JSON is kept there as
`bench{grid}-{before,after}-{round}.json`.
"""

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent


def bench(exe, args):
    out = subprocess.run([exe, "bench", *args, "--json"], check=True,
                         stdout=subprocess.PIPE, text=True).stdout
    return json.loads(out)


def key(row):
    return (row["grid"], row["scheme"], row["threads"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--exe", default=str(ROOT / "target" / "release" / "ibrod"))
    ap.add_argument("--baseline", required=True)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--out", help="keep every round's JSON in this folder")
    ap.add_argument("bench_args", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    bench_args = [a for a in args.bench_args if a != "--"]
    if args.rounds < 1:
        sys.exit("step-compare: --rounds must be at least 1")
    runs = {"before": [], "after": []}
    for r in range(1, args.rounds + 1):
        for name, exe in [("before", args.baseline), ("after", args.exe)]:
            rows = bench(exe, bench_args)
            runs[name].append(rows)
            if args.out:
                Path(args.out).mkdir(parents=True, exist_ok=True)
                grid = rows[0]["grid"]
                (Path(args.out) / f"bench{grid}-{name}-{r}.json").write_text(
                    json.dumps(rows, indent=1) + "\n")
    print(f"ibrod bench {' '.join(bench_args)}: {args.rounds} rounds, before then after")
    print("| grid | scheme | threads | step before → after (min) | after / before,"
          " median paired | step / floor before → after (min) | FFT floor after (min)"
          " | sim s per wall s with recording, after (best) |")
    print("|---|---|---|---|---|---|---|---|")
    for row in runs["after"][0]:
        k = key(row)
        pick = lambda name: [next(x for x in rows if key(x) == k) for rows in runs[name]]
        before, after = pick("before"), pick("after")
        ratios = [a["step_ms"] / b["step_ms"] for a, b in zip(after, before)]
        dt = row["sim_seconds_per_wall_second"] * row["step_ms"] / 1e3
        best = max(dt / ((a["step_ms"] + (a["recording_ms"] or 0.0)) / 1e3) for a in after)
        print(f"| {k[0]}³ | {k[1]} | {k[2]} "
              f"| {min(b['step_ms'] for b in before):.3g} → {min(a['step_ms'] for a in after):.3g} ms "
              f"| {statistics.median(ratios):.3f} ({min(ratios):.2f}–{max(ratios):.2f}) "
              f"| {min(b['step_over_floor'] for b in before):.2f} → "
              f"{min(a['step_over_floor'] for a in after):.2f} "
              f"| {min(a['fft_floor_ms'] for a in after):.3g} ms | {best:.2f} |")


if __name__ == "__main__":
    main()
