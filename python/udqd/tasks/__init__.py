"""Tasks: path planning and neurocontrol in a maze, or any batch function."""

from .base import FunctionTask, Task, TaskResult
from .neurocontrol import Neurocontrol
from .planning import PathPlanning

__all__ = ["FunctionTask", "Neurocontrol", "PathPlanning", "Task", "TaskResult"]
