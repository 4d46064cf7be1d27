"""Calibration files with one bad key each, made from the committed one, for the tests that feed
them to scenario loading (test_scenario.py) and to ``solo-sim run`` (test_cli.py)."""

import re
from pathlib import Path

from .conftest import REPO

COMMITTED = REPO / "models" / "solo" / "calibration.toml"

# (entry, key, TOML text written in place of the key's value, the error's tail after the file);
# an entry or key that is not in the file is added to it.
BAD_CALIBRATIONS = [
    ("battery_v_max", "value", "0", "battery_v_max.value: must be > 0 and <= 100, got 0"),
    ("rotor_ref_thrust_n", "value", "0",
     "rotor_ref_thrust_n.value: must be >= 0.1 and <= 100, got 0"),
    ("battery_open_circuit_v", "value", "0",
     "battery_open_circuit_v.value: must be > 0 and <= 100, got 0"),
    ("battery_open_circuit_v", "value", "5.0",
     "battery_open_circuit_v.value: must be within battery_v_min and battery_v_max (12 to "
     "16.8 V: outside, the battery is flat or overcharged), got 5"),
    ("motor_time_constant_s", "value", "-0.5",
     "motor_time_constant_s.value: must be >= 0 and <= 1, got -0.5"),
    ("battery_discharge_v_per_mah", "value", "-0.001",
     "battery_discharge_v_per_mah.value: must be >= 0 and <= 1, got -0.001"),
    ("thrust_max_fraction", "value", "nan", "thrust_max_fraction.value: must be finite, got nan"),
    ("thrust_expo", "value", '"high"', "thrust_expo.value: expected a number, got 'high'"),
    ("pwm_max_us", "value", "1000.0", "pwm_max_us.value: must be > pwm_min_us (1117), got 1000"),
    # Entries the plant does not read are checked too.
    ("accel_z_gravity_scale", "value", "0.0",
     "accel_z_gravity_scale.value: must be >= 0.5 and <= 2, got 0"),
    ("gyro_noise_density_x_rad_s_rthz", "value", "-1e-3",
     "gyro_noise_density_x_rad_s_rthz.value: must be >= 0 and <= 1, got -0.001"),
    ("motor_time_constant_s", "unit", '"ms"',
     "motor_time_constant_s.unit: must be 's' (the unit the simulator reads), got 'ms'"),
    ("rotor_ref_thrust_n", "std", "-1.0", "rotor_ref_thrust_n.std: must be >= 0, got -1"),
    ("rotor_ref_thrust_n", "valeu", "1.0",
     "rotor_ref_thrust_n.valeu: unknown key (did you mean 'value'?)"),
    ("rotor_drag_n_s_m", "windows_s", "[[150.0, 86.0]]",
     "rotor_drag_n_s_m.windows_s: a window's start must be before its end, got [150.0, 86.0]"),
    ("meta", "mass_kg", "-1.5", "meta.mass_kg: must be > 0 and <= 100, got -1.5"),
    ("meta", "arm_m", "0.0", "meta.arm_m: must be > 0 and <= 5, got 0"),
    ("meta", "inertia_kg_m2", "[0.01, 0.02]",
     "meta.inertia_kg_m2: expected three moments in kg m^2, got [0.01, 0.02]"),
    ("meta", "mass_kg_source", "3", "meta.mass_kg_source: expected a string, got 3"),
    ("rotor_drag", "value", "0.3", "rotor_drag: unknown entry"),
    # A [plant] key, not a calibration entry: the file holds what the log identified.
    ("latency_s", "value", "0.001", "latency_s: unknown entry"),
]  # fmt: skip
IDS = [f"{entry}.{key}={text}" for entry, key, text, _ in BAD_CALIBRATIONS]


def write_calibration(path: Path, entry: str, key: str, text: str) -> Path:
    """The committed calibration with ``entry.key = text``, written to ``path``."""
    doc = COMMITTED.read_text(encoding="utf-8")
    header = f"\n[{entry}]\n"
    if header not in doc:
        doc += f"{header}{key} = {text}\n"
    else:
        start = doc.index(header) + len(header)
        end = doc.find("\n[", start)
        end = len(doc) if end < 0 else end
        table = doc[start:end]
        line = re.compile(rf"^{re.escape(key)} = .*$", re.MULTILINE)
        if line.search(table):
            table = line.sub(lambda _: f"{key} = {text}", table)
        else:
            table = f"{key} = {text}\n{table}"
        doc = doc[:start] + table + doc[end:]
    path.write_text(doc, encoding="utf-8")
    return path


def scenario_beside(folder: Path, calibration: str = "cal.toml") -> Path:
    """A scenario in ``folder`` whose solo plant reads ``calibration`` (relative: beside it)."""
    path = folder / "solo.toml"
    path.write_text(
        f'duration_s = 0.2\n[plant]\npreset = "solo"\ncalibration = "{calibration}"\n',
        encoding="utf-8",
    )
    return path
