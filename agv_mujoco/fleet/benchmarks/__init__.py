"""The field's public fleet benchmarks, run with their own protocols on this project's fleet.

- `agv_mujoco.fleet.benchmarks.pogema`: POGEMA 1.4's lifelong protocol (starts, seeded goal generator, counting) and
  the replay of our action logs in POGEMA itself;
- `agv_mujoco.fleet.benchmarks.lorr`: the League of Robot Runners' tasks (agents and a task list, round-robin);
- `agv_mujoco.fleet.benchmarks.suites`: the suites ``pogema-warehouse`` and ``movingai-warehouse`` behind
  ``agv bench fleet``, their report with the published figures and a plot.
"""
