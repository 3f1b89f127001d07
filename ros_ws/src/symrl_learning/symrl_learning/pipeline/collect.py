"""Record a protocol run to a bag: plant_sim + excitation + recorder processes. No ROS import.

The simulator runs in lockstep and waits for the recorder and the excitation
node before step 0, so the bag holds every sample from the first reset on.
At the end the plant is stopped first, and it exits only when the recorder has
acknowledged every sample it published (symrl_common.node_main); then the
recorder takes what it has received and closes the bag. The protocol's
samples per episode go into the bag's custom_data (``episode_samples``), so
``learn`` can tell a bag that lost its tail.
"""

from __future__ import annotations

from pathlib import Path

from symrl_common.processes import NodeDied, NodeGroup, executable, ros_args
from symrl_learning.io.excitation_protocol import Protocol, load_protocol


def episode_samples(protocol: Protocol) -> str:
    """Samples each episode of a protocol gives a recording ("601,601,51,..."); "" when an episode does
    not start with a reset (hardware: its samples run on from the last episode)."""
    if any(ep.reset is None for ep in protocol.episodes):
        return ""
    return ",".join(str(ep.steps + 1) for ep in protocol.episodes)


def collect(out: Path, plant: str, protocol: Path, protocol_name: str, seed: int, timeout_s: float = 900,
            namespace: str = "", physics=()) -> Path:
    """Run ``protocol`` on plant_sim (in ``namespace``; ``physics``: its KEY=VALUE parameter overrides) and
    record it to ``out/bag``; the bag's path."""
    bag = Path(out) / "bag"
    expected = episode_samples(load_protocol(protocol, seed))
    custom = [f"plant={plant}", f"protocol={protocol_name}"] + ([f"episode_samples={expected}"] if expected else [])
    ns = ["-r", f"__ns:={namespace}"] if namespace else []
    with NodeGroup(Path(out) / "logs" / "collect") as group:
        group.start("recorder", [executable("symrl_learning", "recorder"), *ros_args(output=str(bag), custom_data=custom),
                                 *ns])
        group.start("plant_sim", [executable("symrl_plants", "plant_sim"),
                                  *ros_args(plant=plant, mode="lockstep", wait_for_subscribers=2, lockstep_timeout=5.0,
                                            **({"physics": list(physics)} if physics else {})),
                                  *ns])
        exc = group.start("excitation", [executable("symrl_learning", "excitation"),
                                         *ros_args(protocol=str(protocol), mode="lockstep", seed=seed), *ns],
                          expect_exit=True)
        rc = group.wait(exc, timeout_s=timeout_s)
        if rc != 0:
            raise NodeDied(f"excitation failed with status {rc}:\n{group.tail(exc)}")
    if not (bag / "metadata.yaml").exists():
        raise NodeDied(f"the recorder did not close {bag}")
    return bag
