# The documentation: `python -m mkdocs build --strict` (tests/test_docs_build.py), HTML in site/.
site_name: symrl
site_description: Symbolic input-output models for reinforcement learning on ROS 2 Jazzy
docs_dir: docs
theme:
  name: readthedocs
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - How-to guides:
      - Set-up: howto/setup.md
      - Your own plant: howto/own-plant.md
      - Your robot on ros2_control: howto/ros2-control.md
      - The pendulum rig: howto/pendulum-rig.md
      - Swing-up: howto/swing-up.md
      - Learning while controlling: howto/online.md
      - Learning on a Dask cluster: howto/dask-cluster.md
      - Live view (Foxglove, PlotJuggler): howto/live-view.md
  - Reference:
      - Contracts between the parts: reference/contracts.md
      - Nodes: reference/nodes.md
      - Parameters and launch files: reference/params-and-launch.md
      - learn, evaluate, recover: reference/learn.md
      - The learn config: reference/learn-config.md
      - File formats: reference/file-formats.md
      - Python API: reference/python-api.md
      - Source layout: reference/layout.md
  - Design notes:
      - Numerics: design/numerics.md
      - Model learners: design/model-learners.md
      - Value iteration: design/value-iteration.md
      - The condition of a model: design/conditioning.md
      - Executors: design/executors.md
      - The control path: design/control-path.md
      - Online learning: design/online-learning.md
      - Swing-up: design/swing-up.md
      - Cart-pole: design/cartpole.md
  - Benchmarks:
      - Overview: benchmarks/index.md
      - Pipeline: benchmarks/pipeline.md
      - Numerics: benchmarks/numerics.md
      - SNGP: benchmarks/sngp.md
      - Model learners: benchmarks/learners.md
      - Hopper: benchmarks/hopper.md
      - Conditioning: benchmarks/conditioning.md
      - Scale-out: benchmarks/scaleout.md
      - Online learning: benchmarks/online.md
      - Swing-up: benchmarks/swingup.md
      - Cart-pole: benchmarks/cartpole.md
      - Pendulum rig: benchmarks/rig.md
      - joint_bridge: benchmarks/bridge.md
      - Nodes: benchmarks/nodes.md
