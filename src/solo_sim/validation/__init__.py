"""Real flight logs and how close the simulated Solo comes to them.

``flightlog`` reads ArduPilot DataFlash logs, ``replay`` flies controllers on a log's attitude
set-points (``solo-sim replay-log``), ``rate_replay`` drives the firmware's rate loop with the
log's rate targets, ``metrics`` scores a simulated signal against a measured one, and
``report`` puts both replays and the goals into ``solo-sim validate``'s report.
Identification lives in ``solo_sim.calibration``; nothing here fits a plant number.
"""
