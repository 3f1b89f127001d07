"""symrl_common: what every node of symrl shares.

- ``qos``: the QoS profiles of the control path (measurement, command);
- ``control_path``: serving a node's control-path subscription without rclpy's executor;
- ``services``: a service call made again when its answer is lost;
- ``node_main``: the one ``main()`` of a node (init, spin, clean exit, exit codes);
- ``processes``: starting installed nodes as processes and stopping them all (no ROS import);
- ``launch_files``: reading YAML launch files (``*.launch.yaml``) into node command lines (no rclpy);
- ``launch_runner``: the ``launch`` command, which runs such a file with a NodeGroup;
- ``param_cli``: the ``param`` command (list, get, set, describe, dump a running node's parameters);
- ``parameters``: node parameters with descriptors, ranges and a set-callback that applies run-time changes;
- ``numbers``: numbers as files and messages give them, the one finite-number check (no ROS import).
"""
