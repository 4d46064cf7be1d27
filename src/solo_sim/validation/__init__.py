"""Real flight logs and how close the simulated Solo comes to them.

``flightlog`` reads ArduPilot DataFlash logs, ``replay`` flies controllers on a log's attitude
set-points (``solo-sim replay-log``). Identification lives in ``solo_sim.calibration``; nothing
here fits a plant number.
"""
