"""CSV and Parquet exports read with pandas (Parquet through pyarrow): the
step table of energies and diagnostics, and the point table, one row per
frame and point.

    ibrod export recordings/loop.mcap --fields energies,diagnostics -o recordings/loop-steps.csv
    ibrod export recordings/loop.mcap -o recordings/loop-points.parquet
    python3 assets/analysis/export_pandas.py recordings/loop-steps.csv recordings/loop-points.parquet
"""

import sys

import pandas as pd

steps = pd.read_csv(sys.argv[1])
columns = ["time", "energy_bend", "energy_twist", "energy_kinetic", "twist", "writhe"]
print(steps.loc[steps.step % 50 == 0, columns].to_string(index=False))

points = pd.read_parquet(sys.argv[2])
print(f"{len(points)} rows: {points.step.nunique()} frames × {points.point.nunique()} points")
# Each point's distance from the rod's first point, frame by frame: how far
# the ends came together.
first = points[points.point == 0].set_index("step")[["x", "y", "z"]]
last = points[points.point == points.point.max()].set_index("step")[["x", "y", "z"]]
gap = ((last - first) ** 2).sum(axis=1) ** 0.5
print(gap.iloc[::10].rename("end-to-end (cm)").to_string())
