"""The config reference's tables (docs/hooks/generated_reference.py) hold every field of every section under the
key ``--set`` takes, so the page cannot drift from the code."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "hooks"))
import generated_reference  # noqa: E402

from agv_mujoco.agents.dqn import DQNConfig  # noqa: E402
from agv_mujoco.envs.mdp import MDPConfig  # noqa: E402
from agv_mujoco.runs.training import TrainConfig  # noqa: E402
from agv_mujoco.worlds.mujoco.config import PhysicsConfig  # noqa: E402

PAGE = Path(__file__).resolve().parents[1] / "docs" / "reference" / "config.md"


@pytest.mark.parametrize("cls, section", [(TrainConfig, None), (DQNConfig, "learner"), (MDPConfig, "mdp"),
                                          (PhysicsConfig, "physics")])
def test_the_page_lists_every_field_under_its_dotted_key(cls, section):
    marker = f"<!-- agv-config: {cls.__module__}.{cls.__name__}{f' {section}' if section else ''} -->"
    assert marker in PAGE.read_text()
    rows = generated_reference.on_page_markdown(marker, None, None, None).splitlines()[2:]
    keys = [row.split("|")[1].strip().strip("`") for row in rows]
    assert keys == [f"{section}.{f.name}" if section else f.name for f in dataclasses.fields(cls)]


def test_a_marker_naming_no_config_fails_the_build():
    with pytest.raises(AttributeError):
        generated_reference.on_page_markdown("<!-- agv-config: agv_mujoco.agents.dqn.DQNConfg learner -->", None,
                                             None, None)
