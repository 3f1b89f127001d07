"""``model.json`` (format ``symrl.model/1``): the learner's process model. No ROS.

A model file holds the NARX regressor layout, one fitted symbolic expression
per output, validation figures and free-form provenance::

    {"format": "symrl.model/1",
     "layout": {"outputs": ["alpha"], "ny": 2, "nu": 2,
                "regressors": ["alpha[k]", "alpha[k-1]", "u[k-1]"], "input": "u[k]"},
     "models": {"alpha": {<SymbolicExpression.to_dict()>, "val_rmse": 0.0044,
                          "train_rmse": ..., "run_rmses": [...], "condition": 2828.4,
                          "readable": "1.882*alpha[k] - 0.8816*alpha[k-1] + ..."}},
     "provenance": {...}}

Model input columns: the regressors in ``layout.regressors`` order, then the
input u[k]. Regressor order: for each output in ``outputs`` order its ny lags
(y[k], y[k-1], ...), then u[k-1] .. u[k-nu+1]. In expression text, x<i> is
input column i; each model's ``variables`` lists the column names and must
equal regressors + [input]. ``condition`` is the condition number of the
model's centred, unit-spread regressors on the training rows
(``SymbolicExpression.condition``; null: linearly dependent there).

Loading never evaluates code: expressions go through the whitelisting parser
of sngp.expression, JSON NaN/Infinity and duplicate keys are refused
(jsonfile.py), and any problem raises ``ArtifactError`` (a ValueError) naming
the file and the field. Writing is atomic.
"""

from __future__ import annotations

import math

from symrl_common.numbers import is_finite_number
from symrl_learning.core.model import SymbolicModel
from symrl_learning.core.narx import LayoutError, NarxLayout
from symrl_learning.io.jsonfile import ArtifactError, read_json, write_json_atomic
from symrl_learning.sngp.model import ModelDictError, SymbolicExpression

MODEL_FORMAT = "symrl.model/1"


def _json_float_list(values, what):
    out = [float(v) for v in values]
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} must be finite")
    return out


def model_to_dict(model: SymbolicModel) -> dict:
    models = {}
    for name in model.layout.outputs:
        d = model.models[name].to_dict()
        if d["variables"] != list(model.layout.columns):
            raise ValueError(f"model {name!r} has variables {d['variables']}, layout columns are "
                             f"{list(model.layout.columns)}")
        m = dict(model.metrics.get(name, {}))
        for key in ("val_rmse", "train_rmse"):
            if key in m and m[key] is not None:
                d[key] = _json_float_list([m[key]], f"{name}.{key}")[0]
        if m.get("run_rmses") is not None:
            d["run_rmses"] = _json_float_list(m["run_rmses"], f"{name}.run_rmses")
        if "condition" in m:
            d["condition"] = None if m["condition"] is None else _json_float_list([m["condition"]],
                                                                                  f"{name}.condition")[0]
        if m.get("readable"):  # for people (report/expressions.py); never read back: loading uses the fields above
            d["readable"] = str(m["readable"])
        models[name] = d
    return {"format": MODEL_FORMAT, "layout": model.layout.to_dict(), "models": models,
            "provenance": model.provenance}


def save_model(path, model: SymbolicModel) -> None:
    """Write ``model`` to ``path`` as symrl.model/1 JSON, atomically."""
    write_json_atomic(path, model_to_dict(model))


def read_expression(d, path, where: str, variables) -> SymbolicExpression:
    """One fitted expression of a file, with the column names it must have; ArtifactError names the field."""
    try:
        expr = SymbolicExpression.from_dict(d)
    except ModelDictError as exc:
        raise ArtifactError(path, f"{where}.{exc.field}", exc.problem) from None
    if list(expr.variables) != list(variables):
        raise ArtifactError(path, f"{where}.variables", f"must be {list(variables)}, got {list(expr.variables)}")
    return expr


def model_from_dict(data, path="<dict>") -> SymbolicModel:
    """A SymbolicModel from parsed symrl.model/1 data; ArtifactError names the bad field."""
    if not isinstance(data, dict):
        raise ArtifactError(path, "<top>", "must be a JSON object")
    fmt = data.get("format")
    if fmt != MODEL_FORMAT:
        raise ArtifactError(path, "format", f"expected {MODEL_FORMAT!r}, got {fmt!r}")
    if not isinstance(data.get("layout"), dict):
        raise ArtifactError(path, "layout", "missing or not an object")
    try:
        layout = NarxLayout.from_dict(data["layout"], complete=True)
    except LayoutError as err:
        raise ArtifactError(path, f"layout.{err.field}", err.problem) from None
    models_d = data.get("models")
    if not isinstance(models_d, dict):
        raise ArtifactError(path, "models", "missing or not an object")
    if set(models_d) != set(layout.outputs):
        raise ArtifactError(path, "models", f"must have exactly the outputs {list(layout.outputs)}, "
                                            f"got {sorted(models_d)}")
    models, metrics = {}, {}
    for name in layout.outputs:
        where = f"models.{name}"
        models[name] = read_expression(models_d[name], path, where, layout.columns)
        metrics[name] = _metrics(models_d[name], path, where)
    prov = data.get("provenance", {})
    if not isinstance(prov, dict):
        raise ArtifactError(path, "provenance", "must be an object")
    return SymbolicModel(layout, models, metrics, prov)


def _metrics(d, path, where) -> dict:
    out = {}
    for key in ("val_rmse", "train_rmse"):
        if key in d:
            v = d[key]
            if not is_finite_number(v) or v < 0:
                raise ArtifactError(path, f"{where}.{key}", f"must be a finite number >= 0, got {v!r}")
            out[key] = float(v)
    if "val_rmse" not in out:
        raise ArtifactError(path, f"{where}.val_rmse", "missing")
    if "run_rmses" in d:
        v = d["run_rmses"]
        if not isinstance(v, list) or not all(is_finite_number(x) for x in v):
            raise ArtifactError(path, f"{where}.run_rmses", "must be a list of finite numbers")
        out["run_rmses"] = [float(x) for x in v]
    if "condition" in d:
        v = d["condition"]
        if v is not None and not (is_finite_number(v) and v >= 1):
            raise ArtifactError(path, f"{where}.condition", f"must be a number >= 1, or null, got {v!r}")
        out["condition"] = None if v is None else float(v)
    return out


def load_model(path) -> SymbolicModel:
    """Read a symrl.model/1 file; ArtifactError (a ValueError) if it is not one."""
    return model_from_dict(read_json(path), path)
