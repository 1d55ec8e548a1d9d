"""Tasks: path planning and neurocontrol in a maze, airfoils, or any batch function.

:class:`Task` is the interface, :class:`BaseTask` a base class for new
tasks, :class:`RustTask` the base of tasks evaluated in Rust, and :mod:`udqd.tasks.registry` finds tasks by name.
"""

from . import registry
from .airfoil import Airfoil
from .base import BaseTask, FunctionTask, Task, TaskResult, TaskSettings
from .neurocontrol import Neurocontrol, RobotParams
from .planning import PathPlanning
from .rust_task import RustTask

__all__ = ["Airfoil", "BaseTask", "FunctionTask", "Neurocontrol", "PathPlanning", "RobotParams", "RustTask", "Task",
           "TaskResult", "TaskSettings", "registry"]
