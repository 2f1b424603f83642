"""A Rerun recording's energies and writhe as a pandas table, through Rerun's
dataframe API (pip install "rerun-sdk[datafusion]==0.36.3").

    python3 assets/analysis/rrd_dataframe.py recordings/loop.rrd
"""

import sys

import rerun as rr

path = sys.argv[1]
# The dataframe API queries a dataset served by a local server (in this
# process, on a local port); the recording is one segment of it.
with rr.server.Server(datasets={"run": [path]}) as server:
    dataset = server.client().get_dataset("run")
    view = dataset.filter_contents(["/energy/bend", "/energy/elastic", "/diagnostics/writhe"])
    table = view.reader(index="step").to_pandas()


def scalar(entity):
    # A Scalars cell holds a list of one value; a step that did not record
    # the entity (the writhe is drawn every 10 steps) holds None.
    return table[f"{entity}:Scalars:scalars"].map(lambda v: None if v is None else v[0])


frame = table[["step"]].assign(
    time=table["sim_time"].dt.total_seconds(),  # a duration on the sim_time timeline
    bend=scalar("/energy/bend"),
    elastic=scalar("/energy/elastic"),
    writhe=scalar("/diagnostics/writhe"),
)
print(frame.iloc[::50].to_string(index=False))
peak = frame.loc[frame.bend.idxmax()]
print(f"the bending energy peaks at t = {peak.time:.2f} s (step {peak.step:.0f}): {peak.bend:.4g} g cm²/s²")
