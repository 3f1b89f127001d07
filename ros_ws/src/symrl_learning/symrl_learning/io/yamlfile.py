"""YAML documents (configs, protocols): read safely, errors that name the file. No ROS.

PyYAML speaks YAML 1.1, where ``on``, ``off``, ``yes``, ``no``, ``y`` and ``n``
(any case) are booleans: the key of ``{on: current}`` would be read as True.
The loader here is PyYAML's safe loader (no tags that construct objects, so no
code runs) with YAML 1.2's core-schema booleans: only true and false (True,
TRUE, False, FALSE). Those words stay the words they are, keys and values
alike; a field that wants a boolean and gets one is refused by its format's
checks (``bool_fix`` says how). A key given twice in one mapping is refused
(PyYAML would keep the last silently). An integer no double holds reads as
+-inf, for the field checks to refuse (symrl_common/numbers.py).
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from symrl_common.numbers import int_or_inf

_BOOL_TAG = "tag:yaml.org,2002:bool"
# The words YAML 1.1 reads as booleans and YAML 1.2 (and this reader) as strings.
YAML11_BOOL_WORDS = frozenset({"on", "off", "yes", "no", "y", "n"})


class CoreSchemaLoader(yaml.SafeLoader):
    """yaml.SafeLoader whose booleans are YAML 1.2's core schema: true/false only; duplicate keys refused."""

    def construct_mapping(self, node, deep=False):
        # PyYAML keeps the last of two equal keys, so a second `model:` would silently replace the first.
        # (YAML says keys are unique; merge keys `<<` may still be overridden, as YAML allows.)
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:
                    continue  # unhashable: the safe constructor refuses it itself
                if duplicate:
                    raise yaml.constructor.ConstructorError("while constructing a mapping", node.start_mark,
                                                            f"found duplicate key {key!r}", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep)


# The resolvers are a class attribute shared with SafeLoader: give the subclass its own copy
# without the YAML 1.1 bool rule, then add the core schema's.
CoreSchemaLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != _BOOL_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
CoreSchemaLoader.add_implicit_resolver(_BOOL_TAG, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                                       list("tTfF"))
# An integer no double holds is +-inf, as in read_json (symrl_common/numbers.py).
CoreSchemaLoader.add_constructor("tag:yaml.org,2002:int",
                                 lambda loader, node: int_or_inf(loader.construct_yaml_int(node)))


def load_yaml_text(text: str):
    """The document of YAML text, read with the core schema's booleans (no code runs)."""
    return yaml.load(text, Loader=CoreSchemaLoader)  # noqa: S506 - a SafeLoader subclass


def bool_fix(value) -> str:
    """The fix to name when a boolean field got ``value``: YAML 1.1's words get a word of their own."""
    if isinstance(value, str) and value.lower() in YAML11_BOOL_WORDS:
        return f"use true or false ({value!r} is a word here, not a boolean as in YAML 1.1)"
    return "use true or false"


def _where_and_why(err: yaml.YAMLError) -> str:
    """PyYAML's error on one line, at the file's line and column (its own text names "<unicode string>")."""
    mark, problem = getattr(err, "problem_mark", None), getattr(err, "problem", None)
    if isinstance(err, yaml.reader.ReaderError):  # a character YAML does not allow, found before parsing
        return f"character {err.position + 1}: {err.reason} ({err.character!r})"
    if mark is None or problem is None:
        return " ".join(str(err).split())
    return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"


def read_yaml(path, error: type[Exception], what: str):
    """The document of a YAML file (core-schema booleans, no code runs); ``error`` names the file and why not."""
    path = Path(path)
    try:
        return load_yaml_text(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise error(f"{path}: cannot read {what}: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise error(f"{path}: cannot read {what}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    except yaml.YAMLError as err:
        raise error(f"{path}: not valid YAML: {_where_and_why(err)}") from None
    except RecursionError:
        raise error(f"{path}: not valid YAML: nested too deeply") from None
