"""Population invariants: DAG order, depth limit, and the incremental evaluation cache."""

import random

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from symrl_learning.sngp.engine import SearchState, climb, derived_random
from symrl_learning.sngp.expression import evaluate
from symrl_learning.sngp.features import FeaturePool, normalized_weights
from symrl_learning.sngp.functions import FUNCTIONS, resolve_function_set
from symrl_learning.sngp.population import FUNC, Layout, Population

ALL = tuple(FUNCTIONS)


def evaluate_all(pop):
    for i in range(pop.layout.size):
        pop.evaluate(i)


def make_population(seed, max_depth=4, size=40, n_vars=3, n_rows=16, functions=ALL):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n_rows, n_vars)) * 3
    layout = Layout.for_size(size, n_vars, n_head=6, n_constants=3, n_transformed=3)
    pop = Population(layout, resolve_function_set(functions), max_depth, X, random.Random(seed))
    return pop, X


def snapshot(pop):
    return (list(pop.fn), list(pop.a), list(pop.b), [list(c) if isinstance(c, list) else c for c in pop.cval],
            list(pop.depth), [sorted(d) for d in pop.deps])


def assert_cache_matches_full(pop):
    full = pop.full_outputs()
    for i in range(pop.layout.size):
        if not pop.dirty[i]:
            assert np.array_equal(pop.vals[i], full[i]), f"node {i}: cached output differs from re-evaluation"


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), max_depth=st.integers(2, 7),
       decisions=st.lists(st.booleans(), min_size=1, max_size=60))
def test_mutations_keep_dag_order_depth_limit_and_cache(seed, max_depth, decisions):
    pop, _ = make_population(seed, max_depth=max_depth)
    pop.check_invariants()
    evaluate_all(pop)
    rng = random.Random(seed)
    for keep in decisions:
        before = snapshot(pop)
        vals_before = list(pop.vals)
        dirty_before = list(pop.dirty)
        pop.begin()
        heads = pop.mutate(rng, 0.5)
        # Evaluate what the engine would (the dirty heads), plus a random extra node.
        for h in heads or []:
            pop.evaluate(h)
        pop.evaluate(rng.randrange(pop.layout.size))
        pop.check_invariants()
        if keep:
            pop.commit()
        else:
            pop.revert()
            assert snapshot(pop) == before, "revert did not restore the structure"
            assert all(a is b for a, b in zip(pop.vals, vals_before)), "revert did not restore the cache"
            assert pop.dirty == dirty_before
        pop.check_invariants()
        assert_cache_matches_full(pop)
    evaluate_all(pop)
    assert_cache_matches_full(pop)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), max_depth=st.integers(2, 7))
def test_every_node_is_an_expression_within_the_depth_limit(seed, max_depth):
    pop, X = make_population(seed, max_depth=max_depth)
    rng = random.Random(seed + 1)
    for _ in range(30):
        pop.begin()
        pop.mutate(rng, 0.5)
        pop.commit()
    evaluate_all(pop)
    memo = {}
    for i in range(pop.layout.size):
        expr = pop.to_expression(i, memo)
        # The tree of node i has at most the node's depth (affine terminals add their own levels).
        if pop.kind[i] == FUNC:
            assert pop.depth[i] <= max_depth
        np.testing.assert_allclose(evaluate(expr, X), pop.vals[i], rtol=1e-12, atol=1e-12)


def test_climb_keeps_cache_consistent_and_never_worsens():
    pop, X = make_population(3, max_depth=5, size=60, n_rows=40, functions=("+", "-", "*", "sin"))
    y = np.sin(X[:, 0]) * X[:, 1] + 0.3 * X[:, 2] ** 2
    pool = FeaturePool(X, y, normalized_weights(len(y), None), 6, 4, True)
    state = SearchState(pop, pool)
    state.rebuild_pool()
    history = [state.rss]
    for k in range(10):
        climb(state, 50, derived_random(3, k), 0.5)
        history.append(state.rss)
        pop.check_invariants()
        assert_cache_matches_full(pop)
        # The pool always describes the current head outputs.
        fresh = FeaturePool(X, y, normalized_weights(len(y), None), 6, 4, True)
        hs = pop.layout.head_start
        for h in range(hs, pop.layout.size):
            pop.evaluate(h)
        fresh.update_all([pop.vals[h] for h in range(hs, pop.layout.size)])
        np.testing.assert_allclose(fresh.G, pool.G, rtol=1e-9, atol=1e-12)
        assert abs(fresh.select()[0] - state.rss) <= 1e-9 * max(state.rss, 1e-300) + 1e-15
    assert all(b <= a for a, b in zip(history, history[1:])), history


def test_layout_refuses_impossible_sizes():
    import pytest

    with pytest.raises(ValueError, match="cannot hold"):
        Layout.for_size(20, 5, n_head=10, n_constants=5, n_transformed=5)
