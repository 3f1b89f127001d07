"""``populations.json`` (format ``symrl.populations/1``): SNGP's search states, kept between relearns. No ROS.

The online learner relearns in a fresh process after every batch. So that each
relearn's model runs continue from the last one's populations (instead of
starting afresh), the relearn writes them here::

    {"format": "symrl.populations/1",
     "search": {<the Search settings they were made with>},
     "outputs": {"alpha": [<SearchState.structure() of run 0>, <run 1>, ...]},
     "provenance": {...}}

A state is the node array without data (sngp/population.py, ``structure``):
function names, operand indices, constants and coefficients. Reading never
evaluates code: JSON with NaN, Infinity and duplicate keys refused
(jsonfile.py), every state checked field by field (``SearchState.check_structure``), and
any problem an ``ArtifactError`` naming the file and the field. Writing is
atomic.
"""

from __future__ import annotations

from dataclasses import asdict

from symrl_learning.io.jsonfile import ArtifactError, read_json, write_json_atomic
from symrl_learning.sngp.engine import SearchState
from symrl_learning.sngp.search import Search

POPULATIONS_FORMAT = "symrl.populations/1"


def search_settings(search: Search) -> dict:
    """The settings of a search as JSON values (tuples as lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(search).items()}


# The settings that shape a population (its node array and functions): a population made with other
# values of these cannot be continued by this search. Budgets (generations, epochs) may differ.
STRUCTURAL = ("population_size", "n_head", "n_constants", "n_transformed", "function_set", "max_depth")


def differing_settings(saved: dict, search: Search) -> list[str]:
    """The structural settings in which ``saved`` (a file's "search") differs from ``search``."""
    now = search_settings(search)
    return [k for k in STRUCTURAL if saved.get(k) != now[k]]


def save_populations(path, search: Search, outputs: dict[str, list[dict]], provenance: dict | None = None) -> None:
    write_json_atomic(path, {"format": POPULATIONS_FORMAT, "search": search_settings(search),
                             "outputs": outputs, "provenance": provenance or {}})


def load_populations(path) -> tuple[dict, dict[str, list[dict]]]:
    """(search settings, {output: [state structure per run]}) of a populations file, every state checked."""
    doc = read_json(path)
    if not isinstance(doc, dict):
        raise ArtifactError(path, "<root>", "expected a JSON object")
    if doc.get("format") != POPULATIONS_FORMAT:
        raise ArtifactError(path, "format", f"expected {POPULATIONS_FORMAT!r}, got {doc.get('format')!r}")
    if not isinstance(doc.get("search"), dict):
        raise ArtifactError(path, "search", "expected the search settings (an object)")
    outputs = doc.get("outputs")
    if not isinstance(outputs, dict) or not outputs:
        raise ArtifactError(path, "outputs", "expected an object of output name -> list of states")
    for name, states in outputs.items():
        if not isinstance(states, list) or not states:
            raise ArtifactError(path, f"outputs.{name}", "expected a non-empty list of states")
        for r, state in enumerate(states):
            try:
                SearchState.check_structure(state)
            except ValueError as err:
                raise ArtifactError(path, f"outputs.{name}[{r}]", str(err)) from None
    return doc["search"], outputs
