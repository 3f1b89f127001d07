"""Batch work on files, no ROS: the learning pipeline (``learn``, ``value_search``),
the pure closed-loop evaluation (``evaluation``) and provenance."""
