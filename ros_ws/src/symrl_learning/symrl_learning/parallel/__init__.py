"""Where learning's independent runs are computed (the executor seam). No ROS."""

from .executor import DaskExecutor, ExecutorError, InlineExecutor, LocalExecutor, make_executor

__all__ = ["DaskExecutor", "ExecutorError", "InlineExecutor", "LocalExecutor", "make_executor"]
