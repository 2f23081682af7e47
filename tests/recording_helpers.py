"""Shared by the recording tests: short recorded runs on the grid and on a stand-in physical world."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.recording import RecordingWrapper, open_recorder
from agv_mujoco.worlds import GridWorld

START_NS = 1_000_000_000_000


class TelemetryGrid(GridWorld):
    """The grid with `MujocoWorld`'s extras (telemetry, MJCF), so every physical channel is tested in milliseconds.

    Simulated time restarts at every reset, as it does in MuJoCo, and advances 1.3 s per move."""

    def reset(self, layout, start, rng):
        super().reset(layout, start, rng)
        self.layout, self.sim_time, self.moves = layout, 0.0, 0

    def move(self, action):
        self.sim_time += 1.3
        self.moves += 1
        return super().move(action)

    def telemetry(self) -> dict:
        s, (row, col) = self.layout.cell_size, self.cell
        return {"x": (col + 0.5) * s, "y": (self.layout.rows - row - 0.5) * s, "yaw": 0.1 * self.moves,
                "rangefinders": [0.5, -1.0, 1.5, 2.0], "wheel_commands": [1.0, -1.0],
                "wheel_velocities": [0.9, -0.8], "sim_time": self.sim_time}

    def mjcf_xml(self) -> str:
        return f"<mujoco model='{self.layout.rows}x{self.layout.cols}'/>"


def record_run(path: Path, episodes: int = 3, physical: bool = False, seed: int = 0, map: str = "paper-10",
               max_steps: int = 40, profile: str = "foxglove") -> list[dict]:
    """Record `episodes` random-action episodes through the wrapper; returns what was sent, per step."""
    from agv_mujoco.envs.mdp import MDPConfig

    env = AGVEnv(map, mdp_config=MDPConfig(max_steps=max_steps))
    if physical:
        env.world = TelemetryGrid()
    recorder = open_recorder(path, command="test", config=MDPConfig(), seeds={"run": seed}, start_time_ns=START_NS,
                             profile=profile)
    wrapped = RecordingWrapper(env, recorder)
    rng = np.random.default_rng(seed)
    sent = []
    for episode in range(episodes):
        wrapped.reset(seed=seed + episode)
        done = False
        while not done:
            q = rng.normal(size=4)
            wrapped.annotate(q_values=q, epsilon=0.5, tau=2.0)
            action = int(rng.integers(4))
            _, reward, terminated, truncated, info = wrapped.step(action)
            sent.append({"episode": episode, "step": info["step"], "action": action, "q": q.tolist(),
                         "reward": reward, "cell": list(info["cell"]), "terms": info["reward_terms"]})
            done = terminated or truncated
    wrapped.close()
    recorder.close()
    return sent
