"""Where learning's independent runs are computed (the executor seam). No ROS."""

from .executor import InlineExecutor, LocalExecutor, make_executor

__all__ = ["InlineExecutor", "LocalExecutor", "make_executor"]
