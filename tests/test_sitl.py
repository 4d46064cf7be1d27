"""solo-sim sitl: ArduPilot's JSON physics backend, tested against a fake of ArduPilot's side
(tests/sitl_fake.py) and, when ``ARDUCOPTER`` names a real SITL binary, against ArduCopter."""

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from solo_sim.logging.check import check as check_log
from solo_sim.plant.wind import WindConfig
from solo_sim.resources import resolve_file
from solo_sim.scenario import load_scenario, with_overrides
from solo_sim.sitl.mission import MODES
from solo_sim.sitl.params import SOLO_PARM, render
from solo_sim.sitl.physics import TEXT, TEXT_BOUNDS, SitlPhysics, write_reply
from solo_sim.sitl.protocol import parse_servos, servo_packet
from solo_sim.trace import INDEX

from . import sitl_fake

SOLO_SIM = str(Path(sys.executable).parent / "solo-sim")
HOVERISH_US = 1550
RATE = 1200


def _physics(calm: bool = False, **kw) -> SitlPhysics:
    """The solo plant in SITL; ``calm``: in still air, so only the motors turn it."""
    scn = with_overrides(load_scenario(resolve_file("nominal")), plant="solo")
    if calm:
        scn = dataclasses.replace(scn, plant=dataclasses.replace(scn.plant, wind=WindConfig()))
    return SitlPhysics(scn, RATE, **kw)


def _fly(ph: SitlPhysics, pwm, seconds: float) -> np.ndarray:
    for _ in range(round(seconds * RATE)):
        state = ph.step(np.asarray(pwm, dtype=float))
    return state.copy()


# --- the wire -----------------------------------------------------------------------------


def test_servo_packets_of_16_and_32_channels_parse_and_others_are_named():
    assert parse_servos(servo_packet(1200, 7, [1100, 1200, 1300, 1400])) == (1200, 7, 16)
    assert parse_servos(servo_packet(400, 1, [1000] * 4, channels=32)) == (400, 1, 32)
    assert parse_servos(b"\x1a\x48") == "2 bytes, shorter than a servo packet's header"
    assert "magic 1234" in parse_servos(sitl_fake.packet(1200, 0, [1000], magic=1234))
    assert parse_servos(servo_packet(1200, 0, [1000])[:-2]) == "magic 18458 wants 40 bytes, got 38"
    assert parse_servos(servo_packet(0, 0, [1000])) == "frame rate 0"


def state_json(state: np.ndarray) -> bytes:
    out = np.empty(2000, dtype=np.uint8)
    return out[: write_reply(state, TEXT, TEXT_BOUNDS, out)].tobytes()


def test_a_reply_is_one_compact_record_between_newlines_that_sitl_parses():
    state = np.arange(17, dtype=float) + 0.5
    state[2], state[5] = -1.25e-7, -123456.7890123456
    reply = state_json(state)
    assert reply.startswith(b"\n") and reply.endswith(b"\n") and reply.count(b"\n") == 2
    assert b": " not in reply and b", " not in reply  # SITL's sscanf wants "gyro":[ exactly
    parsed = sitl_fake.parse_reply(reply)
    assert parsed["timestamp"] == 0.5 and parsed["imu"]["gyro"] == [1.5, -1.25e-7, 3.5]
    assert parsed["imu"]["accel_body"][1] == -123456.789012346  # 9 decimals, rounded
    # A diverged state is never sent: JSON has no NaN, and SITL would read garbage.
    out = np.empty(2000, dtype=np.uint8)
    for bad in (np.nan, np.inf, 1e9):
        s = state.copy()
        s[8] = bad
        assert write_reply(s, TEXT, TEXT_BOUNDS, out) == -1
    assert parsed["quaternion"] == [13.5, 14.5, 15.5, 16.5]
    # The fake is as strict as SITL: no leading newline, or a space after a colon, fails.
    assert sitl_fake.parse_reply(reply[1:]) is None
    assert sitl_fake.parse_reply(reply.replace(b'"gyro":[', b'"gyro": [')) is None


# --- the physics: frames and signs ----------------------------------------------------------


def test_at_rest_on_the_floor_it_reports_minus_g_and_the_home_position():
    ph = _physics()
    s = _fly(ph, [1000] * 4, 1.0)
    assert s[0] == pytest.approx(1.0)
    np.testing.assert_allclose(s[4:7], [0.0, 0.0, -9.81], atol=1e-6)  # specific force, FRD
    np.testing.assert_allclose(s[1:4], 0.0, atol=1e-9)
    np.testing.assert_allclose(s[7:13], 0.0, atol=1e-6)  # still at home, at rest
    np.testing.assert_allclose(s[13:17], [1.0, 0.0, 0.0, 0.0], atol=1e-9)


def test_more_throttle_climbs_up_in_ned():
    ph = _physics(calm=True)
    s = _fly(ph, [1750] * 4, 1.0)
    assert s[9] < -0.5 and s[12] < -1.0  # NED: up is negative down
    assert s[6] < -9.81  # accelerating upwards: more specific force than gravity, along -z


@pytest.mark.parametrize(
    ("faster", "axis", "sign"),
    [((1, 2), 1, +1),  # left motors (2 rear-left, 3 front-left): roll right, +p
     ((0, 3), 1, -1),  # right motors (1 front-right, 4 rear-right): roll left
     ((0, 2), 2, +1),  # front motors (1, 3): pitch up, +q
     ((0, 1), 3, +1)],  # CCW motors (1, 2): yaw right (the body turns against them), +r
)  # fmt: skip
def test_motor_order_and_rotation_signs_are_arducopters_quad_x(faster, axis, sign):
    def flown(extra: float) -> np.ndarray:
        # Still air: the identified airspeed moment and the gusts' path to the attitude would
        # otherwise turn the yawing body through the turbulence, a cross-axis rate of its own.
        ph = _physics(calm=True)
        _fly(ph, [HOVERISH_US + 150] * 4, 0.5)  # off the ground first
        pwm = np.full(4, float(HOVERISH_US + 150))
        pwm[list(faster)] += extra
        return _fly(ph, pwm, 0.1)

    d = flown(60.0) - flown(0.0)
    assert sign * d[axis] > 0.1  # gyro, rad/s, FRD
    assert all(abs(d[a]) < 0.05 * abs(d[axis]) for a in (1, 2, 3) if a != axis)


def test_the_quaternion_is_frd_to_ned_and_matches_the_logged_euler_angles():
    ph = _physics(calm=True)
    _fly(ph, [HOVERISH_US + 150] * 4, 0.5)
    s = _fly(ph, [HOVERISH_US + 210, HOVERISH_US + 210, HOVERISH_US + 150,
                  HOVERISH_US + 150], 0.4)  # fmt: skip  # CCW faster: yawing right
    w, x, y, z = s[13:17]
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))  # ZYX yaw of FRD -> NED
    assert yaw > 0.02
    assert yaw == pytest.approx(ph.row[INDEX["yaw"]], abs=1e-9)
    assert s[3] > 0  # yaw rate r, FRD


def test_imu_noise_is_off_unless_asked_and_then_seeded():
    quiet = _fly(_physics(), [1000] * 4, 0.1)
    a = _fly(_physics(imu_noise=True, seed=4), [1000] * 4, 0.1)
    b = _fly(_physics(imu_noise=True, seed=4), [1000] * 4, 0.1)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a[1:7] - quiet[1:7]).max() > 1e-4


# --- the shipped parameter file ------------------------------------------------------------


def test_the_solo_parameter_file_is_the_bundled_logs_tune():
    from solo_sim.validation.flightlog import default_log_path, read_params

    assert SOLO_PARM.read_text() == render(read_params(default_log_path()))
    lines = dict(ln.split("#")[0].split() for ln in SOLO_PARM.read_text().splitlines()
                 if ln and not ln.startswith("#"))  # fmt: skip
    assert lines["FRAME_CLASS"] == "1" and lines["FRAME_TYPE"] == "1"
    assert float(lines["ATC_RAT_RLL_P"]) == pytest.approx(0.1288)
    assert float(lines["MOT_THST_EXPO"]) == pytest.approx(0.8)
    # The sticks' ranges, so that the log's RCIN means in SITL what it meant on the Solo:
    # its throttle's mid-stick (Loiter's hold) is 1450 µs, not 1500.
    assert (lines["RC3_MIN"], lines["RC3_MAX"], lines["RC1_REVERSED"]) == ("1000", "1900", "0")


# --- the bridge, as a process, against the fake ---------------------------------------------


def _free_instance() -> int:
    for n in range(40, 99):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", 9002 + 10 * n))
            except OSError:
                continue
            return n
    raise RuntimeError("no free JSON port")


def _start(tmp_path: Path, *extra: str, env=None) -> tuple[subprocess.Popen, int]:
    """``solo-sim sitl`` on a free instance, once it says it serves (as SITL is started after
    it: a first packet sent earlier is re-sent by SITL, and a reply that crosses the re-send is
    answered twice)."""
    n = _free_instance()
    proc = subprocess.Popen([SOLO_SIM, "sitl", "--out", str(tmp_path), "--instance", str(n),
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)  # fmt: skip
    ready = proc.stdout.readline()
    if ready.startswith("live: "):
        ready = proc.stdout.readline()
    assert ready.startswith("sitl: JSON physics on 127.0.0.1:"), ready + proc.stderr.read()
    return proc, 9002 + 10 * n


@contextmanager
def _flying(tmp_path: Path, *extra: str, **fake_options):
    """``solo-sim sitl --connect-only`` and a fake ArduPilot talking to it; both ended after."""
    proc, port = _start(tmp_path, "--connect-only", *extra)
    fake = sitl_fake.FakeArduPilot(port, **fake_options)
    try:
        yield proc, fake
    finally:
        fake.close()
        proc.kill()


def _logged(path: Path) -> dict[str, list]:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def test_lockstep_resends_bad_packets_and_a_restart_against_the_fake(tmp_path):
    with _flying(tmp_path, "--duration", "0.5") as (proc, fake):
        first = fake.step([1000] * 4)
        assert first["timestamp"] == pytest.approx(1 / RATE)
        stamps = [first["timestamp"]] + [fake.step([1000] * 4)["timestamp"] for _ in range(99)]
        np.testing.assert_allclose(np.diff(stamps), 1 / RATE, rtol=0, atol=2e-12)  # a frame each
        again = fake.resend([1000] * 4)  # the last reply lost: the same reply, no new frame
        assert again == sitl_fake.parse_reply(state_json(np.array(
            [stamps[-1], *again["imu"]["gyro"], *again["imu"]["accel_body"], *again["position"],
             *again["velocity"], *again["quaternion"]])))  # fmt: skip
        assert again["timestamp"] == stamps[-1]
        assert fake.step([1000] * 4)["timestamp"] == pytest.approx(101 / RATE)
        fake.send_raw(b"not a servo packet")
        assert fake.step([1000] * 4)["timestamp"] == pytest.approx(102 / RATE)
        fake.restart()  # SITL restarted: the physics starts again from rest, a second log
        assert fake.step([1000] * 4)["timestamp"] == pytest.approx(1 / RATE)
        for _ in range(round(0.5 * RATE) - 1):
            last = fake.step([1300, 1000, 1000, 1000])
        assert last["timestamp"] == pytest.approx(0.5)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "not a servo packet" in err and "1 bad packets" in out and "1 restarts" in out
    summary = json.loads((tmp_path / "sitl.json").read_text())
    assert summary["status"] == "ok" and summary["replies_resent"] == 1
    assert summary["logs"] == ["sitl_solo_flight1.mcap", "sitl_solo_flight2.mcap"]
    first_log, second = (tmp_path / n for n in summary["logs"])
    assert check_log(first_log).ok and check_log(second).ok
    logged = _logged(second)
    assert {"/tf", "/solo/state", "/solo/control", "/solo/imu", "/solo/wind", "/scene",
            "/sitl/pwm"} <= set(logged)  # fmt: skip
    pwm = logged["/sitl/pwm"]
    assert len(pwm) == round(0.5 * RATE) == len(logged["/tf"])
    assert list(pwm[-1][1].pwm_us[:4]) == [1300, 1000, 1000, 1000]
    assert pwm[-1][1].frame_count == round(0.5 * RATE) - 1 and pwm[-1][1].frame_rate_hz == RATE
    assert len(_logged(first_log)["/sitl/pwm"]) == 102


def test_ctrl_c_finishes_the_log_and_names_the_signal(tmp_path):
    with _flying(tmp_path) as (proc, fake):
        for _ in range(400):
            fake.step([1000] * 4)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "sitl: interrupted (SIGINT)" in out
    log = tmp_path / "sitl_solo_flight1.mcap"
    assert check_log(log).ok and len(_logged(log)["/sitl/pwm"]) == 400
    assert not list(tmp_path.glob("*.tmp"))


def test_a_stalled_arducopter_is_reported_and_the_flight_goes_on_after(tmp_path):
    from solo_sim.sitl.bridge import STALL_S

    with _flying(tmp_path, "--duration", "0.1") as (proc, fake):
        for _ in range(60):
            fake.step([1000] * 4)
        time.sleep(STALL_S + 1.0)  # SITL paused (a debugger, a slow disk): nothing is sent
        for _ in range(60):
            last = fake.step([1000] * 4)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "0 replies re-sent" in out  # the fake never gave up on a frame: nothing was lost
    assert "waiting for ArduPilot: no servo packet on 127.0.0.1:" in err
    assert last["timestamp"] == pytest.approx(0.1)  # lockstep: the pause costs no frames
    assert len(_logged(tmp_path / "sitl_solo_flight1.mcap")["/sitl/pwm"]) == 120


def test_live_serves_the_flight_as_it_is_flown(tmp_path):
    import asyncio
    import threading

    from .test_live import _free_port, _receive_states

    port = _free_port()
    with _flying(tmp_path, "--duration", "1", "--live", "--port", str(port)) as (proc, fake):
        # The first frames make the flight (and its channels); the rest wait for the client's
        # subscription: 1200 frames at this machine's lockstep pace can be over before it.
        subscribed = threading.Event()

        def fly() -> None:
            for k in range(RATE):
                if k == 24:
                    subscribed.wait(60)
                fake.step([1000] * 4)

        flying = threading.Thread(target=fly)
        flying.start()
        got = asyncio.run(asyncio.wait_for(_receive_states(port, 20, subscribed.set), timeout=60))
        flying.join(60)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "1200 frames" in out
    times = [t for t, _ in got]
    assert times == sorted(times) and len(set(times)) == len(times)


def _fake_binary(tmp_path: Path) -> Path:
    exe = tmp_path / "arducopter"
    exe.write_text(f"#!{sys.executable}\nimport sys\nsys.path.insert(0, "
                   f"{str(Path(__file__).parent)!r})\nimport sitl_fake\n"
                   "sys.exit(sitl_fake.main(sys.argv[1:]))\n")  # fmt: skip
    exe.chmod(0o755)
    return exe


def test_the_launched_binary_gets_sim_vehicles_command_line_and_stops_with_the_flight(tmp_path):
    exe = _fake_binary(tmp_path)
    out_dir = tmp_path / "out"
    env = {**os.environ, "FAKE_FRAMES": "100000"}
    proc, port = _start(out_dir, "--arducopter", str(exe), "--duration", "0.5", "--speedup",
                        "3", env=env)  # fmt: skip
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    log = (out_dir / "arducopter.log").read_text()
    n = (port - 9002) // 10
    assert f"--model JSON:127.0.0.1 --speedup 3 --defaults {SOLO_PARM}" in log
    assert f"--sim-address=127.0.0.1 -I{n} -w" in log
    assert "--duration 0.5 s reached" in out
    kept = out_dir / "arducopter_logs" / "00000001.BIN"
    assert kept.read_bytes() == b"fake dataflash" and f"ArduCopter's own logs: {kept.parent}" in out
    time.sleep(0.5)
    assert subprocess.run(["pgrep", "-f", str(exe)], capture_output=True).returncode == 1


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_the_binary_dies_with_a_killed_solo_sim(tmp_path):
    exe = _fake_binary(tmp_path)
    proc, _ = _start(tmp_path / "out", "--arducopter", str(exe),
                     env={**os.environ, "FAKE_FRAMES": "100000000"})  # fmt: skip
    deadline = time.monotonic() + 60
    while not (tmp_path / "out" / "arducopter.log").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)
    assert subprocess.run(["pgrep", "-f", str(exe)], capture_output=True).returncode == 0
    proc.kill()
    proc.wait()
    time.sleep(1.0)
    assert subprocess.run(["pgrep", "-f", str(exe)], capture_output=True).returncode == 1


def test_a_binary_that_exits_ends_the_flight_with_its_status(tmp_path):
    exe = _fake_binary(tmp_path)
    env = {**os.environ, "FAKE_FRAMES": "240", "FAKE_EXIT_AFTER_S": "0"}
    proc, _ = _start(tmp_path / "out", "--arducopter", str(exe), env=env)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    assert "arducopter exited with status 3" in out
    assert check_log(tmp_path / "out" / "sitl_solo_flight1.mcap").ok


@pytest.mark.parametrize(
    ("args", "message"),
    [(["--speedup", "0"], "--speedup: must be > 0 and <= 1000, got 0"),
     (["--instance", "100"], "--instance: must be between 0 and 99, got 100"),
     (["--plant", "paper"], "--plant: SITL drives the motors with PWM on an X frame"),
     (["--plant", "moon"], "--plant: must be one of paper, solo; got 'moon'"),
     (["--seed", "-1"], "--seed: must be between 0 and 2^63 - 1, got -1"),
     (["--params", "/nonexistent.parm"], "--params: /nonexistent.parm: no such file"),
     (["--frame-rate", "50"], "--frame-rate: must be between 100 and 10000 Hz, got 50"),
     (["--arducopter", "/nonexistent/arducopter"], "--arducopter: /nonexistent/arducopter: "
      "no such file")],
)  # fmt: skip
def test_bad_options_are_one_line_and_exit_2(tmp_path, args, message):
    env = {**os.environ, "ARDUCOPTER": ""}
    r = subprocess.run([SOLO_SIM, "sitl", "--out", str(tmp_path / "o"), *args],
                       capture_output=True, text=True, env=env)  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"solo-sim: error: {message}")
    assert not (tmp_path / "o").exists()


def test_no_binary_says_how_to_get_one(tmp_path):
    r = subprocess.run([SOLO_SIM, "sitl", "--out", str(tmp_path / "o")], capture_output=True,
                       text=True, env={**os.environ, "ARDUCOPTER": ""})  # fmt: skip
    assert r.returncode == 2 and "./waf configure --board sitl" in r.stderr


# --- a real ArduCopter --------------------------------------------------------------------


@pytest.mark.skipif(not os.environ.get("ARDUCOPTER"), reason="ARDUCOPTER (a SITL binary) not set")
def test_real_arducopter_arms_climbs_holds_and_lands_in_guided(tmp_path):
    """The example flies a real ArduCopter: EKF position, GUIDED confirmed, armed in GUIDED,
    climb to within 0.5 m of 5 m, hold there, land and disarm; the MCAP is whole and
    ArduCopter's own DataFlash log has the GUIDED mode, the arming and the climb."""
    pymavlink = pytest.importorskip("pymavlink.mavutil")
    from pymavlink import DFReader

    # Simulated time for the EKF to converge (tens of seconds), the flight and the landing.
    proc, port = _start(tmp_path, "--duration", "600", "--speedup", "10")
    n = (port - 9002) // 10
    try:
        sys.path.insert(0, str(Path(__file__).parents[1] / "examples"))
        import sitl_guided

        flown = sitl_guided.fly(f"tcp:127.0.0.1:{5760 + 10 * n}", altitude_m=5.0,
                                hold_s=5.0, mavutil=pymavlink, timeout_s=240.0)  # fmt: skip
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert flown["highest_m"] >= 4.5
    # A clean start arms promptly once the EKF has a position (simulated seconds).
    assert flown["armed_s"] - flown["ekf_ready_s"] <= 5.0, flown
    assert not [t for t in flown["said"] if "inconsistent" in t], flown["said"]
    assert 4.5 <= flown["hold_low_m"] and flown["hold_high_m"] <= 5.5, flown
    assert check_log(tmp_path / "sitl_solo_flight1.mcap").ok
    logs = sorted((tmp_path / "arducopter_logs").glob("*.BIN"))
    assert logs, list(tmp_path.iterdir())
    df = DFReader.DFReader_binary(str(logs[-1]))
    modes, said, alt = [], [], 0.0
    while (msg := df.recv_match(type=["MODE", "MSG", "CTUN"])) is not None:
        if msg.get_type() == "MODE":
            modes.append(int(msg.Mode))
        elif msg.get_type() == "MSG":
            said.append(msg.Message)
        else:
            alt = max(alt, float(msg.Alt))
    # ArduCopter 4.x starts its log at arming, so the ARM record it writes then may precede
    # the file; its "Arming motors" message is in it.
    assert MODES["GUIDED"] in modes and MODES["LAND"] in modes, modes
    assert "Arming motors" in said and "Disarming motors" in said, said
    assert modes.index(MODES["GUIDED"]) < modes.index(MODES["LAND"])
    assert alt >= 4.5


@pytest.mark.skipif(not os.environ.get("ARDUCOPTER"), reason="ARDUCOPTER (a SITL binary) not set")
def test_the_example_names_what_a_real_arducopter_refused(tmp_path):
    """A pre-arm check that cannot pass (an arming voltage above the pack's): the example ends
    with one line naming ArduCopter's own STATUSTEXT, exit status 1, no traceback."""
    parm = tmp_path / "noarm.parm"
    parm.write_text("BATT_MONITOR 4\nBATT_ARM_VOLT 30\n", encoding="utf-8")
    proc, port = _start(tmp_path, "--duration", "600", "--speedup", "10", "--params", str(parm))
    n = (port - 9002) // 10
    example = Path(__file__).parents[1] / "examples" / "sitl_guided.py"
    try:
        r = subprocess.run([sys.executable, str(example), "--url",
                            f"tcp:127.0.0.1:{5760 + 10 * n}", "--timeout", "20"],
                           capture_output=True, text=True, timeout=240)  # fmt: skip
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    line = r.stderr.strip()
    assert line.startswith("sitl_guided: ArduCopter refused to arm") and "\n" not in line, line
    assert "below minimum arming voltage" in line, line


def test_sitl_moving_its_frame_rate_towards_sim_rate_hz_is_not_a_restart(tmp_path):
    """With SIM_RATE_HZ 400 a real SITL reports 1 Hz below the physics' rate in every packet
    (it follows the replies' timestamps, then moves 1 Hz towards SIM_RATE_HZ): one flight, one
    log, no restart, a frame of physics per packet."""
    with _flying(tmp_path, "--duration", "0.5", loop_rate_hz=400.0) as (proc, fake):
        stamps = [fake.step([1000] * 4)["timestamp"] for _ in range(round(0.5 * RATE))]
        # What the bridge was sent: 1 Hz below 1 / the step, truncated to an integer as SITL's
        # uint16 is (the step read back from the reply's decimals is a hair over 1/1200 s).
        assert RATE - 2 <= fake.rate <= RATE - 1
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    np.testing.assert_allclose(np.diff(stamps), 1 / RATE, rtol=0, atol=2e-12)
    summary = json.loads((tmp_path / "sitl.json").read_text())
    assert summary["restarts"] == 0 and summary["logs"] == ["sitl_solo_flight1.mcap"], summary
    assert RATE - 2 <= summary["frame_rate_hz"] <= RATE - 1 and summary["status"] == "ok"


def test_the_physics_frame_rate_is_the_bridges_and_sitl_follows_it(tmp_path):
    """--frame-rate 400 against a SITL that starts at 1200 Hz (with SIM_RATE_HZ 400): the replies
    step 1/400 s from the first frame, and SITL's reported rate comes to 400 Hz."""
    with _flying(tmp_path, "--duration", "0.5", "--frame-rate", "400",
                 loop_rate_hz=400.0) as (proc, fake):  # fmt: skip
        stamps = [fake.step([1000] * 4)["timestamp"] for _ in range(200)]
        assert 399 <= fake.rate <= 400
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    np.testing.assert_allclose(np.diff(stamps), 1 / 400, rtol=0, atol=2e-12)
    assert stamps[0] == pytest.approx(1 / 400)
    summary = json.loads((tmp_path / "sitl.json").read_text())
    assert summary["restarts"] == 0 and summary["status"] == "ok", summary


def test_a_restart_loop_stops_the_bridge_with_one_line_not_hundreds_of_files(tmp_path):
    with _flying(tmp_path) as (proc, fake):
        for _ in range(20):  # SITL restarting every 10 frames
            for _ in range(10):
                try:
                    fake.step([1000] * 4, timeout_s=2.0)
                except TimeoutError:  # the bridge stopped serving
                    break
            fake.restart()
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, out + err
    summary = json.loads((tmp_path / "sitl.json").read_text())
    assert summary["status"] == "failed" and "a restart loop" in summary["reason"], summary
    assert len(summary["logs"]) == 5 and summary["restarts"] == 5, summary
    assert (
        "sitl: failed (SITL restarted 5 times in a row, each within 1 s of simulated time: "
        "a restart loop)" in out
    )


def test_sticks_reach_sitls_rc_port_in_lockstep_before_the_frame_they_belong_to(tmp_path):
    """The RC datagram of simulated time t (8 little-endian uint16, SITL's UDP RC input) is in
    SITL's socket before the reply of the frame at t arrives, at 50 Hz of simulated time,
    whatever the wall-clock pace: neutral until play(), then the recording from the next
    datagram on, each sample held, then neutral again."""
    import struct
    import threading

    from solo_sim.sitl.bridge import serve
    from solo_sim.sitl.sticks import AUX_US, Sticks

    scn = with_overrides(load_scenario(resolve_file("nominal")), plant="solo")
    neutral = (1500, 1500, 1450, 1500)
    rec = [[1600, 1400, 1450, 1500], [1700, 1500, 1500, 1550], [1400, 1500, 1450, 1500]]
    sticks = Sticks(neutral, t_s=[10.0, 10.1, 10.2], us=rec)  # the log's own clock
    port = _free_instance() * 10 + 9002
    rc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rc.bind(("127.0.0.1", 0))
    rc_port = rc.getsockname()[1]
    rc.setblocking(False)
    got: list[tuple[float, tuple]] = []  # (timestamp of the reply it came before, channels)
    play_after = 0.5  # s: sticks.play() is called after the reply of this time
    failed: list[BaseException] = []

    def ardupilot() -> None:
        try:
            fake = sitl_fake.FakeArduPilot(port, rate_hz=RATE)
            for k in range(round(1.0 * RATE)):
                stamp = fake.step([1000] * 4)["timestamp"]
                while True:
                    try:
                        data = rc.recv(64)
                    except BlockingIOError:
                        break
                    got.append((stamp, struct.unpack("<8H", data)))
                if k == round(play_after * RATE) - 1:
                    sticks.play()
            fake.close()
        except BaseException as e:  # re-raised in the test's thread
            failed.append(e)

    thread = threading.Thread(target=ardupilot)
    served = serve(scn, None, port=port, duration_s=1.0, frame_rate_hz=RATE, sticks=sticks,
                   rc_port=rc_port, started=thread.start)  # fmt: skip
    thread.join(30)
    rc.close()
    assert not failed, failed
    assert served.status == "ok"
    stamps = np.array([s for s, _ in got])
    # One every 1/50 s of simulated time, each with the reply of its own frame (24 frames).
    assert np.allclose(np.diff(stamps), 1 / 50, atol=1e-9), np.diff(stamps)[:5]
    assert all(ch[4:] == AUX_US for _, ch in got)
    before = [ch[:4] for s, ch in got if s <= play_after + 1e-9]
    assert before and all(ch == neutral for ch in before)
    t0 = sticks.started_s
    assert t0 == pytest.approx(play_after + 1 / 50)  # the next datagram's time
    for s, ch in got:
        since = s - t0
        if 0.0 <= since < 0.1 - 1e-9:
            assert ch[:4] == tuple(rec[0]), (s, ch)
        elif 0.1 + 1e-9 < since < 0.2 - 1e-9:
            assert ch[:4] == tuple(rec[1]), (s, ch)
        elif since > 0.2 + 1e-9:
            assert ch[:4] == neutral, (s, ch)
    assert sticks.finished.is_set()
