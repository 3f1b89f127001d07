"""File formats, no ROS: each module reads and writes one kind of file.

- ``jsonfile``: strict JSON reading, atomic writing, ArtifactError;
- ``model_file``: ``model.json`` (symrl.model/1);
- ``policy_file``: ``policy.json`` (symrl.policy/1);
- ``bags``: rosbag2 MCAP bags (writing for the recorder, reading for the learner);
- ``learn_config``: the learner's YAML config (symrl.learn/1);
- ``excitation_protocol``: data-collection protocols (symrl.protocol/1).
"""
