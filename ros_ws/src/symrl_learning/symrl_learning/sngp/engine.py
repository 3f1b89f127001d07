"""The SNGP search: a (1+1) hill climber over the node array, run in epochs.

A generation is one mutation (successor re-pointing or function change for a
function node, Gaussian noise for a constant or a transformed variable's
coefficient). It is kept when the model's training error does not grow, and
undone otherwise; equal error is kept, so neutral changes drift freely.

Epochs: each epoch starts ``n_climbs`` independent climbs from the best
population so far, each with its own random stream, and the best of them goes
on (ties: the lower thread). The climbs of an epoch run one after another in
this process: the result is the same whatever machine runs it. After each
climb, a local search of ``ltv_iterations`` steps tunes the coefficients of
the transformed variables that the current features use.

Random streams are derived from (seed, epoch, thread) only, so a run is
reproducible from its seed.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import numpy as np

from .features import FeaturePool
from .population import LTV, Population, check_structure


def derived_random(seed: int, *path: int) -> random.Random:
    """A Python RNG seeded from (seed, *path) through numpy's SeedSequence."""
    words = np.random.SeedSequence([int(seed) & 0xFFFFFFFFFFFFFFFF, *path]).generate_state(2, np.uint64)
    return random.Random(int(words[0]) << 64 | int(words[1]))


@dataclass
class SearchState:
    """One population, its feature pool on the same rows, and the current fitness."""

    pop: Population
    pool: FeaturePool | None  # None in a state read back (from_structure) until a search builds it
    rss: float = float("inf")
    chosen: list[int] = field(default_factory=list)
    epochs_done: int = 0
    generations_done: int = 0
    accepted: int = 0

    def copy(self) -> "SearchState":
        return SearchState(self.pop.copy(), self.pool.copy(), self.rss, list(self.chosen),
                           self.epochs_done, self.generations_done, self.accepted)

    COUNTERS = ("epochs_done", "generations_done", "accepted")

    def structure(self) -> dict:
        """What a search in another process continues from: the population (``Population.structure``)
        and the counters; the epoch counter seeds the next epochs' random streams, so a continued run
        draws new ones."""
        return {"population": self.pop.structure(), **{k: int(getattr(self, k)) for k in self.COUNTERS}}

    @classmethod
    def check_structure(cls, doc) -> None:
        """ValueError naming the field when ``doc`` is not a ``structure()`` (it may come from a file)."""
        if not isinstance(doc, dict) or "population" not in doc:
            raise ValueError("a search state must be a mapping with a 'population'")
        for k in cls.COUNTERS:
            v = doc.get(k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"search state: {k} must be an integer >= 0, got {v!r}")
        check_structure(doc["population"])

    @classmethod
    def from_structure(cls, doc: dict, X: np.ndarray) -> "SearchState":
        """A state rebuilt from ``structure()`` on rows X, its feature pool left for ``Search.fit`` to
        build; ValueError naming the field when the document is not one."""
        cls.check_structure(doc)
        return cls(Population.from_structure(doc["population"], X), None, **{k: doc[k] for k in cls.COUNTERS})

    def rebuild_pool(self):
        """Evaluate every head node and recompute the pool and the fitness from scratch."""
        pop = self.pop
        hs = pop.layout.head_start
        for h in range(hs, pop.layout.size):
            pop.evaluate(h)
        self.pool.update_all([pop.vals[h] for h in range(hs, pop.layout.size)])
        self.rss, self.chosen = self.pool.select()

    def rmse(self) -> float:
        return float(np.sqrt(self.rss))

    def head_nodes(self) -> list[int]:
        hs = self.pop.layout.head_start
        return [hs + c for c in self.chosen]


def climb(state: SearchState, n_generations: int, rng: random.Random, const_sigma: float,
          nodes: list[int] | None = None):
    """n_generations mutate-evaluate-accept/revert steps on state (in place)."""
    pop, pool = state.pop, state.pool
    hs = pop.layout.head_start
    for _ in range(n_generations):
        pop.begin()
        node = None if nodes is None else nodes[rng.randrange(len(nodes))]
        heads = pop.mutate(rng, const_sigma, node)
        state.generations_done += 1
        if not heads:  # nothing changed, or no head sees the change: fitness is unchanged
            pop.commit()
            state.accepted += heads is not None
            continue
        for h in heads:
            pop.evaluate(h)
        idx = [h - hs for h in heads]
        saved = pool.save(idx)
        pool.update(idx, [pop.vals[h] for h in heads])
        rss, chosen = pool.select()
        if rss <= state.rss:
            pop.commit()
            state.rss, state.chosen = rss, chosen
            state.accepted += 1
        else:
            pop.revert()
            pool.restore(saved)


def used_transformed_variables(state: SearchState) -> list[int]:
    """The transformed-variable nodes under the current features."""
    pop = state.pop
    seen: set[int] = set()
    stack = state.head_nodes()
    while stack:
        i = stack.pop()
        if i in seen:
            continue
        seen.add(i)
        stack.extend(pop._active_ops(i))
    return sorted(i for i in seen if pop.kind[i] == LTV)


def run_epochs(state: SearchState, seed: int, n_epochs: int, epoch_length: int, n_climbs: int,
               const_sigma: float, ltv_iterations: int, early_stop_epochs: int | None = None,
               callback=None) -> SearchState:
    """Evolve for n_epochs epochs of epoch_length generations; the best state."""
    stale = 0
    for _ in range(n_epochs):
        e = state.epochs_done
        start_rss = state.rss
        best = None
        for t in range(n_climbs):
            # The last climb may work on ``state`` itself: the others copied it first.
            s = state if t == n_climbs - 1 else state.copy()
            climb(s, epoch_length, derived_random(seed, 1, e, t), const_sigma)
            if ltv_iterations > 0:
                nodes = used_transformed_variables(s)
                if nodes:
                    climb(s, ltv_iterations, derived_random(seed, 2, e, t), const_sigma, nodes)
            if best is None or s.rss < best.rss:
                best = s
        state = best
        state.epochs_done = e + 1
        if callback is not None:
            callback(state)
        stale = 0 if state.rss < start_rss else stale + 1
        if early_stop_epochs is not None and stale >= early_stop_epochs:
            break
    return state
