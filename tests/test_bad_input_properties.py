"""The bad-input suite, property-based: whatever text a map file holds and whatever a user types after ``--set``,
the command either accepts it or refuses it with one line and exit 2, never a traceback, and writes nothing when it
refuses."""

from __future__ import annotations

import io
import json
import tempfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from agv_mujoco.agents import PRESETS
from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.cli import main
from agv_mujoco.core.typed_config import ConfigError, build_config, parse_assignments
from agv_mujoco.maps.layout import Layout, LayoutError

FAST = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
"""Derandomized: the same 60 examples on every run, so CI never fails by chance (a random search found the newline
case that typed_config._show now handles)."""


def cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = int(exc.code or 0)
    return code, out.getvalue(), err.getvalue()


map_text = st.lists(st.text(alphabet="#.SGx \t", max_size=12), min_size=0, max_size=8).map("\n".join) | st.text(
    max_size=60)


@FAST
@given(text=map_text)
def test_any_map_file_is_accepted_or_refused_in_one_line(text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "m.txt"
        path.write_text(text, encoding="utf-8")
        code, out, err = cli(["map", "check", str(path)])
        try:
            Layout.load(path)
            valid = True
        except LayoutError:
            valid = False
        if valid:
            assert code == 0 and "valid" in out and err == ""
        else:
            lines = err.strip().splitlines()
            assert code == 2 and len(lines) == 1 and lines[0].startswith(f"agv map: MAP {path}: ")
            assert "Traceback" not in err
        assert sorted(p.name for p in Path(folder).iterdir()) == ["m.txt"]


values = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
                   st.none(), st.text(max_size=8), st.lists(st.integers(-3, 300), max_size=4)).map(
    lambda v: v if isinstance(v, str) else json.dumps(v))
keys = st.sampled_from([f.name for f in DQNConfig.__dataclass_fields__.values()] + ["lrr", "hidden_size", ""])


@FAST
@given(key=keys, value=values)
@example(key="gamma", value="\n")  # a control character must not break the one line
def test_any_set_value_is_typed_or_refused_in_one_line(key, value):
    """A value that passes is stored with its field's type and within its range; one that fails is one line that
    names the option, and the refused `agv train` leaves no run folder."""
    item = f"{key}={value}"
    try:
        overrides = parse_assignments([item], "--set")
        config = build_config(DQNConfig, overrides, "--set", base=PRESETS["bper"])
    except ConfigError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith("--set")
        assert key in message or "KEY=VALUE" in message
        with tempfile.TemporaryDirectory() as folder:
            code, _, err = cli(["train", "--set", item, "--out", f"{folder}/run", "--no-progress"])
            assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
            assert not Path(folder, "run").exists()
        return
    accepted = getattr(config, key)
    default = getattr(DQNConfig(), key)
    if isinstance(default, bool):
        assert isinstance(accepted, bool)
    elif isinstance(default, float):
        assert isinstance(accepted, float) and accepted == accepted and abs(accepted) != float("inf")
    elif isinstance(default, int):
        assert isinstance(accepted, int) and not isinstance(accepted, bool)
    if key in ("lr", "tau_start", "tau_min", "tau_max", "per_eps"):
        assert accepted > 0
    if key in ("gamma", "per_beta", "eps_start", "eps_min", "eps_final"):
        assert 0 <= accepted <= 1
    if key in ("batch_size", "buffer_size", "target_sync", "tau_window"):
        assert accepted >= 1
    if key == "hidden":
        assert len(accepted) >= 1 and all(isinstance(h, int) and h >= 1 for h in accepted)


def _mdp_and_physics():
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.worlds.mujoco import PhysicsConfig

    return st.sampled_from([("--mdp", MDPConfig), ("--physics", PhysicsConfig)])


@FAST
@given(which=_mdp_and_physics(), data=st.data(), value=values)
def test_any_mdp_or_physics_value_is_typed_or_refused_in_one_line(which, data, value):
    """The same rule for --mdp and --physics: a built config holds the typed value, a refusal is one line naming
    the flag and the option."""
    flag, cls = which
    key = data.draw(st.sampled_from(list(cls.__dataclass_fields__)))
    try:
        config = build_config(cls, parse_assignments([f"{key}={value}"], flag), flag)
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(flag)
        return
    accepted, default = getattr(config, key), getattr(cls(), key)
    if accepted is None and "None" in str(cls.__dataclass_fields__[key].type):
        return  # an optional field (start_heading_deg: None draws the heading) takes null as its None
    if isinstance(default, bool):
        assert isinstance(accepted, bool)
    elif isinstance(default, float):
        assert isinstance(accepted, float) and abs(accepted) != float("inf") and accepted == accepted
