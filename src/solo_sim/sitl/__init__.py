"""``solo-sim sitl``: ArduCopter SITL flying the solo plant through ArduPilot's JSON backend.

``protocol`` (the wire), ``physics`` (the plant stepped by servo outputs, the compiled frame),
``bridge`` (the lockstep server and its logs), ``launch`` (the user's ``arducopter`` process),
``params`` (the Solo's parameter file, ``solo.parm``), ``run`` (the command). docs/sitl.md.
"""
