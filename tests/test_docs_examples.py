"""Every YAML example in the docs loads through the loader of the file it documents.

The docs' examples: fenced ```yaml blocks in README.md, every page under docs/ and the
packages' READMEs, and the inline examples of the learn config's field table
(docs/reference/learn-config.md, "The learn config ... field by field"): every backtick span there that
reads as a YAML mapping or list. A bracketed one (``{outputs: [alpha], ...}``)
is a whole value of its row's field; the bare ``key: value`` spans of a row
(``ny: auto``, ``max_lag: 4``) are settings together inside the mapping that
field holds (or, for a field that holds none, beside it: ``start: baseline``
in ``value.start_generations``'s row). Scalars
in the table (names, numbers, command-line flags) are prose, not examples.

How each is loaded:
- a block with ``format: symrl.learn/1`` or ``symrl.protocol/1``: as that file;
- a field's example, or a block of learn-config fields: placed over a valid
  learn config and loaded as one. It must load over at least one of the
  project's configs (the arm, the hopper, a plant of one's own: the docs do not
  always say which plant an example is for);
- ROS params files (``ros__parameters``) and launch files (a ``launch`` key)
  are another format with its own loader and tests: skipped by that rule.
"""

import copy
import re
from pathlib import Path

import pytest
import yaml

from symrl_learning.io.excitation_protocol import load_protocol
from symrl_learning.io.learn_config import ConfigError, load_config
from symrl_learning.io.yamlfile import load_yaml_text

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "ros_ws/src/symrl_learning/config"
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), *sorted(ROOT.glob("ros_ws/src/*/README.md"))]
LEARN_CONFIG_PAGE = ROOT / "docs/reference/learn-config.md"
OWN_PLANT_PAGE = ROOT / "docs/howto/own-plant.md"
TABLE_HEADING = "## The learn config (`symrl.learn/1`), field by field"


def _fenced_yaml(path):
    """(where, text) of each fenced yaml block of a Markdown file."""
    text = path.read_text(encoding="utf-8")
    for m in re.finditer(r"^```ya?ml[ \t]*\n(.*?)^```", text, flags=re.M | re.S):
        yield f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}", m.group(1)


def _table_examples(page):
    """(where, field, value, whole) of each mapping or list example in the learn config's field table."""
    lines = page.read_text(encoding="utf-8").splitlines()
    name = page.relative_to(ROOT)
    start, in_table = lines.index(TABLE_HEADING), False
    for number, line in enumerate(lines[start:], start + 1):
        if in_table and not line.startswith("|"):
            return  # the table's end
        in_table = line.startswith("|")
        if not line.startswith("| `"):
            continue
        cells = line.strip().strip("|").split(" | ")
        field, settings = re.search(r"`([^`]+)`", cells[0]).group(1), {}
        for span in re.findall(r"`([^`]+)`", " ".join(cells[1:])):
            try:
                value = load_yaml_text(span)
            except yaml.YAMLError:
                continue  # prose in backticks
            if span.lstrip()[:1] in "[{" and isinstance(value, (dict, list)):
                yield f"{name}:{number}", field, value, True
            elif isinstance(value, dict):
                settings.update(value)
        if settings:
            yield f"{name}:{number}", field, settings, False


def _is_another_format(doc) -> bool:
    return isinstance(doc, dict) and ("launch" in doc or "ros__parameters" in doc or any(
        isinstance(v, dict) and "ros__parameters" in v for v in doc.values()))


def _contexts():
    """Valid learn configs an example may be placed over: the arm's, the hopper's, the cart-pole's, a plant of
    one's own."""
    arm = load_yaml_text((CONFIG / "learn_arm.yaml").read_text())
    own = copy.deepcopy(arm)
    own.pop("physical_check")
    own["value"].pop("domain")
    own.update(name="my_pendulum", plant="my_pendulum", ts=0.05, input_limits=[-2.0, 2.0],
               layout={"outputs": ["theta"], "ny": 2, "nu": 2}, actions=[-2.0, -1.0, 0.0, 1.0, 2.0],
               reward={"type": "quadratic_tracking", "output": "theta", "reference": 3.14},
               selection={"initial_outputs": [[0.0]], "horizon": 10})
    return {"arm": arm, "hopper": load_yaml_text((CONFIG / "learn_hopper.yaml").read_text()),
            "cartpole": load_yaml_text((CONFIG / "learn_cartpole.yaml").read_text()), "own plant": own}


def _placed(base, field, value, whole=True):
    """``base`` with ``value`` at the dotted ``field``; not ``whole``: merged into the mapping there (or beside)."""
    doc = copy.deepcopy(base)
    *parents, last = field.split(".")
    at = doc
    for key in parents:
        at = at.setdefault(key, {})
    if whole:
        at[last] = value
    elif isinstance(at.get(last), dict):
        at[last].update(value)
    else:
        at.update(value)
    return doc


def _loads_over_a_context(fields: dict, tmp_path, whole=True) -> None:
    """Load ``fields`` (dotted names to values) over each context; fail naming every refusal if none loads."""
    refusals = []
    for name, base in _contexts().items():
        doc = base
        for field, value in fields.items():
            doc = _placed(doc, field, value, whole)
        path = tmp_path / f"{name.replace(' ', '_')}.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        try:
            load_config(path)
            return
        except ConfigError as err:
            refusals.append(str(err))
    pytest.fail(f"{fields} loads over none of the project's configs:\n" + "\n".join(refusals))


TABLE = list(_table_examples(LEARN_CONFIG_PAGE))
BLOCKS = [(where, text) for path in DOCS for where, text in _fenced_yaml(path)]


def test_the_table_gives_examples_including_the_reward_with_an_on_key():
    """The extraction finds the table's examples (so the test below checks them), the issue's one too."""
    fields = {field for _, field, _, _ in TABLE}
    assert {"layout", "reward", "model.bounds", "physical_check", "presets", "actions"} <= fields
    assert any(field == "reward" and value.get("on") == "current" for _, field, value, _ in TABLE)


@pytest.mark.parametrize("where, field, value, whole", TABLE, ids=[f"{w}:{f}" for w, f, _, _ in TABLE])
def test_each_example_of_the_learn_config_table_loads_at_its_field(where, field, value, whole, tmp_path):
    _loads_over_a_context({field: value}, tmp_path, whole)


def test_each_fenced_yaml_block_of_the_docs_loads_through_its_loader(tmp_path):
    for where, text in BLOCKS:
        doc = load_yaml_text(text)
        if _is_another_format(doc):
            continue  # a ROS params or launch file: their own loader and tests
        assert isinstance(doc, dict), f"{where}: a YAML example that is no mapping: {doc!r}"
        path = tmp_path / "example.yaml"
        path.write_text(text, encoding="utf-8")
        if doc.get("format") == "symrl.learn/1":
            load_config(path)
        elif doc.get("format") == "symrl.protocol/1":
            load_protocol(path)
        else:  # a fragment of a learn config: its top-level fields over a whole one
            _loads_over_a_context(doc, tmp_path)


def test_the_docs_pages_hold_their_examples():
    """The examples moved with the text: the learn config's table, the own-plant template, YAML blocks under docs/."""
    assert TABLE_HEADING in LEARN_CONFIG_PAGE.read_text(encoding="utf-8").splitlines()
    assert any(where.startswith("docs/") for where, _ in BLOCKS), "no YAML example under docs/"
    match = re.search(r"```python\n(# my_pendulum\.py:.*?)```", OWN_PLANT_PAGE.read_text(encoding="utf-8"), re.S)
    assert match, f"{OWN_PLANT_PAGE.relative_to(ROOT)} lacks the template node (# my_pendulum.py: ...)"
    compile(match.group(1), "my_pendulum.py", "exec")  # the template is whole Python
