"""The artifact files as DESIGN.md's Python API names them (kept so that old code keeps working).

    from symrl_learning.artifacts import load_model, load_policy
    model = load_model("model.json")    # model.predict(X): X rows = regressor xi_k then u_k
    policy = load_policy("policy.json") # policy.action(xi) -> u_k for one regressor vector

The formats live in io/model_file.py and io/policy_file.py.
"""

from symrl_learning.io.jsonfile import ArtifactError
from symrl_learning.io.model_file import load_model, save_model
from symrl_learning.io.policy_file import load_policy, save_policy

__all__ = ["ArtifactError", "load_model", "load_policy", "save_model", "save_policy"]
