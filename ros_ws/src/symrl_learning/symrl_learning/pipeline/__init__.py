"""Batch work on files, no ROS (``collect`` starts node processes, it imports no rclpy).

    learn.py          the learning pipeline, bags to model.json and policy.json, its stages in
    stages.py         ... the error and the seeds every stage shares,
    data.py           ... 1: bags to NARX rows (recovered, checked complete, the row rules),
    lags.py           ... the NARX order chosen from the data (``ny: auto``),
    process_model.py  ... 2: the process model per output and its free-run errors,
    value_search.py   ... 3-4: value iteration runs, the candidates and the selection,
    learn_report.py   ... 5: the physical check and the report;
    compare.py        learn with several model learners on the same split;
    online.py         the online learner's relearn and its acceptance rule;
    evaluation.py     the pure closed-loop engine and the plant's criterion (``judge``);
    collect.py        record a protocol run to a bag (plant_sim, excitation, recorder);
    provenance.py     the code version artifacts record.
"""
