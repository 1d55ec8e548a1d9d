"""Tasks: path planning and neurocontrol in a maze, or any batch function."""

from .base import FunctionTask, Task, TaskResult
from .planning import PathPlanning

__all__ = ["FunctionTask", "PathPlanning", "Task", "TaskResult"]
