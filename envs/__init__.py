"""The PyBullet room environment ``ACARoom-v0`` (:class:`aca_gym.envs.room_env.ACARoomEnv`).

Modules, one responsibility each: ``room_env`` (the Gymnasium env: spaces, reset, step pipeline, reward),
``vehicle`` (the quadrotor body and its onboard controller), ``room_builder`` (static PyBullet bodies of
a :class:`aca_gym.room.RoomConfig`), ``collision`` (exact sphere clearance at the physics rate),
``substep`` (the compiled per-substep kernel: clearance and the next wrench), ``sensors`` (range rays, exact or
PyBullet), ``onboard_sensors`` (the optional lidar or depth camera of ``sensor=``), ``spawn`` (start and
goal sampling), ``render`` (TinyRenderer frames, whether
the GUI can open), ``disturbances`` (faults applied in the step pipeline).
PyBullet is imported only when this package is (``import aca_gym`` stays light).
"""

from .room_env import ACARoomEnv

__all__ = ["ACARoomEnv"]
