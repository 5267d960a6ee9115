"""ecs-anim: a data-oriented ECS for keyframe animation, particles and skinning.

The public API, used by the built-in systems and by third-party plugins alike::

    from ecs_anim import App, Plugin, Stage, System
"""

from .app import TIMESTEPS_MS, App, BuildContext, Clock, Plugin, PluginError
from .errors import Problem, SceneError
from .schedule import ScheduleError, Stage, System, SystemSet

__all__ = [
    "App", "BuildContext", "Clock", "Plugin", "PluginError", "Problem", "SceneError",
    "ScheduleError", "Stage", "System", "SystemSet", "TIMESTEPS_MS",
]
__version__ = "0.1.0"
