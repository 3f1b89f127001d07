"""YAML documents (configs, protocols): read safely, errors that name the file. No ROS."""

from __future__ import annotations

from pathlib import Path

import yaml


def read_yaml(path, error: type[Exception], what: str):
    """The document of a YAML file (``yaml.safe_load``: no code runs); ``error`` names the file and why not."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise error(f"{path}: cannot read {what}: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise error(f"{path}: not valid YAML: {err}") from None
