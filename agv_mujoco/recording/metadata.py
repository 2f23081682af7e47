"""`open_recorder`: the one way to open a run log, with the run's metadata written before the first step, so even
a log cut short says what produced it (command, parsed arguments, config, seeds, package versions)."""

from __future__ import annotations

import functools
import platform
import sys
from collections.abc import Mapping
from dataclasses import asdict, is_dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from agv_mujoco.recording.recorder import McapRecorder

VERSIONED = ("agv-mujoco", "mujoco", "gymnasium", "numpy", "torch", "foxglove-sdk", "mcap", "rosbags")


@functools.cache
def _installed_versions() -> tuple[tuple[str, str], ...]:
    found = [("python", platform.python_version())]
    for name in VERSIONED:
        try:
            found.append((name, version(name)))
        except PackageNotFoundError:
            found.append((name, "not installed"))
    return tuple(found)


def versions() -> dict[str, str]:
    """Installed versions of what shapes a run, read from package metadata (importing torch here would cost ~1 s);
    read once per process (~50 ms: each package's metadata file is parsed)."""
    return dict(_installed_versions())


def _as_mapping(config: Any) -> Mapping[str, Any]:
    if is_dataclass(config) and not isinstance(config, type):
        return asdict(config)
    return dict(config)


def open_recorder(
    path: str | Path | None,
    *,
    command: str | None = None,
    arguments: Mapping[str, Any] | None = None,
    config: Any = None,
    seeds: Mapping[str, Any] | None = None,
    **options: Any,
) -> McapRecorder:
    """Open an MCAP log at `path` (None: a live view only, `live=Address(...)`) with metadata records "run" (command
    and its parsed arguments), "config", "seeds" and "versions".

    `config` is a dataclass or a mapping (each top-level field becomes one key, values as JSON); `options` go to
    `McapRecorder` (e.g. `grid_step_s`, `start_time_ns`, `live`, `world_namespaces`, `profile`).
    """
    run: dict[str, Any] = {"command": command if command is not None else " ".join(sys.argv)}
    if arguments:
        run["arguments"] = dict(arguments)
    metadata: dict[str, Mapping[str, Any]] = {"run": run, "versions": versions()}
    if config is not None:
        metadata["config"] = _as_mapping(config)
    if seeds:
        metadata["seeds"] = dict(seeds)
    return McapRecorder(path, metadata=metadata, **options)
