"""symrl_learning: learning symbolic models and policies, and the nodes that use them.

Layers, each importing only those above it in this list (and never rclpy,
except ``nodes`` and ``cli``'s ROS engine):

    parallel/  where independent runs are computed (the executor seam)
    sngp/      SNGP symbolic regression (a scikit-learn estimator)
    core/      the method's maths: NARX layout and data, process model, reward,
               regressor window, greedy policy and decision rule, rollouts,
               value iteration
    io/        file formats: model.json, policy.json, bags, learn config,
               excitation protocols
    report/    closed-loop figures, Markdown tables and summaries, plots,
               progress bars, the paper's figures
    pipeline/  batch work: the learning pipeline, the pure evaluation engine
    nodes/     ROS nodes: policy, excitation, recorder, evaluator
    cli/       command lines: learn, evaluate, collect

``artifacts`` keeps DESIGN.md's ``load_model`` / ``load_policy`` import path.
"""
