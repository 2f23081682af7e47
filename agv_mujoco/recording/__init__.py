"""MCAP run logs that open in Foxglove: the recorder (a `RunObserver`), an env wrapper, reading and inspection.

`open_recorder(path, ...)` is the one way commands open a log (`agv_mujoco.recording.metadata`).
"""

from __future__ import annotations

from agv_mujoco.recording.metadata import open_recorder, versions
from agv_mujoco.recording.reader import LogScan, NotMcapError, read_messages
from agv_mujoco.recording.recorder import McapRecorder
from agv_mujoco.recording.wrapper import RecordingWrapper

__all__ = ["LogScan", "McapRecorder", "NotMcapError", "RecordingWrapper", "open_recorder", "read_messages", "versions"]
