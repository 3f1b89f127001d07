"""Record a protocol run to a bag: plant_sim + excitation + recorder processes. No ROS import.

The simulator runs in lockstep and waits for the recorder and the excitation
node before step 0, so the bag holds every sample from the first reset on.
"""

from __future__ import annotations

from pathlib import Path

from symrl_common.processes import NodeDied, NodeGroup, executable, ros_args


def collect(out: Path, plant: str, protocol: Path, protocol_name: str, seed: int, timeout_s: float = 900) -> Path:
    """Run ``protocol`` on plant_sim and record it to ``out/bag``; the bag's path."""
    bag = Path(out) / "bag"
    with NodeGroup(Path(out) / "logs" / "collect") as group:
        group.start("recorder", [executable("symrl_learning", "recorder"),
                                 *ros_args(output=str(bag), custom_data=[f"plant={plant}", f"protocol={protocol_name}"])])
        group.start("plant_sim", [executable("symrl_plants", "plant_sim"),
                                  *ros_args(plant=plant, mode="lockstep", wait_for_subscribers=2, lockstep_timeout=5.0)])
        exc = group.start("excitation", [executable("symrl_learning", "excitation"),
                                         *ros_args(protocol=str(protocol), mode="lockstep", seed=seed)],
                          expect_exit=True)
        rc = group.wait(exc, timeout_s=timeout_s)
        if rc != 0:
            raise NodeDied(f"excitation failed with status {rc}:\n{group.tail(exc)}")
    if not (bag / "metadata.yaml").exists():
        raise NodeDied(f"the recorder did not close {bag}")
    return bag
