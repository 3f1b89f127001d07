"""The maths of the method, pure numpy (no ROS, no files).

- ``narx``: the regressor layout, episodes, NARX data sets (eqs. 1-2);
- ``model``: the symbolic process model, one expression per output;
- ``reward``: reward specifications as data (eq. 3);
- ``window``: the regressor window a controller keeps;
- ``policy``: the greedy policy of a V-function (eq. 7) and the decision rule;
- ``rollout``: closed loops of a controller on a plant, from many starts;
- ``vi``: symbolic value iteration (eq. 6).
"""
