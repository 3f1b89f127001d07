"""Artifact files of the learner: ``model.json`` (format ``symrl.model/1``).

A model file holds the NARX regressor layout, one fitted symbolic expression
per output, validation figures and free-form provenance::

    {"format": "symrl.model/1",
     "layout": {"outputs": ["alpha"], "ny": 2, "nu": 2,
                "regressors": ["alpha[k]", "alpha[k-1]", "u[k-1]"], "input": "u[k]"},
     "models": {"alpha": {<SNGPRegressor.to_dict()>, "val_rmse": 0.0044,
                          "train_rmse": ..., "run_rmses": [...]}},
     "provenance": {...}}

Model input columns: the regressors in ``layout.regressors`` order, then the
input u[k]. Regressor order: for each output in ``outputs`` order its ny lags
(y[k], y[k-1], ...), then u[k-1] .. u[k-nu+1]. In expression text, x<i> is
input column i; each model's ``variables`` lists the column names and must
equal regressors + [input].

Loading never evaluates code: expressions go through the whitelisting parser
of sngp.expression, JSON NaN/Infinity and duplicate keys are refused, and any
problem raises ``ArtifactError`` (a ValueError) naming the file and the field.
Writing is atomic (temporary file, fsync, os.replace), so a reader sees the
old file or the new one, never a torn one.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from dataclasses import dataclass, field

import numpy as np

from .narx import regressor_names
from .sngp.model import ModelDictError
from .sngp.regressor import SNGPRegressor

MODEL_FORMAT = "symrl.model/1"
MAX_FILE_BYTES = 64 * 1024 * 1024

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_INPUT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\[k\]\Z")


class ArtifactError(ValueError):
    """An artifact file is unreadable or malformed; names the file and the field."""

    def __init__(self, path, field: str, problem: str):
        super().__init__(f"{path}: {field}: {problem}")
        self.path = str(path)
        self.field = field
        self.problem = problem


@dataclass(frozen=True)
class ModelLayout:
    """Which columns a model takes: regressors xi_k in order, then the input u_k."""

    outputs: tuple[str, ...]
    ny: int
    nu: int
    regressors: tuple[str, ...]
    input: str = "u[k]"

    def __post_init__(self):
        problem = _layout_problem(self.outputs, self.ny, self.nu, self.regressors, self.input)
        if problem:
            raise ValueError(f"layout {problem[0]}: {problem[1]}")

    @classmethod
    def narx(cls, outputs, ny: int, nu: int, input_name: str = "u") -> "ModelLayout":
        outputs = tuple(outputs)
        return cls(outputs, ny, nu, tuple(regressor_names(outputs, ny, nu, input_name)), f"{input_name}[k]")

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the model input columns: regressors, then the input."""
        return self.regressors + (self.input,)

    def to_dict(self) -> dict:
        return {"outputs": list(self.outputs), "ny": self.ny, "nu": self.nu,
                "regressors": list(self.regressors), "input": self.input}


def _layout_problem(outputs, ny, nu, regressors, input_name):
    """(field, problem) for an inconsistent layout, or None."""
    if not isinstance(outputs, (list, tuple)) or not outputs:
        return "outputs", "must be a non-empty list of names"
    for i, o in enumerate(outputs):
        if not isinstance(o, str) or not _NAME.match(o):
            return f"outputs[{i}]", f"must be an identifier, got {o!r}"
    if len(set(outputs)) != len(outputs):
        return "outputs", "names must be unique"
    for key, v in (("ny", ny), ("nu", nu)):
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 1000:
            return key, f"must be an integer in 1..1000, got {v!r}"
    if not isinstance(input_name, str) or not _INPUT.match(input_name):
        return "input", f"must look like 'u[k]', got {input_name!r}"
    if not isinstance(regressors, (list, tuple)) or not all(isinstance(r, str) for r in regressors):
        return "regressors", "must be a list of names"
    expected = regressor_names(outputs, ny, nu, _INPUT.match(input_name).group(1))
    if list(regressors) != expected:
        return "regressors", f"must be {expected} for these outputs, ny and nu (got {list(regressors)})"
    return None


@dataclass
class SymbolicModel:
    """One symbolic expression per output over the layout's columns."""

    layout: ModelLayout
    models: dict[str, SNGPRegressor]
    metrics: dict[str, dict] = field(default_factory=dict)  # per output: val_rmse, train_rmse, run_rmses
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        if set(self.models) != set(self.layout.outputs):
            raise ValueError(f"models for {sorted(self.models)} but outputs {list(self.layout.outputs)}")

    @property
    def n_inputs(self) -> int:
        return len(self.layout.columns)

    def predict(self, X) -> np.ndarray:
        """Next outputs, (n, n_outputs) in layout.outputs order, from rows [xi_k, u_k]."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            X = X[None, :]
        return np.column_stack([self.models[o].predict(X) for o in self.layout.outputs])

    def predict_output(self, name: str, X) -> np.ndarray:
        return self.models[name].predict(np.atleast_2d(np.asarray(X, dtype=float)))


# ------------------------------------------------------------------- writing


def _json_float_list(values, what):
    out = [float(v) for v in values]
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} must be finite")
    return out


def model_to_dict(model: SymbolicModel) -> dict:
    models = {}
    for name in model.layout.outputs:
        reg = model.models[name]
        d = reg.to_dict()
        if d["variables"] != list(model.layout.columns):
            raise ValueError(f"model {name!r} has variables {d['variables']}, layout columns are "
                             f"{list(model.layout.columns)}")
        m = dict(model.metrics.get(name, {}))
        for key in ("val_rmse", "train_rmse"):
            if key in m and m[key] is not None:
                d[key] = _json_float_list([m[key]], f"{name}.{key}")[0]
        if m.get("run_rmses") is not None:
            d["run_rmses"] = _json_float_list(m["run_rmses"], f"{name}.run_rmses")
        models[name] = d
    return {"format": MODEL_FORMAT, "layout": model.layout.to_dict(), "models": models,
            "provenance": model.provenance}


def write_json_atomic(path, data):
    """Write data as JSON to path atomically (tmp file in the same folder, fsync, replace)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def save_model(path, model: SymbolicModel):
    """Write ``model`` to ``path`` as symrl.model/1 JSON, atomically."""
    write_json_atomic(path, model_to_dict(model))


# ------------------------------------------------------------------- reading


def _refuse_constant(name):
    raise ValueError(f"{name} is not a JSON number")


def _no_duplicates(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def read_json(path) -> object:
    """Strict JSON of a file: no NaN/Infinity, no duplicate keys, bounded size."""
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ArtifactError(path, "<file>", f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ArtifactError(path, "<file>", f"larger than {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
        return json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=_no_duplicates)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ArtifactError(path, "<json>", f"not valid JSON: {exc}") from None


def model_from_dict(data, path="<dict>") -> SymbolicModel:
    """A SymbolicModel from parsed symrl.model/1 data; ArtifactError names the bad field."""
    if not isinstance(data, dict):
        raise ArtifactError(path, "<top>", "must be a JSON object")
    fmt = data.get("format")
    if fmt != MODEL_FORMAT:
        raise ArtifactError(path, "format", f"expected {MODEL_FORMAT!r}, got {fmt!r}")
    lay = data.get("layout")
    if not isinstance(lay, dict):
        raise ArtifactError(path, "layout", "missing or not an object")
    for key in ("outputs", "ny", "nu", "regressors", "input"):
        if key not in lay:
            raise ArtifactError(path, f"layout.{key}", "missing")
    problem = _layout_problem(lay["outputs"], lay["ny"], lay["nu"], lay["regressors"], lay["input"])
    if problem:
        raise ArtifactError(path, f"layout.{problem[0]}", problem[1])
    layout = ModelLayout(tuple(lay["outputs"]), lay["ny"], lay["nu"], tuple(lay["regressors"]), lay["input"])
    models_d = data.get("models")
    if not isinstance(models_d, dict):
        raise ArtifactError(path, "models", "missing or not an object")
    if set(models_d) != set(layout.outputs):
        raise ArtifactError(path, "models", f"must have exactly the outputs {list(layout.outputs)}, "
                                            f"got {sorted(models_d)}")
    models, metrics = {}, {}
    for name in layout.outputs:
        where = f"models.{name}"
        d = models_d[name]
        try:
            reg = SNGPRegressor.from_dict(d)
        except ModelDictError as exc:
            raise ArtifactError(path, f"{where}.{exc.field}", exc.problem) from None
        if list(reg.variables_) != list(layout.columns):
            raise ArtifactError(path, f"{where}.variables",
                                f"must be {list(layout.columns)} (the layout's regressors then input)")
        metrics[name] = _metrics(d, path, where)
        models[name] = reg
    prov = data.get("provenance", {})
    if not isinstance(prov, dict):
        raise ArtifactError(path, "provenance", "must be an object")
    return SymbolicModel(layout, models, metrics, prov)


def _metrics(d, path, where) -> dict:
    out = {}
    for key in ("val_rmse", "train_rmse"):
        if key in d:
            v = d[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ArtifactError(path, f"{where}.{key}", f"must be a finite number >= 0, got {v!r}")
            out[key] = float(v)
    if "val_rmse" not in out:
        raise ArtifactError(path, f"{where}.val_rmse", "missing")
    if "run_rmses" in d:
        v = d["run_rmses"]
        if not isinstance(v, list) or not all(
                not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in v):
            raise ArtifactError(path, f"{where}.run_rmses", "must be a list of finite numbers")
        out["run_rmses"] = [float(x) for x in v]
    return out


def load_model(path) -> SymbolicModel:
    """Read a symrl.model/1 file; ArtifactError (a ValueError) if it is not one."""
    return model_from_dict(read_json(path), path)


# ------------------------------------------------------------- policy files


def load_policy(path):
    """``policy.json`` (symrl.policy/1) as a LoadedPolicy: see policy_file.py.

    Here so that DESIGN.md's ``from symrl_learning.artifacts import load_policy``
    works; imported lazily because policy_file builds on this module.
    """
    from .policy_file import load_policy as _load_policy

    return _load_policy(path)
