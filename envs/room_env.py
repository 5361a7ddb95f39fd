"""``ACARoom-v0``: fly a quadrotor to a goal in a room with box obstacles (PyBullet)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from aca_gym.config import check_finite_vector
from aca_gym.constants import ACTION_TOLERANCE, CONTROL_DT, GRAVITY
from aca_gym.disturbances import DisturbanceConfig
from aca_gym.room import RoomConfig
from aca_gym.scenario import ScenarioConfig
from aca_gym.sensor_config import SensorConfig
from aca_gym.torch_threads import check_torch_threads
from aca_gym.vehicle import VehicleConfig

from ._pybullet import connect_quietly
from ._pybullet import pybullet as p
from .collision import RoomGeometry
from .disturbances import Disturbances
from .onboard_sensors import OnboardSensor
from .render import Camera, add_goal_marker, available_render_modes, gui_problem
from .room_builder import ROOM_GROUP, RoomBuilder
from .sensors import ExactRaySensor, RaySensor, cube_ray_directions
from .spawn import clearest_point, draw_free_point, spawn_box
from .substep import disturbed_substep, nominal_substep, pack_vehicle
from .vehicle import Quadrotor, write_state

__all__ = ["ACARoomEnv"]

_OPTION_KEYS = ("position", "velocity", "goal")
_SPAWN_TRIES = 500
#: A spawn region is refused when no point of it is proved clear by more than r + spawn_margin + this (m).
_SPAWN_TOLERANCE = 1e-3
_ROOM_DRAWS = 50
_RAY_CASTERS = ("exact", "pybullet")


def _read_only_copy(value: Any) -> Any:
    """A read-only copy of an array (other values as they are)."""
    if not isinstance(value, np.ndarray):
        return value
    copy = value.copy()
    copy.setflags(write=False)
    return copy


class ACARoomEnv(gym.Env, EzPickle):
    """Fly a quadrotor through a room with box obstacles to a goal, without touching any surface.

    ## Description
    A quadrotor (by default an AR.Drone 2.0-like vehicle, as in Israelsen et al.'s "Automatic Collision
    Avoidance for Manually Tele-operated UAVs") flies in a box-shaped room ``[0, Lx] x [0, Ly] x [0, Lz]``
    (m, z up) with solid box obstacles.  Its onboard controller (run at the physics rate, 250 Hz by
    default) tracks a commanded vertical velocity, roll and pitch, holding yaw at 0.  The vehicle is a
    sphere of radius ``r`` for collisions: it collides when the sphere touches a wall, the floor, the
    ceiling or an obstacle, checked exactly against the geometry after every physics substep.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: the normalised command; physical = ``action * command_limits``.

    | index | command | physical range |
    |---|---|---|
    | 0 | desired vertical velocity u1 | ``[-vz_max, vz_max]`` m/s (1 m/s) |
    | 1 | desired roll u2 (positive tilts thrust toward -y) | ``[-tilt_max, tilt_max]`` rad (0.4) |
    | 2 | desired pitch u3 (positive tilts thrust toward +x) | ``[-tilt_max, tilt_max]`` rad (0.4) |

    NaN/inf, a wrong shape or a value outside ``[-1, 1]`` (beyond float32 rounding) raises ValueError:
    nothing is clipped silently.

    ## Observation Space
    A flat ``float32`` vector of ``15 + N`` numbers (N = 26 rays):

    | index | observation | unit | bounds |
    |---|---|---|---|
    | 0:3 | position p (room frame) | m | ``[-r, L + r]`` |
    | 3:6 | velocity v (world frame) | m/s | ``+-speed_bound`` (38 m/s) |
    | 6:9 | attitude as rotation vector r | rad | ``[-pi, pi]`` |
    | 9:12 | body rates w | rad/s | ``+-rate_bound`` (127 rad/s) |
    | 12:15 | goal - p | m | ``[-(L + 2r), L + 2r]`` |
    | 15:15+N | range along ``ray_directions[i]`` (world frame) from the centre, capped | m | ``[0, ray_range]`` |

    ## Rewards
    Per step: ``progress_weight * (d_prev - d)`` (d: distance to the goal, m) minus
    ``control_cost_weight * |action|^2``; plus ``success_bonus`` on reaching the goal; minus
    ``collision_penalty`` on a collision step (weights from the scenario: 1 /m, 0.01, 10, 10 by default).

    ## Starting State
    Level, at rest (unless ``options["velocity"]``), at a position drawn uniformly with ``self.np_random``
    from the scenario's start region (the whole room by default); the goal likewise from the goal region,
    at least ``min_goal_distance`` away.  Both lie clear of every surface by more than ``r +
    spawn_margin``.  ``reset(options={"position": [x, y, z], "velocity": [vx, vy, vz], "goal": [x, y, z]})``
    sets any of them (each must be finite, and the sphere there must not touch any surface).

    ## Episode End
    Terminated when the vehicle is within ``goal_tolerance`` (0.3 m) of the goal, or on a collision
    (unless ``terminate_on_collision=False``).  Truncated after 30 s of flight (1500 steps, the registered
    ``max_episode_steps``).

    ## Information
    ``info`` of reset and step: ``state`` (float64 (12,), ``[p, v, r, w]`` as shown: noisy under
    ``state_noise``), ``true_state`` (float64 (12,), the truth), ``collision`` (bool, this step),
    ``clearance`` (m: the least distance from the sphere to any surface over the step's physics substeps;
    <= 0 is a collision), ``is_success`` (bool), ``cost`` (1.0 on a collision step, else 0.0),
    ``goal_distance`` (m), ``disturbances`` (``{"config": dict, "gust_force": (3,) N}``); with a sensor,
    ``sensor`` (``kind``, ``fresh``, ``time`` s, ``origin`` (3,) m, ``directions`` (N, 3) unit world frame,
    ``ranges`` (N,) m with ``max_range`` for no return and NaN for a dropout, ``max_range`` m;
    :mod:`aca_gym.envs.onboard_sensors`).  Collision, clearance, reward, success and the sensor's readings
    always use the true state.

    ## Arguments
    ``gymnasium.make("ACARoom-v0", scenario="default", room=None, render_mode=None, vehicle=None,
    terminate_on_collision=True, ray_range=None, render_width=480, render_height=360, disturbances=None,
    ray_caster="exact", sensor=None, observation_sensor=False)``

    * ``scenario``: a bundled name (``default``, ``paper_boundary``, ``paper_wall_protrusion``,
      ``paper_floor_protrusion``, ``paper_edge``, ``cluttered``, ``stress_*``), a YAML path, a mapping or a
      ``ScenarioConfig`` (:meth:`ScenarioConfig.load`).
    * ``room``: replaces the scenario's room (``{"size": [...], "obstacles": [...]}`` or a
      ``RoomConfig``); starts and goals are then drawn from that room's whole free space and nothing is
      redrawn.  A scenario whose ``redrawn`` is true otherwise gets each episode's room from
      ``scenario.draw_room(self.np_random)`` at reset.
    * ``vehicle``: a bundled name (``ardrone2``, ``crazyflie``), a YAML path, a mapping or a
      ``VehicleConfig`` (:meth:`VehicleConfig.load`); default: the scenario's.
    * ``terminate_on_collision``: end the episode on a collision step.
    * ``ray_range``: overrides the scenario's ray range (m).
    * ``ray_caster``: ``"exact"`` (exact ray-box intersection with the room's geometry, compiled) or
      ``"pybullet"`` (PyBullet ``rayTestBatch``: Bullet's 0.04 m collision margin rounds box edges, so a
      ray passing within about 4 cm of an edge may read more; otherwise equal to a few 1e-16 m).
    * ``render_mode``: ``"rgb_array"`` (TinyRenderer frames, headless) or ``"human"`` (PyBullet GUI; needs
      a display, else ValueError saying why).  ``env.metadata["render_modes"]`` lists ``"human"`` only
      where the GUI can open, so gymnasium's ``check_env`` passes headless.
    * ``render_width``, ``render_height``: frame size (pixels, 16-4096) of ``rgb_array``.
    * ``disturbances``: faults (:class:`aca_gym.disturbances.DisturbanceConfig` or a mapping of its keys;
      replaces the scenario's ``disturbances`` block; ``None``: the scenario's, off by default):
      ``wind`` (3,) N constant world force; ``gust`` N peak of a random horizontal force redrawn every
      ``gust_period`` s; ``latency_steps`` control cycles from command to actuation (hover commands
      queued at reset); ``state_noise`` Gaussian std (m, m/s, rad, rad/s) on the shown state;
      ``mass_scale`` on the body's mass (the controller keeps the nominal one); ``drag_scale`` on the
      drag; ``thrust_scale`` on every rotor's thrust; ``motor_failure`` fraction of ``failed_rotor``'s
      thrust lost.  Gusts and noise draw from their own generator seeded from the reset seed.

    * ``sensor``: an on-board range sensor (:class:`aca_gym.sensor_config.SensorConfig`): ``"lidar"`` or
      ``"depth"`` (the bundled default), a mapping with ``kind``, a YAML path or a config; ``None``: the
      scenario's ``sensor`` block, else the vehicle's, else none (``env.sensor_config`` is then None).
      Frames every ``round(50 / rate_hz)`` steps from reset; noise and dropout draw from their own
      generator seeded from the reset seed, so the room, start, goal and physics stay those of the seed.
    * ``observation_sensor``: append the sensor's latest ranges (float32, NaN read as ``max_range``) to
      the observation, whose space gains ``[0, max_range]`` bounds for them.

    The protocol the shield reads (docs/interfaces.md): ``state``, ``obstacle_facets(inflate)``,
    ``robot_radius``, ``command_limits``, ``vehicle_name``, ``room``, ``goal``, ``ray_directions``,
    ``ray_range``, ``control_dt``.
    """

    #: Every render mode the env implements (``gymnasium.make`` reads this); an instance's ``metadata``
    #: lists the ones that work on this machine (``"human"`` only where a display is reachable), which is
    #: what gymnasium's ``check_env`` tries.
    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": int(round(1.0 / CONTROL_DT))}

    def __init__(
        self,
        scenario: str | Path | ScenarioConfig = "default",
        room: RoomConfig | Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        vehicle: str | Path | VehicleConfig | None = None,
        terminate_on_collision: bool = True,
        ray_range: float | None = None,
        render_width: int = 480,
        render_height: int = 360,
        disturbances: DisturbanceConfig | Mapping[str, Any] | None = None,
        ray_caster: str = "exact",
        sensor: SensorConfig | str | Mapping[str, Any] | None = None,
        observation_sensor: bool = False,
    ) -> None:
        EzPickle.__init__(
            self,
            scenario,
            room,
            render_mode,
            vehicle,
            terminate_on_collision,
            ray_range,
            render_width,
            render_height,
            disturbances,
            ray_caster,
            sensor,
            observation_sensor,
        )
        self._check_arguments(render_mode, terminate_on_collision, render_width, render_height, ray_caster)
        self.ray_caster = ray_caster
        self.metadata = {**ACARoomEnv.metadata, "render_modes": available_render_modes()}
        self.render_mode = render_mode
        self.terminate_on_collision = bool(terminate_on_collision)
        self.scenario = self._resolve_scenario(scenario, room, ray_range, disturbances)
        vehicle_source = vehicle if vehicle is not None else self.scenario.vehicle
        self.vehicle = VehicleConfig.load(vehicle_source)
        #: The YAML file the vehicle was read from (None for a bundled name, a mapping or an instance).
        self.vehicle_source = (
            str(vehicle_source)
            if isinstance(vehicle_source, (str, Path)) and Path(vehicle_source).suffix in (".yaml", ".yml")
            else None
        )
        #: The faults applied (the scenario's ``disturbances`` block, or the constructor's argument).
        self.disturbances = self.scenario.disturbances
        self._faults = Disturbances(self.disturbances, self.vehicle, CONTROL_DT)
        #: The on-board sensor (None: none; ``info`` then has no ``"sensor"`` entry).
        self.sensor_config = self._resolve_sensor(sensor, observation_sensor)
        self.observation_sensor = bool(observation_sensor)
        self._set_protocol_attributes()
        self._set_spawn_regions()
        self.action_space = spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
        self.observation_space = self._observation_space()
        self._client = self._connect(render_mode)
        self._build_world()
        self._set_up_rendering(render_width, render_height)
        self._allocate_buffers()

    # ------------------------------------------------------------------ construction helpers
    @staticmethod
    def _check_arguments(
        render_mode: Any, terminate_on_collision: Any, render_width: Any, render_height: Any, ray_caster: Any
    ) -> None:
        """Reject bad constructor arguments before anything is built."""
        if not isinstance(ray_caster, str) or ray_caster not in _RAY_CASTERS:
            raise ValueError(f"ray_caster = {ray_caster!r} is not supported; use one of {', '.join(_RAY_CASTERS)}")
        if render_mode is not None and render_mode not in ACARoomEnv.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is not supported; use None, 'human' or 'rgb_array'")
        if render_mode == "human":
            problem = gui_problem()  # without a display, PyBullet's GUI connect would exit the process
            if problem is not None:
                raise ValueError(
                    f"render_mode='human' opens the PyBullet GUI, which needs a display: {problem}; "
                    f"use render_mode='rgb_array' for headless frames"
                )
        for name, pixels in (("render_width", render_width), ("render_height", render_height)):
            if isinstance(pixels, bool) or not isinstance(pixels, (int, np.integer)) or not 16 <= pixels <= 4096:
                raise ValueError(f"{name} = {pixels!r} must be an integer number of pixels in [16, 4096]")
        if not isinstance(terminate_on_collision, (bool, np.bool_)):
            raise TypeError(f"terminate_on_collision must be True or False, got {terminate_on_collision!r}")

    @staticmethod
    def _resolve_scenario(scenario: Any, room: Any, ray_range: float | None, disturbances: Any) -> ScenarioConfig:
        """The scenario (:meth:`ScenarioConfig.load`) with the constructor's overrides applied."""
        config = ScenarioConfig.load(scenario)
        changes: dict[str, Any] = {}
        if disturbances is not None:
            changes["disturbances"] = DisturbanceConfig.load(disturbances)
        if room is not None:
            changes.update(
                room=RoomConfig.coerce(room).to_dict(),
                start_region=None,
                goal_region=None,
                random_obstacles=None,
                random_structures=(),
            )
        if ray_range is not None:
            changes["ray_range"] = ray_range
        return config.replace(**changes) if changes else config

    def _resolve_sensor(self, sensor: Any, observation_sensor: Any) -> SensorConfig | None:
        """The constructor's sensor, else the scenario's, else the vehicle's (None: no sensor)."""
        if not isinstance(observation_sensor, (bool, np.bool_)):
            raise TypeError(f"observation_sensor must be True or False, got {observation_sensor!r}")
        config = SensorConfig.load(sensor) if sensor is not None else (self.scenario.sensor or self.vehicle.sensor)
        if observation_sensor and config is None:
            raise ValueError(
                "observation_sensor=True appends the sensor's ranges to the observation, but no sensor is set: "
                "pass sensor='lidar', 'depth' or a mapping (or a sensor: block in the scenario or vehicle)"
            )
        return config

    def _set_protocol_attributes(self) -> None:
        """The attributes the shield reads (docs/interfaces.md), from the vehicle and the scenario."""
        self.vehicle_name = self.vehicle.name
        self.robot_radius = float(self.vehicle.radius)
        self.command_limits = np.array([self.vehicle.vz_max, self.vehicle.tilt_max, self.vehicle.tilt_max])
        self.control_dt = float(CONTROL_DT)
        self.physics_dt = 1.0 / self.vehicle.physics_hz
        self.ray_directions = cube_ray_directions()
        self.ray_range = float(self.scenario.ray_range)

    def _set_spawn_regions(self) -> None:
        """The boxes starts and goals are drawn from; with a fixed room, each must hold a free point."""
        self._redrawn = self.scenario.redrawn
        self._spawn_clearance = self.robot_radius + self.scenario.spawn_margin
        self._spawn_boxes = tuple(
            spawn_box(region, self.scenario.room.size, self._spawn_clearance, label)
            for region, label in (
                (self.scenario.start_region, "ScenarioConfig.start_region"),
                (self.scenario.goal_region, "ScenarioConfig.goal_region"),
            )
        )
        self._check_spawn_regions()

    def _connect(self, render_mode: str | None) -> int:
        """A fresh PyBullet client (GUI for ``"human"``) set up for this vehicle's physics rate."""
        cid = connect_quietly(p.GUI if render_mode == "human" else p.DIRECT)
        if cid < 0:
            raise RuntimeError("could not connect to a PyBullet physics server")
        self._reset_client(cid)
        return cid

    def _reset_client(self, cid: int) -> None:
        """Empty the client's world (every body and shape freed) and set it up for this vehicle's physics rate."""
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=cid)
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.physics_dt, numSubSteps=1, deterministicOverlappingPairs=1, physicsClientId=cid
        )

    def _recycle_world(self) -> None:
        """Free the shapes of earlier rooms (:attr:`RoomBuilder.over_budget`): reset the client and rebuild the
        vehicle and the goal marker in it; the room is built next by :meth:`_set_room`.  An episode flown after
        this is the one a fresh env flies (tests/envs/test_room_recycle.py).  Not in ``"human"`` mode, whose
        window holds the viewer's own debug items."""
        self._reset_client(self._client)
        self._builder = RoomBuilder(self._client)
        self.quadrotor = Quadrotor(self.vehicle, self._client, body_mass=self._faults.body_mass)
        if self.render_mode is not None:
            self._goal_marker = add_goal_marker(self._client, min(0.1, self.scenario.goal_tolerance))

    def _build_world(self) -> None:
        """The room's bodies, the vehicle and the range sensor."""
        self._builder = RoomBuilder(self._client)
        self.quadrotor = Quadrotor(self.vehicle, self._client, body_mass=self._faults.body_mass)
        self._sensor: RaySensor | ExactRaySensor
        if self.ray_caster == "pybullet":
            self._sensor = RaySensor(self._client, self.ray_directions, self.ray_range, collision_mask=ROOM_GROUP)
        else:
            self._sensor = ExactRaySensor(self.ray_directions, self.ray_range, np.zeros((1, 8)))
        self._onboard: OnboardSensor | None = None
        if self.sensor_config is not None:
            self._onboard = OnboardSensor(self.sensor_config, self._client, ROOM_GROUP)
        self._vehicle_packed = pack_vehicle(self.quadrotor.params, self.quadrotor.mixer, self.quadrotor.allocation)
        self._set_room(self.scenario.room)

    def _set_up_rendering(self, width: int, height: int) -> None:
        """The camera and the goal marker, when rendering."""
        self._camera: Camera | None = None
        self._goal_marker = -1
        if self.render_mode is not None:
            self._camera = Camera(self._client, self.scenario.room.size, width, height)
            self._goal_marker = add_goal_marker(self._client, min(0.1, self.scenario.goal_tolerance))

    def _allocate_buffers(self) -> None:
        """The per-episode state, reused by every step."""
        self.goal = np.zeros(3)
        self._true_state = np.zeros(12)
        # The state shown to the policy and the shield: the truth itself unless there is state noise.
        self._state = np.zeros(12) if self._faults.noisy else self._true_state
        self._obs64 = np.zeros(15 + len(self.ray_directions))
        self._kinematics: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._goal_distance = 0.0
        self._reading: dict[str, Any] = {}
        self._needs_reset = True
        #: How many times reset() has begun (a shield above an inner Autoreset re-reads the room when it moves).
        self.reset_count = 0

    def _check_spawn_regions(self) -> None:
        """With a fixed room, each spawn region must contain a free point (decided by :func:`clearest_point`)."""
        if self._redrawn:
            return
        geometry = RoomGeometry(self.scenario.room)
        for (low, high), label in zip(self._spawn_boxes, ("start_region", "goal_region"), strict=True):
            witness, bound = clearest_point(low, high, geometry, self._spawn_clearance, _SPAWN_TOLERANCE)
            if witness is None:
                found = "has no point" if bound <= self._spawn_clearance + _SPAWN_TOLERANCE else "showed no point"
                raise ValueError(
                    f"ScenarioConfig.{label} (searched [{low.tolist()}, {high.tolist()}] m) {found} "
                    f"clear of every surface by more than r + spawn_margin = {self._spawn_clearance:g} m "
                    f"(no point of it is more than {bound:.3f} m from a surface): it lies inside or against "
                    f"an obstacle"
                )

    def _observation_space(self) -> spaces.Box:
        size = np.array(self.scenario.room.size)
        r = self.robot_radius
        n = len(self.ray_directions)
        v, w = np.full(3, self.speed_bound), np.full(3, self.rate_bound)
        low = np.concatenate([np.full(3, -r), -v, np.full(3, -np.pi), -w, -(size + 2 * r), np.zeros(n)])
        high = np.concatenate([size + r, v, np.full(3, np.pi), w, size + 2 * r, np.full(n, self.ray_range)])
        if self._faults.noisy:  # the noisy state (and goal - p) may leave the true state's bounds
            margin = self._faults.observation_margin()
            low[:12] -= margin
            high[:12] += margin
            low[12:15] -= margin[:3]
            high[12:15] += margin[:3]
        if self.observation_sensor:
            cfg = self.sensor_config
            low = np.concatenate([low, np.zeros(cfg.rays)])
            high = np.concatenate([high, np.full(cfg.rays, cfg.max_range)])
        return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

    @property
    def speed_bound(self) -> float:
        """Bound (m/s) of each velocity component: the drag-limited speed under all rotors at full thrust
        plus gravity, ``(4 f_max / m + g) / k_drag`` (at least 20 m/s)."""
        cfg = self.vehicle
        if cfg.drag_coefficient <= 0.0:
            return 100.0
        return max(20.0, (4.0 * cfg.max_rotor_thrust / cfg.mass + GRAVITY) / cfg.drag_coefficient)

    @property
    def rate_bound(self) -> float:
        """Bound (rad/s) of each body rate: ``speed_bound / r`` (at least 50 rad/s), a generous bound (the
        attitude loop keeps the rates to a few rad/s, and contacts are frictionless)."""
        return max(50.0, self.speed_bound / self.robot_radius)

    def _set_room(self, room: RoomConfig) -> None:
        self.room = room
        if self._builder.over_budget and self.render_mode != "human":
            self._recycle_world()
        self._builder.build(room)
        self._geometry = RoomGeometry(room)
        self._facets: dict[float, np.ndarray] = {}
        if isinstance(self._sensor, ExactRaySensor):
            self._sensor.room = self._geometry.packed
        if self._onboard is not None:
            self._onboard.set_room(room, self._geometry.packed)
        # The substep kernel's arguments after the state and the command (faults: the live array that
        # Disturbances updates every cycle).
        if self._faults.physical:
            self._substep = disturbed_substep
            self._substep_args = (self._vehicle_packed, self._geometry.packed, self._faults.faults)
        else:
            self._substep, self._substep_args = nominal_substep, (self._vehicle_packed, self._geometry.packed)

    # ------------------------------------------------------------------ protocol
    @property
    def state(self) -> np.ndarray:
        """The 12-D state ``[p (m), v (m/s), rotation vector r (rad), body rates w (rad/s)]`` (a copy)."""
        return self._state.copy()

    @property
    def enclosure_facets(self) -> int:
        """How many leading facets of :meth:`obstacle_facets` bound the room (walls, floor, ceiling): 12."""
        return self.room.enclosure_facets

    def obstacle_facets(self, inflate: float = 0.0) -> np.ndarray:
        """Every surface as triangles (F, 3, 3), normals into free space, grown by ``inflate`` (m).

        Walls, floor and ceiling first (12 facets), then 12 per obstacle (``RoomConfig.facets``).  The
        array is read-only and cached per ``inflate`` until the room changes.
        """
        key = float(inflate)
        if not math.isfinite(key) or key < 0.0:
            raise ValueError(f"inflate = {inflate!r} m must be finite and >= 0")
        facets = self._facets.get(key)
        if facets is None:
            facets = self.room.facets(key)
            facets.setflags(write=False)
            self._facets[key] = facets
        return facets

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        check_torch_threads()  # once per process: torch with > 1 thread trains slowly beside the env
        options = self._check_options(options)
        self.reset_count += 1
        position, goal = self._draw_episode(options)
        velocity = options.get("velocity", np.zeros(3))
        self.goal = goal
        self.quadrotor.reset(position, velocity)
        if self._faults.active:
            self._faults.reset(seed)
        self._read_kinematics()
        if self._onboard is not None:
            self._reading = self._onboard.reset(seed, self._kinematics[0], self._kinematics[1])
        clearance = self._geometry.signed_distance(*self._kinematics[0]) - self.robot_radius
        self._goal_distance = self._distance_to_goal()
        self._needs_reset = False
        if self._goal_marker >= 0:
            p.resetBasePositionAndOrientation(
                self._goal_marker, goal.tolist(), (0, 0, 0, 1), physicsClientId=self._client
            )
        return self._observation(), self._info(False, clearance, False)

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        a0, a1, a2 = self._check_action(action)
        limits = self.command_limits
        command = (a0 * limits[0], a1 * limits[1], a2 * limits[2])
        if self._faults.active:
            command = self._faults.actuate(command)
            self._faults.begin_cycle()
        clearance = self._simulate(*command)
        if self._onboard is not None:
            self._reading = self._onboard.step(self._kinematics[0], self._kinematics[1])
        collision = clearance <= 0.0
        distance = self._distance_to_goal()
        success = (not collision) and distance <= self.scenario.goal_tolerance
        reward = self._reward(distance, collision, success, a0 * a0 + a1 * a1 + a2 * a2)
        self._goal_distance = distance
        terminated = success or (collision and self.terminate_on_collision)
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, self._info(collision, clearance, success)

    def render(self):
        if self.render_mode == "rgb_array":
            return self._camera.frame()
        return None

    def close(self) -> None:
        if getattr(self, "_onboard", None) is not None:
            self._onboard.close()
        if getattr(self, "_client", -1) >= 0:
            try:
                p.disconnect(physicsClientId=self._client)
            except p.error:
                pass
            self._client = -1
        super().close()

    def __setstate__(self, state: dict[str, Any]) -> None:
        # EzPickle rebuilds the env from its constructor arguments; the physics client (and the depth
        # camera's) moves to ``self``, so the temporary must not close it when it is collected.
        fresh = type(self)(*state["_ezpickle_args"], **state["_ezpickle_kwargs"])
        self.__dict__.update(fresh.__dict__)
        fresh._client = -1
        fresh._onboard = None

    def __del__(self) -> None:
        # Envs that are dropped without close() would otherwise keep their physics server alive.
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown may have torn pybullet down already
            pass

    # ------------------------------------------------------------------ step pipeline
    def _check_action(self, action: Any) -> tuple[float, float, float]:
        arr = np.asarray(action)
        if arr.shape != (3,):
            raise ValueError(f"action must have shape (3,) (vz, roll, pitch in [-1, 1]), got shape {arr.shape}")
        if arr.dtype.kind not in "fiu":
            raise ValueError(f"action must be numeric, got dtype {arr.dtype}")
        a0, a1, a2 = arr.tolist()
        a0, a1, a2 = float(a0), float(a1), float(a2)  # integer and bool dtypes give Python ints
        if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
            raise ValueError(f"action must be finite, got {arr.tolist()}")
        bound = 1.0 + ACTION_TOLERANCE
        if abs(a0) > bound or abs(a1) > bound or abs(a2) > bound:
            raise ValueError(
                f"action = {arr.tolist()} lies outside the action space [-1, 1]^3 (normalised vz, roll, "
                f"pitch); scale or clip it before calling step()"
            )
        return min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0), min(max(a2, -1.0), 1.0)

    def _simulate(self, u1: float, u2: float, u3: float) -> float:
        """Run the physics substeps of one control cycle; return the least clearance (m) after any substep."""
        cid, body = self._client, self.quadrotor.body_id
        kernel, args = self._substep, self._substep_args
        apply_force, apply_torque, step = p.applyExternalForce, p.applyExternalTorque, p.stepSimulation
        get_pose, get_velocity, world = p.getBasePositionAndOrientation, p.getBaseVelocity, p.WORLD_FRAME
        pos, orn, lin, ang = self._kinematics
        # One kernel call per state: the clearance there and the wrench for the substep that starts there
        # (the first call's clearance belongs to the previous cycle, the last call's wrench is unused).
        _, force, torque = kernel(*pos, *orn, *lin, *ang, u1, u2, u3, *args)
        least = math.inf
        for _ in range(self.vehicle.substeps):
            apply_force(body, -1, force, pos, world, physicsClientId=cid)
            apply_torque(body, -1, torque, world, physicsClientId=cid)
            step(physicsClientId=cid)
            pos, orn = get_pose(body, physicsClientId=cid)
            lin, ang = get_velocity(body, physicsClientId=cid)
            d, force, torque = kernel(*pos, *orn, *lin, *ang, u1, u2, u3, *args)
            if d < least:
                least = d
        self._kinematics = (pos, orn, lin, ang)
        self._write_state(pos, orn, lin, ang)
        return least - self.robot_radius

    def _read_kinematics(self) -> None:
        cid, body = self._client, self.quadrotor.body_id
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(body, physicsClientId=cid)
        self._kinematics = (pos, orn, lin, ang)
        self._write_state(pos, orn, lin, ang)

    def _write_state(self, pos, orn, lin, ang) -> None:
        """The true state from PyBullet's kinematics, and the shown state from it."""
        write_state(self._true_state, *pos, *orn, *lin, *ang)
        if self._faults.noisy:
            self._faults.observe(self._true_state, self._state)

    def _distance_to_goal(self) -> float:
        s, g = self._true_state, self.goal
        return math.sqrt((g[0] - s[0]) ** 2 + (g[1] - s[1]) ** 2 + (g[2] - s[2]) ** 2)

    def _reward(self, distance: float, collision: bool, success: bool, action_sq: float) -> float:
        sc = self.scenario
        reward = sc.progress_weight * (self._goal_distance - distance) - sc.control_cost_weight * action_sq
        if success:
            reward += sc.success_bonus
        if collision:
            reward -= sc.collision_penalty
        return float(reward)

    def _observation(self) -> np.ndarray:
        obs = self._base_observation()
        if self.observation_sensor:
            return np.concatenate([obs, self._onboard.observed_ranges()])
        return obs

    def _base_observation(self) -> np.ndarray:
        """State, goal - p and the 26 rays (float32)."""
        sensor = self._sensor
        if isinstance(sensor, ExactRaySensor):
            return sensor.observation(self._state, self.goal, self._kinematics[0])
        buf = self._obs64
        buf[:12] = self._state
        np.subtract(self.goal, self._state[:3], out=buf[12:15])
        self._sensor.read(self._kinematics[0], buf[15:])
        return buf.astype(np.float32)

    def _info(self, collision: bool, clearance: float, success: bool) -> dict[str, Any]:
        info = {
            "state": self._state.copy(),
            "true_state": self._true_state.copy(),
            "collision": bool(collision),
            "clearance": float(clearance),
            "is_success": bool(success),
            "cost": 1.0 if collision else 0.0,
            "goal_distance": float(self._goal_distance),
            "disturbances": self._faults.info(),
        }
        if self._onboard is not None:
            # A fresh dict of fresh arrays every call: a caller keeping every step's info must not see one
            # frame's arrays shared between steps (gymnasium's checker flags it).
            info["sensor"] = {k: _read_only_copy(v) for k, v in self._reading.items()}
        return info

    # ------------------------------------------------------------------ reset helpers
    def _check_options(self, options: dict[str, Any] | None) -> dict[str, np.ndarray]:
        if options is None:
            return {}
        if not isinstance(options, Mapping):
            raise TypeError(f"options must be a dict with keys {_OPTION_KEYS}, got {type(options).__name__}")
        unknown = sorted(set(options) - set(_OPTION_KEYS))
        if unknown:
            raise ValueError(f"options: unknown key {unknown[0]!r}; known keys: {', '.join(_OPTION_KEYS)}")
        checked = {k: check_finite_vector(f"options[{k!r}]", v, 3) for k, v in options.items() if v is not None}
        velocity = checked.get("velocity")
        if velocity is not None and np.any(np.abs(velocity) > self.speed_bound):
            raise ValueError(
                f"options['velocity'] = {velocity.tolist()} m/s: each component must lie in "
                f"[-{self.speed_bound:g}, {self.speed_bound:g}] m/s (speed_bound, the observation's velocity bound)"
            )
        return checked

    def _is_free(self, point: np.ndarray, geometry: RoomGeometry) -> bool:
        return geometry.signed_distance(point[0], point[1], point[2]) > self.robot_radius

    def _raise_not_free(self, name: str, point: np.ndarray, geometry: RoomGeometry) -> None:
        with np.errstate(over="ignore"):  # a point ~1e308 m away: its squared distances overflow to inf
            clearance = geometry.signed_distance(point[0], point[1], point[2]) - self.robot_radius
            surface = geometry.nearest_surface(point)
        raise ValueError(
            f"options[{name!r}] = {point.tolist()} m: a sphere of radius r = {self.robot_radius:g} m there "
            f"touches or lies inside {surface} (clearance {clearance:.3f} m); it "
            f"must be clear of every surface (clearance > 0) in a room of size {list(geometry.room.size)} m"
        )

    def _draw_episode(self, options: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """This episode's room, start position (m) and goal (m).

        A redrawn room is drawn again (at most ``_ROOM_DRAWS`` times) while a requested point lies inside
        it or no start and goal fit; a fixed room gets one try.  The room's bodies change only on success.
        """
        draws = _ROOM_DRAWS if self._redrawn else 1
        for attempt in range(draws):
            room, geometry = self._draw_room()
            blocked = self._blocked_option(options, geometry)
            if blocked is not None:
                if attempt == draws - 1:
                    self._raise_not_free(blocked, options[blocked], geometry)
                continue  # an obstacle of this draw covers a requested point: draw the room again
            spawn = self._draw_spawn(options, geometry)
            if spawn is not None:
                if room is not self.room:
                    self._set_room(room)
                return spawn
        raise ValueError(
            f"could not draw a start and a goal at least ScenarioConfig.min_goal_distance = "
            f"{self.scenario.min_goal_distance:g} m apart with clearance > r + spawn_margin = "
            f"{self._spawn_clearance:g} m ({_SPAWN_TRIES} tries each); widen start_region / goal_region, lower "
            f"min_goal_distance, or pass options['position'] / options['goal']"
        )

    def _draw_room(self) -> tuple[RoomConfig, RoomGeometry]:
        """The room of this episode and its geometry: the current one, or a fresh draw when redrawn."""
        if not self._redrawn:
            return self.room, self._geometry
        room = self.scenario.draw_room(self.np_random)
        return room, RoomGeometry(room)

    def _blocked_option(self, options: dict[str, np.ndarray], geometry: RoomGeometry) -> str | None:
        """The first of ``options["position"]`` / ``options["goal"]`` whose sphere touches a surface."""
        for name in ("position", "goal"):
            if name in options and not self._is_free(options[name], geometry):
                return name
        return None

    def _draw_spawn(
        self, options: dict[str, np.ndarray], geometry: RoomGeometry
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Start and goal (m): the requested ones, else drawn with ``self.np_random``; None if none fit."""
        (start_low, start_high), (goal_low, goal_high) = self._spawn_boxes
        start = options.get("position")
        if start is None:
            start = draw_free_point(
                self.np_random, start_low, start_high, geometry, self._spawn_clearance, _SPAWN_TRIES
            )
            if start is None:
                return None
        goal = options.get("goal")
        if goal is None:
            goal = draw_free_point(
                self.np_random,
                goal_low,
                goal_high,
                geometry,
                self._spawn_clearance,
                _SPAWN_TRIES,
                away_from=start,
                min_distance=self.scenario.min_goal_distance,
            )
            if goal is None:
                return None
        return np.array(start, dtype=np.float64), np.array(goal, dtype=np.float64)
