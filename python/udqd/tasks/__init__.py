"""Tasks: path planning and neurocontrol in a maze, airfoils, or any batch function.

:class:`Task` is the interface, :class:`BaseTask` a base class for new
tasks, and :mod:`udqd.tasks.registry` finds tasks by name.
"""

from . import registry
from .airfoil import Airfoil
from .base import BaseTask, FunctionTask, Task, TaskResult, TaskSettings
from .neurocontrol import Neurocontrol, RobotParams
from .planning import PathPlanning

__all__ = ["Airfoil", "BaseTask", "FunctionTask", "Neurocontrol", "PathPlanning", "RobotParams", "Task",
           "TaskResult", "TaskSettings", "registry"]
