"""``--live``: a Foxglove WebSocket client on loopback subscribes and receives state messages."""

import asyncio
import json
import os
import socket
import struct
import subprocess
import sys

import websockets

from solo_sim.logging.schemas import message_class

from .conftest import REPO


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _receive_states(port: int, wanted: int, subscribed=None) -> list[tuple[int, bytes]]:
    """``wanted`` /solo/state messages from the live server on ``port``; ``subscribed()`` is
    called once the subscription is sent (to start a flight that could otherwise end first)."""
    for _ in range(100):  # the server starts after the vehicle is built
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}",
                                          subprotocols=["foxglove.sdk.v1"])  # fmt: skip
            break
        except OSError:
            await asyncio.sleep(0.05)
    async with ws:
        channels: dict[str, dict] = {}
        while "/solo/state" not in channels:
            msg = json.loads(await ws.recv())
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        assert channels["/solo/state"]["schemaName"] == "solo_sim.AttitudeState"
        sub = {"id": 7, "channelId": channels["/solo/state"]["id"]}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [sub]}))
        if subscribed is not None:
            subscribed()
        got = []
        while len(got) < wanted:
            m = await ws.recv()
            if isinstance(m, bytes) and m[0] == 0x01:  # message data
                sub_id, log_time = struct.unpack_from("<IQ", m, 1)
                assert sub_id == 7
                got.append((log_time, m[13:]))
        return got


def test_live_serves_state_messages_on_loopback(tmp_path):
    port = _free_port()
    exe = os.path.join(os.path.dirname(sys.executable), "solo-sim")
    proc = subprocess.Popen(
        [exe, "run", str(REPO / "scenarios" / "nominal.toml"), "--duration", "2", "--live",
         "--port", str(port), "--out", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        got = asyncio.run(asyncio.wait_for(_receive_states(port, 20), timeout=30))
    finally:
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert f"ws://127.0.0.1:{port}" in out
    times = [t for t, _ in got]
    assert times == sorted(times) and len(set(times)) == len(times)
    state = message_class("AttitudeState").FromString(got[-1][1])
    assert state.timestamp.seconds * 10**9 + state.timestamp.nanos == times[-1]
    # Paced to real time: a 2 s run takes at least about 2 s of wall time, so a client that
    # connected while it ran caught messages from its middle, not only its end.
    assert times[0] < 1_900_000_000
