"""Stage 1 of learning: bags in, NARX rows out (read, recovered, checked complete, the row rules, subsampled).
No ROS."""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from symrl_learning.core.narx import NarxData, build_dataset, split_episodes
from symrl_learning.io.bags import is_incomplete, read_custom_data, read_measurements, recover_bag
from symrl_learning.io.learn_config import LearnConfig
from symrl_learning.pipeline.lags import choose_layout
from symrl_learning.pipeline.stages import LearnError, stage_seed

log = logging.getLogger(__name__)


def read_bag(bag, cfg: LearnConfig, workdir: Path, i: int = 0):
    """The episodes of one bag (checked against the config), and what learn reports of it.

    A bag its recorder did not close (killed, a power cut) is recovered into
    ``workdir`` up to its last flush (io.bags.recover_bag), with a warning.
    """
    source, recovered = bag, None
    if is_incomplete(bag):
        source = Path(workdir) / f"recovered_{i}"
        recovered = recover_bag(bag, source)
        log.warning(f"{bag} is incomplete (its recorder did not close it): recovered "
            f"{sum(recovered.values())} messages up to its last flush ({recovered}); "
            "`recover BAG --out NEW` writes it as a complete bag")
    meas = read_measurements(source, cfg.topic)
    custom = {k: v for k, v in read_custom_data(source).items() if not k.startswith("recovered_")}
    if tuple(meas.names) != cfg.layout.outputs:
        raise LearnError(
            f"{bag} {cfg.topic}: outputs {list(meas.names)} do not fit the config's layout "
            f"{list(cfg.layout.outputs)} ({cfg.source})"
        )
    if custom.get("plant") and custom["plant"] != cfg.plant:
        raise LearnError(f"{bag}: recorded from plant {custom['plant']!r}, the config is for {cfg.plant!r}")
    eps = split_episodes(meas.step, meas.y, meas.u_applied, f"{bag} {cfg.topic}")
    info = {"bag": str(bag), "samples": len(meas), "episodes": len(eps), "custom_data": custom,
            "complete": check_episodes(bag, eps, custom.get("episode_samples")) if recovered is None
            else False, "recovered_messages": recovered}
    return eps, info


def model_data(episodes, cfg: LearnConfig, min_rows: int | None = None) -> tuple[NarxData, dict]:
    """The NARX rows of episodes with the model.domain rules applied; what the rules left out."""
    min_rows = cfg.min_rows if min_rows is None else min_rows
    data = build_dataset(episodes, cfg.layout, min_rows)
    keep, excluded = cfg.rows.model_rows(cfg.layout, data)
    if not keep.all():
        log.info(f"model rows: {int(keep.sum())} of {len(data)} kept ("
            + ", ".join(f"{rule}: {n} left out" for rule, n in excluded.items()) + ")")
        data = data.subset(np.flatnonzero(keep))
        if len(data) < min_rows:
            raise LearnError(f"{len(data)} NARX rows are left after the model's row rules {excluded}; "
                             f"at least {min_rows} needed ({cfg.source})")
    return data, excluded


@dataclass
class Loaded:
    """What ``load_data`` read: the rows to learn from and where they came from."""

    data: NarxData  # the NARX rows, the model rules applied, then ``subsample``d
    info: list[dict]  # per bag
    excluded: dict  # rows each model rule left out
    cfg: LearnConfig  # with its layout chosen from the data when its lags are ``auto``
    lag_table: list | None  # that choice (pipeline/lags.py); None: the layout as written
    full: NarxData  # the rows before ``subsample``: free runs need consecutive rows
    picked: np.ndarray  # row i of ``data`` is row picked[i] of ``full``


def load_data(bags, cfg: LearnConfig, workdir: Path) -> Loaded:
    """The NARX rows of the bags, the model.domain rules applied (then ``subsample``)."""
    episodes, info = [], []
    for i, bag in enumerate(bags):
        eps, bag_info = read_bag(bag, cfg, workdir, i)
        episodes += eps
        info.append(bag_info)
    lag_table = None
    if cfg.lag_search:  # each candidate on as many rows as the model will be fitted on (subsample)
        def rows_of(lay):
            rows = model_data(episodes, replace(cfg, layout=lay))[0]
            return rows.subset(subsample_rows(cfg, len(rows)))

        cfg, lag_table = choose_layout(cfg, rows_of)
        for row in lag_table:
            figs = ", ".join(f"{o} {e:.3e}" for o, e in row["val_rmse"].items()) if "val_rmse" in row else row["error"]
            log.info(f"lags ny {row['ny']} nu {row['nu']} ({row['regressors']} regressors): least-squares val RMSE "
                f"{figs}" + ("  <- chosen" if row.get("chosen") else ""))
    full, excluded = model_data(episodes, cfg)
    picked = subsample_rows(cfg, len(full))
    return Loaded(full.subset(picked), info, excluded, cfg, lag_table, full, picked)


def subsample_rows(cfg: LearnConfig, n: int) -> np.ndarray:
    """The rows ``subsample`` keeps of n (all of them without one): seeded, sorted."""
    if cfg.subsample is None or cfg.subsample >= n:
        return np.arange(n)
    rng = np.random.default_rng(stage_seed(cfg.seed, 0))
    return np.sort(rng.choice(n, cfg.subsample, replace=False))


def check_episodes(bag, episodes, expected: str | None) -> bool | None:
    """Whether a bag holds every sample its protocol gave (custom_data ``episode_samples``); warns if not.

    The plant's own first samples before the protocol's first reset may come first
    (an episode or two of a sample or so); they are not the protocol's. None: the bag
    does not say what to expect.
    """
    if not expected:
        return None
    want = [int(n) for n in expected.split(",")]
    got = [len(e.y) for e in episodes]
    got = got[len(got) - len(want):] if len(got) >= len(want) and all(n <= 2 for n in got[:len(got) - len(want)]) \
        else got
    if got == want:
        return True
    short = [(i, g, w) for i, (g, w) in enumerate(zip(got, want)) if g != w]
    where = (f"episode {short[0][0]} has {short[0][1]} samples, the protocol gave {short[0][2]}" if short
             else f"{len(got)} episodes, the protocol has {len(want)}")
    log.warning(f"{bag}: incomplete recording: {sum(got)} of {sum(want)} samples ({where}); "
        "learning from what it holds")
    return False


