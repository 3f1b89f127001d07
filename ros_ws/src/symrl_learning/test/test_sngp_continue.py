"""A search continued in another process: a state's structure, written as JSON and read back, continues
exactly as the state kept in memory does, and a document that is not a population is refused by field."""

import copy
import json

import numpy as np
import pytest

from symrl_learning.sngp import ARM_SET, fit_runs
from symrl_learning.sngp.engine import SearchState
from symrl_learning.sngp.features import normalized_weights
from symrl_learning.sngp.search import Search

SEARCH = Search(population_size=60, n_generations=300, epoch_length=100, n_head=10, function_set=ARM_SET)
NAMES = ("a", "b")


def rows(seed, n=80):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, size=(n, 2))
    return X, np.sin(X[:, 0]) * X[:, 1] + np.cos(2 * X[:, 1]), normalized_weights(n, None)


def first_search():
    X, y, w = rows(1)
    state, _ = SEARCH.fit(X, y, w, 7, NAMES)
    return state


def test_a_state_read_back_continues_as_the_state_kept_in_memory():
    kept = first_search()
    doc = json.loads(json.dumps(kept.structure()))  # through the file format's own types
    X2, y2, w2 = rows(2)  # a relearn: other rows
    state_a, model_a = SEARCH.fit(X2, y2, w2, 7, NAMES, kept)
    loaded = SearchState.from_structure(doc, X2)
    loaded.pop.check_invariants()
    state_b, model_b = SEARCH.fit(X2, y2, w2, 7, NAMES, loaded)
    assert model_b.text() == model_a.text() and model_b.coef == model_a.coef
    assert state_b.epochs_done == state_a.epochs_done == 6  # 3 epochs, then 3 more
    assert state_b.structure() == state_a.structure()


def test_a_continued_search_starts_from_its_population_not_afresh():
    doc = first_search().structure()
    X2, y2, w2 = rows(2)
    no_more = Search(**{**SEARCH.__dict__, "n_generations": 0})
    _, fresh = no_more.fit(X2, y2, w2, 7, NAMES)  # a new random population, not searched
    _, carried = no_more.fit(X2, y2, w2, 7, NAMES, SearchState.from_structure(doc, X2))
    err = {name: float(np.sqrt(np.mean((m.predict(X2) - y2) ** 2))) for name, m in
           (("fresh", fresh), ("carried", carried))}
    assert err["carried"] < 0.5 * err["fresh"], err


def test_fit_runs_keeps_and_continues_every_run():
    X, y, _ = rows(1)
    X2, y2, _ = rows(2)
    params = dict(population_size=60, n_generations=200, epoch_length=100, n_head=10, function_set=ARM_SET)
    first = fit_runs(X, y, X, y, n_runs=3, seed=4, keep_state=True, **params)
    assert len(first.states) == 3 and all(m.n_epochs_done_ == 2 for m in first.models)
    start = [first.states[0], None, first.states[2]]  # run 1 starts afresh
    again = fit_runs(X2, y2, X2, y2, n_runs=3, seed=4, start=start, keep_state=True, **params)
    assert [m.n_epochs_done_ for m in again.models] == [4, 2, 4]
    two = fit_runs(X2, y2, X2, y2, n_runs=3, seed=4, start=start, n_jobs=2, **params)
    assert [m.expression_ for m in two.models] == [m.expression_ for m in again.models]
    with pytest.raises(ValueError, match="2 states for 3 runs"):
        fit_runs(X2, y2, X2, y2, n_runs=3, seed=4, start=start[:2], **params)


def broken(edit):
    doc = first_search().structure()
    edit(doc["population"])
    return doc


@pytest.mark.parametrize("edit, message", [
    (lambda p: p["nodes"][0].__setitem__(1, 10_000), r"nodes\[0\]: operands .* below the node"),
    (lambda p: p["functions"].__setitem__(0, "exec"), "unknown function 'exec'"),
    (lambda p: p["constants"].__setitem__(0, float("nan")), r"population.constants: nan"),
    (lambda p: p["transformed"][1].pop(), r"population.transformed\[1\]: 3 numbers expected, got 2"),
    (lambda p: p["constants"].__setitem__(1, 10 ** 400), r"population.constants: 1000.* is not a finite number"),
    (lambda p: p["xscale"].__setitem__(0, 0.0), "xscale: 0.0 is not a finite positive number"),
    (lambda p: p.__setitem__("layout", [2, 10, 10, 28]), "population.layout: five counts"),
    (lambda p: p.__setitem__("max_depth", 2), r"depth \d over max_depth 2"),
    (lambda p: p.pop("nodes"), r"missing \['nodes'\]"),
])
def test_a_document_that_is_not_a_population_is_refused_by_field(edit, message):
    X, _, _ = rows(1)
    with pytest.raises(ValueError, match=message):
        SearchState.from_structure(broken(edit), X)


def test_bad_counters_are_refused():
    X, _, _ = rows(1)
    doc = copy.deepcopy(first_search().structure())
    doc["epochs_done"] = -1
    with pytest.raises(ValueError, match="epochs_done must be an integer >= 0"):
        SearchState.from_structure(doc, X)
