"""`python -m agv_mujoco` is the `agv` command."""

from agv_mujoco.cli import main

raise SystemExit(main())
