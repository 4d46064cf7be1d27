"""Fly the plain-Python PD controller from Python, on both plants, and print what it did.

python examples/run_from_python.py [--duration S]
"""

import argparse
import math
import sys
from pathlib import Path

import solo_sim

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pd_controller import PD

ap = argparse.ArgumentParser()
ap.add_argument("--duration", type=float, default=5.0)
duration = ap.parse_args().duration

for plant in ("paper", "solo"):
    # A controller object from memory; `controller="examples/pd_controller.py:PD"` works too.
    r = solo_sim.simulate("nominal", controller=PD(kp=[36.0, 36.0, 16.0]), plant=plant,
                          duration_s=duration)  # fmt: skip
    settling = r.metrics["axes"]["roll"]["settling_time_s"]
    print(f"{plant:>5} plant: {r.status}; roll at the end {math.degrees(r['roll'][-1]):+.2f} deg "
          f"(reference {math.degrees(r['roll_ref'][-1]):+.1f}), settling "
          f"{'never' if settling is None else f'{settling:.2f} s'}")  # fmt: skip
