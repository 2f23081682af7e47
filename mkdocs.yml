site_name: agv-mujoco
site_description: Warehouse grid maps as MuJoCo worlds with a differential-drive AGV; path planning with B-PER DQN
repo_name: agv-mujoco
docs_dir: docs
# The hook that generates the CLI and config reference from the code is build code, not a page.
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/generated_reference.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.suggest

# Every broken link, missing anchor or unlisted file is a warning, and `mkdocs build --strict` (tests/test_docs.py)
# turns warnings into a failed build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Tutorials:
      - tutorials/index.md
      - Your first planner: tutorials/first-planner.md
      - Your own warehouse: tutorials/own-warehouse.md
      - A fleet: tutorials/fleet.md
      - Reading a run in Foxglove: tutorials/foxglove.md
      - Sim-to-grid transfer: tutorials/sim-to-grid.md
  - How-to guides:
      - how-to/index.md
      - Configure a training run: how-to/configs.md
      - Train many seeds or many envs: how-to/seeds.md
      - Run a sweep locally or on Ray: how-to/sweeps.md
      - Export a policy to ONNX: how-to/onnx.md
      - Film the physical AGV: how-to/video.md
      - Train on the physical AGV: how-to/physical-training.md
      - Run the fleet on the field's benchmarks: how-to/benchmarks.md
      - Use the project with ROS 2 and Nav2: how-to/ros2.md
      - Install the tested versions, upgrade, test the newest: how-to/versions.md
  - Reference:
      - reference/index.md
      - Command line: reference/cli.md
      - Checkpoints: reference/checkpoints.md
      - Maps and specs: reference/maps.md
      - Map formats: reference/map-formats.md
      - Config fields: reference/config.md
      - Recording topics: reference/recording.md
      - Errors and what is never lost: reference/errors.md
      - API:
          - agv_mujoco.core: reference/api/core.md
          - agv_mujoco.maps: reference/api/maps.md
          - agv_mujoco.worlds: reference/api/worlds.md
          - agv_mujoco.envs: reference/api/envs.md
          - agv_mujoco.agents: reference/api/agents.md
          - agv_mujoco.recording: reference/api/recording.md
          - agv_mujoco.runs: reference/api/runs.md
          - agv_mujoco.experiments: reference/api/experiments.md
          - agv_mujoco.fleet: reference/api/fleet.md
  - Explanation:
      - explanation/index.md
      - Architecture: explanation/architecture.md
      - The MDP: explanation/mdp.md
      - The paper's ambiguities: explanation/paper-ambiguities.md
      - The learner: explanation/learner.md
      - The physics: explanation/physics.md
      - Localisation: explanation/localisation.md
      - The generalist: explanation/generalist.md
      - Sim-to-grid transfer: explanation/transfer.md
      - A fleet: explanation/fleet.md
      - People and forklifts: explanation/dynamic.md
  - Results:
      - results/index.md
      - The paper's maps: results/paper-maps.md
      - The paper's sweep: results/paper-sweep.md
      - Sweep tables: results/tables.md
      - The generalist: results/generalist.md
      - Sim-to-grid transfer: results/transfer.md
      - A fleet: results/fleet.md
      - The fleet on public benchmarks: results/fleet-benchmarks.md
      - Moving obstacles: results/dynamic.md
      - Speed: results/speed.md
