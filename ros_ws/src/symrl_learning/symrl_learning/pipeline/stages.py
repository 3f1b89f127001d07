"""What every stage of the learning pipeline shares: its error and its seeds. No ROS."""

from __future__ import annotations

import numpy as np


class LearnError(ValueError):
    """Learning cannot go on: the data or the config do not allow it (the message says why)."""


def stage_seed(seed: int, stage: int) -> int:
    """The seed of one stage of a learn run (0: subsampling, 1 + i: output i's model runs, 100 + r: value
    iteration run r), derived from the config's seed."""
    return int(np.random.SeedSequence([seed, stage]).generate_state(1, np.uint32)[0])
