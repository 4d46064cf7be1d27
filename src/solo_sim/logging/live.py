"""``--live``: serve a run on a local Foxglove WebSocket while it runs, paced to real time.

The same channels and encodings as the MCAP log (``logging/mcap_log.py``), published with the
``foxglove-sdk`` server as each 20 ms block of simulation finishes; the loop then sleeps until
wall-clock time catches up with simulation time, so the Foxglove app shows the run as it happens.
Bound to 127.0.0.1 unless told otherwise: a simulation is nobody else's business.
"""

import time

from ..errors import InputError
from ..trace import Trace
from .mcap_log import Stream, scene_stream, trace_streams

LIVE_BLOCK_S = 0.02


class _Channels:
    """foxglove-sdk channels by topic, created on first use from a Stream's schema, so the
    server publishes the log's streams with the log's schemas."""

    def __init__(self) -> None:
        import foxglove

        self._fox = foxglove
        self._channels: dict[str, object] = {}

    def get(self, st: Stream):
        ch = self._channels.get(st.topic)
        if ch is None:
            schema = self._fox.Schema(name=st.schema_name, encoding="protobuf", data=st.schema)
            ch = self._fox.Channel(st.topic, schema=schema, message_encoding="protobuf")
            self._channels[st.topic] = ch
        return ch


class LiveServer:
    """A Foxglove WebSocket server publishing Trace blocks as they come; ``paced`` sleeps until
    wall-clock time catches up with each block (off where something else sets the pace: SITL)."""

    def __init__(
        self, model, host: str = "127.0.0.1", port: int = 8765, paced: bool = True
    ) -> None:
        import foxglove

        try:
            self._server = foxglove.start_server(name="solo-sim", host=host, port=port)
        except RuntimeError as exc:  # foxglove-sdk's "Failed to bind port: Address already in use"
            raise InputError(f"--port: cannot serve on {host}:{port}: {exc}") from None
        self._model = model
        self._channels = _Channels()  # the global context: the one the server publishes
        self._start = time.monotonic()
        self._paced = paced
        self.port = self._server.port

    def publish(self, block: Trace, plant: bool = False) -> None:
        scene = scene_stream(self._model, block)
        for st in (*trace_streams(block, plant), scene):
            ch = self._channels.get(st)
            for t, payload in zip(st.log_time_ns.tolist(), st.payloads, strict=True):
                ch.log(payload, log_time=t)
        ahead = block.log_time_ns[-1] * 1e-9 - (time.monotonic() - self._start)
        if self._paced and ahead > 0:
            time.sleep(ahead)

    def close(self) -> None:
        self._server.stop()
