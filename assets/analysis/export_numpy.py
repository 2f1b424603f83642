"""An .npz export read with NumPy: the rod's states as arrays shaped by frame
and point, the scalars with NaN where a step did not record them.

    ibrod export recordings/loop.mcap -o recordings/loop.npz
    python3 assets/analysis/export_numpy.py recordings/loop.npz
"""

import sys

import numpy as np

run = np.load(sys.argv[1])
x = run["positions"]  # (frames, points, 3), cm
d = run["triads"]  # (frames, points, 3, 3): d[f, k, i] is the vector D_(i+1) of point k
omega = run["strains"]  # (frames, segments, 3): Ω1, Ω2, Ω3 of each segment, 1/cm
t = run["frame_time"]
print(f"{x.shape[0]} frames of {x.shape[1]} points, t = {t[0]:g}..{t[-1]:g} s")

# The triads stay orthonormal: D Dᵀ = I at every point of every frame.
gram = np.einsum("fkij,fklj->fkil", d, d)
print(f"largest |D Dᵀ - I| = {np.abs(gram - np.eye(3)).max():.2e}")

# Where the rod bends most at the end: the loop.
kappa = np.hypot(omega[-1, :, 0], omega[-1, :, 1])
bent = np.flatnonzero(kappa > 0.5 * kappa.max())
print(f"at t = {t[-1]:g} s the curvature exceeds half its peak {kappa.max():.3f} 1/cm on segments {bent.min()}..{bent.max()}")

# Scalars, one per recorded step; the writhe only where it was computed.
step, writhe, twist = run["step"], run["writhe"], run["twist"]
has = np.isfinite(writhe)
print(f"{len(step)} scalar rows, {has.sum()} with a writhe")
for k in np.flatnonzero(has)[::6]:
    print(f"  step {step[k]:3d}  Tw {twist[k]:+.4f}  Wr {writhe[k]:+.4f}  Tw + Wr {twist[k] + writhe[k]:+.4f} turns")
