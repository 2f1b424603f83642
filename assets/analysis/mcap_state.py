"""An MCAP recording's full-precision rod states and its writhe, with the mcap
package (pip install mcap): /rod/state, /energy and /diagnostics are JSON
messages, the run's facts a metadata record.

    python3 assets/analysis/mcap_state.py recordings/loop.mcap
"""

import json
import math
import sys

from mcap.reader import make_reader

states, writhe = [], {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    facts = next(m.metadata for m in reader.iter_metadata() if m.name == "scene")
    for _, channel, message in reader.iter_messages(topics=["/rod/state", "/diagnostics"]):
        data = json.loads(message.data)
        if channel.topic == "/rod/state":
            states.append(data)  # step, time, positions, triads [D1, D2, D3], strains
        elif "writhe" in data:  # on the drawing's steps only
            writhe[data["step"]] = data["writhe"]

print(f"{facts['name']}: {facts['n_points']} points, {len(states)} states, c = {facts['kernel_width']} cm")
print("  step  time (s)  end-to-end (cm)  writhe (turns)")
shown = states[::5] if states[::5][-1] is states[-1] else states[::5] + states[-1:]
for s in shown:
    x = s["positions"]
    print(f"{s['step']:6d}  {s['time']:8.2f}  {math.dist(x[0], x[-1]):15.4f}  {writhe[s['step']]:14.4f}")
