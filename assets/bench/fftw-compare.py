#!/usr/bin/env python3
"""ibrod's 3D real transforms beside FFTW's, interleaved in one run.

    python3 assets/bench/fftw-compare.py [--grid 64,128] [--rounds 7] [--reps 10]

FFTW is a benchmark-only dependency: the script installs pyfftw (a PyPI wheel
that bundles FFTW) into target/fftw-venv the first time and re-runs itself
there; ibrod itself stays pure Rust. Each round runs
`ibrod bench --fft-only --threads 1 --json` (`--reps` forward/inverse pairs in
one process) and then times the same number of FFTW r2c/c2r pairs
(FFTW_MEASURE plans, one thread, 64-byte aligned arrays, no normalisation),
so both see the same machine state. Printed per grid and direction: minimum
and median over all samples, and the median over rounds of the paired ratio
ibrod / FFTW of the round minimums. With `--baseline EXE` each round first
runs that other ibrod binary too (e.g. a build from before a change), and its
rows are printed beside, with the median paired ratio ibrod / baseline.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
VENV = ROOT / "target" / "fftw-venv"


def ensure_pyfftw():
    try:
        import pyfftw  # noqa: F401
        import numpy  # noqa: F401
        return
    except ImportError:
        pass
    py = VENV / "bin" / "python"
    if os.environ.get("IBROD_FFTW_VENV") == "1":
        sys.exit("pyfftw did not install into " + str(VENV))
    if not py.exists():
        print(f"installing pyfftw into {VENV} ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "pyfftw"], check=True)
    env = dict(os.environ, IBROD_FFTW_VENV="1")
    os.execve(str(py), [str(py), __file__] + sys.argv[1:], env)


def fftw_times(n, reps, plans):
    import numpy as np
    import pyfftw

    if n not in plans:
        a = pyfftw.empty_aligned((n, n, n), dtype="float64", n=64)
        b = pyfftw.empty_aligned((n, n, n // 2 + 1), dtype="complex128", n=64)
        fwd = pyfftw.FFTW(a, b, axes=(0, 1, 2), flags=("FFTW_MEASURE",), threads=1)
        inv = pyfftw.FFTW(
            b, a, axes=(0, 1, 2), direction="FFTW_BACKWARD",
            flags=("FFTW_MEASURE", "FFTW_DESTROY_INPUT"), threads=1,
        )
        field = np.random.default_rng(1).random((n, n, n)) - 0.5
        plans[n] = (a, fwd, inv, field)
    a, fwd, inv, field = plans[n]
    f, i = [], []
    for k in range(reps + 2):
        a[:] = field
        t0 = time.perf_counter()
        fwd.execute()
        t1 = time.perf_counter()
        inv.execute()
        t2 = time.perf_counter()
        if k >= 2:
            f.append((t1 - t0) * 1e3)
            i.append((t2 - t1) * 1e3)
    return f, i


def ibrod_times(exe, n, reps):
    out = subprocess.run(
        [exe, "bench", "--fft-only", "--grid", str(n), "--threads", "1",
         "--steps", str(reps), "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    r = json.loads(out)[0]
    return r["forward_ms"], r["inverse_ms"]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", default="64,128", help="comma-separated grid sizes")
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--reps", type=int, default=10, help="transform pairs per round")
    p.add_argument("--ibrod", default=str(ROOT / "target" / "release" / "ibrod"))
    p.add_argument("--baseline", help="another ibrod binary timed in the same rounds")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = p.parse_args()
    ensure_pyfftw()
    import pyfftw

    plans = {}
    results = []
    for n in [int(g) for g in args.grid.split(",")]:
        reps = args.reps if n <= 64 else max(3, args.reps // 2)
        samples = {k: [] for k in ("ibrod_f", "ibrod_i", "fftw_f", "fftw_i", "base_f", "base_i")}
        ratios = {"forward": [], "inverse": []}
        vs_base = {"forward": [], "inverse": []}
        for _ in range(args.rounds):
            if args.baseline:
                bf, bi = ibrod_times(args.baseline, n, reps)
                samples["base_f"] += bf
                samples["base_i"] += bi
            f, i = ibrod_times(args.ibrod, n, reps)
            if args.baseline:
                vs_base["forward"].append(min(f) / min(bf))
                vs_base["inverse"].append(min(i) / min(bi))
            g, j = fftw_times(n, reps, plans)
            samples["ibrod_f"] += f
            samples["ibrod_i"] += i
            samples["fftw_f"] += g
            samples["fftw_i"] += j
            ratios["forward"].append(min(f) / min(g))
            ratios["inverse"].append(min(i) / min(j))
        row = {"grid": n, "rounds": args.rounds, "reps": reps,
               "fftw_version": getattr(pyfftw, "__version__", "?")}
        for d, k in (("forward", "f"), ("inverse", "i")):
            a, b = samples["ibrod_" + k], samples["fftw_" + k]
            row[d] = {
                "ibrod_min_ms": min(a), "ibrod_median_ms": statistics.median(a),
                "fftw_min_ms": min(b), "fftw_median_ms": statistics.median(b),
                "ratio_of_minimums": min(a) / min(b),
                "median_paired_ratio": statistics.median(ratios[d]),
            }
            if args.baseline:
                c = samples["base_" + k]
                row[d].update({
                    "baseline_min_ms": min(c), "baseline_median_ms": statistics.median(c),
                    "baseline_ratio_of_minimums": min(c) / min(b),
                    "median_paired_ratio_vs_baseline": statistics.median(vs_base[d]),
                })
        results.append(row)
        if not args.json:
            for d in ("forward", "inverse"):
                r = row[d]
                print(
                    f"{n}³ {d:<7}  ibrod min {r['ibrod_min_ms']:.3f} ms median {r['ibrod_median_ms']:.3f} ms"
                    f"  FFTW min {r['fftw_min_ms']:.3f} ms median {r['fftw_median_ms']:.3f} ms"
                    f"  ibrod/FFTW: of minimums {r['ratio_of_minimums']:.2f},"
                    f" median paired {r['median_paired_ratio']:.2f}"
                    f"  ({args.rounds} rounds × {reps})",
                    flush=True,
                )
                if args.baseline:
                    print(
                        f"{n}³ {d:<7}  baseline min {r['baseline_min_ms']:.3f} ms median {r['baseline_median_ms']:.3f} ms"
                        f"  baseline/FFTW of minimums {r['baseline_ratio_of_minimums']:.2f};"
                        f" ibrod/baseline median paired {r['median_paired_ratio_vs_baseline']:.2f}",
                        flush=True,
                    )
    if args.json:
        print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
