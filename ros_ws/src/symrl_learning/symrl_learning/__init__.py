"""symrl_learning: learning symbolic models and policies, and the nodes that use them.

Layers, each importing only those above it in this list (and never rclpy,
except ``nodes`` and ``cli``'s ROS engine):

    parallel/  where independent runs are computed (the executor seam)
    sngp/      SNGP symbolic regression (a scikit-learn estimator), its pinned kernels
    learners/  the model learners beside SNGP (least squares, SINDy, Operon) and the bounded refit
    core/      the method's maths: NARX layout and data, process model, reward,
               regressor window, greedy policy and decision rule, rollouts,
               value iteration, the closed-loop criterion, the optimum
    io/        file formats: model.json, policy.json, populations, bags, learn
               config (nested records), excitation protocols, the live view's JSON
    report/    closed-loop figures, Markdown tables and summaries, plots,
               progress bars and the log handler, the paper's figures
    pipeline/  batch work: the learning pipeline by stage, compare, online
               relearns, the pure evaluation engine, collect
    nodes/     ROS nodes: policy, excitation, recorder, online, live_view, evaluator
    cli/       command lines: learn, evaluate, recover

``artifacts`` keeps DESIGN.md's ``load_model`` / ``load_policy`` import path.
"""
