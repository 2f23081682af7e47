"""Choices in either English spelling: one canonical name, the other spelling mapped to it."""

from __future__ import annotations

import pytest

from agv_mujoco.core.spelling import aliases, canonical_choice, spelling_variants


def test_each_spelling_names_the_canonical_choice():
    choices = ("prioritised", "pibt", "colour-map")
    assert canonical_choice("prioritized", choices) == "prioritised"
    assert canonical_choice("prioritised", choices) == "prioritised"
    assert canonical_choice("color-map", choices) == "colour-map"
    assert canonical_choice("astar", choices) is None
    assert aliases(choices) == {"prioritized": "prioritised", "color-map": "colour-map"}


def test_words_that_only_look_alike_are_left_alone():
    assert spelling_variants("noise") == {"noise"}  # no -ise -> -ize rule: it would make "noize"
    assert spelling_variants("localisation_centre") >= {"localization_center", "localisation_center"}


def test_config_values_given_as_text_take_either_spelling():
    from agv_mujoco.agents.dqn import DQNConfig
    from agv_mujoco.core.typed_config import ConfigError, build_config

    assert build_config(DQNConfig, {"replay": "prioritised"}, "--set").replay == "prioritized"
    with pytest.raises(ConfigError, match="expected one of uniform, prioritized"):
        build_config(DQNConfig, {"replay": "prioritizing"}, "--set")
