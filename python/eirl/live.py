"""The live view of ``eirl stream --live``: the session served over Foxglove's WebSocket protocol.

A ``foxglove-sdk`` server (the ``live`` extra, ``pip install 'eirl[live]'``) on ``HOST:PORT``
publishes, with log time = stream time (sample index / rate, in ns, as in the saved MCAP):

- ``/eirl/eeg``: one message per sample, ``{"index", "value"}`` (plot ``/eirl/eeg.value``);
- ``/eirl/decision``: each decision, the fields of the saved ``/eirl/decision`` channel;
- ``/eirl/grid``: after every move, the map (``rows``, ``cols``, ``tiles`` row by row), the
  ``agent``'s state, the trial's ``path``, the trial and step numbers and the view's text
  (``screen``, for a Raw Messages panel).

Open Foxglove, "Open connection", "Foxglove WebSocket", ``ws://HOST:PORT``. Messages are sent only
while a client is subscribed; nothing is buffered for a client that connects later.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

_SCHEMAS = {
    "/eirl/eeg": (
        "eirl.EegSample",
        {"type": "object", "properties": {"index": {"type": "integer"}, "value": {"type": "number"}}},
    ),
    "/eirl/decision": (
        "eirl.Decision",
        {
            "type": "object",
            "properties": {
                "index": {"type": "integer"},
                "end": {"type": "integer"},
                "window_class": {"type": "integer"},
                "logits": {"type": "array", "items": {"type": "number"}},
                "command": {"type": ["integer", "null"]},
                "decode_us": {"type": "number"},
                "latency_us": {"type": "number"},
            },
        },
    ),
    "/eirl/grid": (
        "eirl.Grid",
        {
            "type": "object",
            "properties": {
                "rows": {"type": "integer"},
                "cols": {"type": "integer"},
                "tiles": {"type": "array", "items": {"type": "string"}},
                "agent": {"type": "integer"},
                "path": {"type": "array", "items": {"type": "integer"}},
                "trial": {"type": "integer"},
                "step": {"type": "integer"},
                "screen": {"type": "string"},
            },
        },
    ),
}


class LiveError(ValueError):
    """The live view cannot start (the extra is missing, the port is taken)."""


class LiveView:
    """A Foxglove WebSocket server publishing a streamed session (see the module)."""

    def __init__(self, rate: float, host: str = "127.0.0.1", port: int = 8765):
        try:
            import foxglove
        except ImportError:
            raise LiveError("--live needs the live extra: pip install 'eirl[live]' (foxglove-sdk)") from None
        if not 0 <= port < 65536:
            raise LiveError(f"--live-port {port} must be in 0..65535 (0: any free port)")
        self.rate = rate
        try:
            self.server = foxglove.start_server(name="eirl stream", host=host, port=port)
        except Exception as e:  # the SDK raises its own error type for a taken port
            raise LiveError(f"cannot serve the live view on {host}:{port}: {e}") from None
        self.host, self.port = host, self.server.port
        self.channels = {
            topic: foxglove.Channel(
                topic,
                schema=foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode()),
                message_encoding="json",
            )
            for topic, (name, schema) in _SCHEMAS.items()
        }

    @property
    def url(self) -> str:
        """Where Foxglove connects."""
        return f"ws://{self.host}:{self.port}"

    def _time(self, sample: int) -> int:
        return round(sample / self.rate * 1e9)

    def eeg(self, samples: np.ndarray, start: int) -> None:
        """Publishes samples ``start, start + 1, ...``."""
        channel = self.channels["/eirl/eeg"]
        if not channel.has_sinks():
            return
        for i, v in enumerate(samples.tolist(), start):
            channel.log({"index": i, "value": v}, log_time=self._time(i))

    def decision(self, record: dict[str, Any]) -> None:
        """Publishes one decision (at the time of its ``end``)."""
        self.channels["/eirl/decision"].log(record, log_time=self._time(record["end"]))

    def grid(self, session: Any, sample: int) -> None:
        """Publishes the map, the agent and the trial's path (``session`` is a ``record.Session``)."""
        grid = session.world.map
        tiles = [grid.tile(s) for s in range(grid.rows * grid.cols)]
        msg = {
            "rows": grid.rows,
            "cols": grid.cols,
            "tiles": ["".join(tiles[r * grid.cols : (r + 1) * grid.cols]) for r in range(grid.rows)],
            "agent": session.state,
            "path": list(session.path),
            "trial": session.trial,
            "step": len(session.steps),
            "screen": session.frame(False),
        }
        self.channels["/eirl/grid"].log(msg, log_time=self._time(sample))

    def close(self) -> None:
        """Stops the server."""
        for channel in self.channels.values():
            channel.close()
        self.server.stop()
