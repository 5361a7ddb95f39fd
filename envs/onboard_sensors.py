"""On-board range sensors (:class:`aca_gym.sensor_config.SensorConfig`): a 3D lidar or a forward depth camera.

Both give their frames in one ray form (``info["sensor"]``, docs/env.md "Sensors"): the rays start at
``origin`` (the true vehicle centre, m), run along unit ``directions`` (world frame) and read ``ranges``
(m): ``max_range`` where nothing lies within ``max_range``, NaN where the ray dropped out.

* **lidar**: ``rows`` elevation rows evenly over ``elevation`` (lowest first), each of ``beams`` azimuths
  evenly over 360 deg starting at +x (counter-clockwise seen from above).  The scanner is level and
  world-aligned (the vehicle holds yaw at 0; roll and pitch do not tilt it), so its directions are
  fixed.  Ranges from ``rayTestBatch`` (``caster="pybullet"``, batches of fewer than
  ``MAX_RAY_INTERSECTION_BATCH_SIZE`` rays) or exact ray-box intersection (``caster="exact"``).
* **depth**: a pinhole camera at the vehicle centre looking along the body's +x axis (body +z up in the
  image; it turns with roll, pitch and yaw), ``width x height`` pixels over the horizontal ``fov``.  One
  ray per pixel through the pixel's centre, row by row from the top-left pixel.  With
  ``caster="pybullet"`` PyBullet's TinyRenderer draws the room in a scene of its own (a second DIRECT
  client holding only the room's boxes, every one visible, no vehicle) and the depth buffer ``b`` becomes
  eye depth ``z = f n / (f - (f - n) b)`` (near ``n`` = 0.02 m, far ``f`` = ``max_range``) and then range
  along the pixel's ray ``z * |(1, x_c, y_c)|`` (camera-frame pixel offsets); ``caster="exact"`` casts the
  same rays exactly.
* Noise: each returned range (below ``max_range``) plus Gaussian noise of ``noise_std``, clipped to
  ``[0, max_range]``; then each ray drops out (NaN) with probability ``dropout``.  Both draw from a
  generator of the sensor's own, seeded from the reset seed, so that a sensor changes nothing the env
  draws from ``np_random``.
* Rate: a frame at reset and every ``round(50 / rate_hz)`` control steps after it; in between the last
  frame is repeated with ``fresh`` False and nothing is cast.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from aca_gym.constants import CONTROL_DT
from aca_gym.room import RoomConfig
from aca_gym.sensor_config import SensorConfig

from ._pybullet import connect_quietly
from ._pybullet import pybullet as p
from .room_builder import RoomBuilder
from .sensors import exact_ranges, ray_batch_fractions

__all__ = ["OnboardSensor", "lidar_directions", "camera_directions", "DEPTH_NEAR"]

#: Spawn key that separates the sensor's random stream from the env's ``np_random`` (and the faults').
_STREAM_KEY = 0x5E4503
#: Near plane (m) of the depth camera; surfaces nearer than this (eye depth) are not seen.
DEPTH_NEAR = 0.02


def lidar_directions(config: SensorConfig) -> np.ndarray:
    """Unit directions (rows * beams, 3), world frame: row by row from the lowest elevation, each row's
    azimuths ``2 pi k / beams`` from +x toward +y."""
    low, high = config.elevation
    elevations = np.linspace(low, high, config.rows) if config.rows > 1 else np.array([(low + high) / 2.0])
    azimuths = 2.0 * np.pi * np.arange(config.beams) / config.beams
    e, a = np.meshgrid(elevations, azimuths, indexing="ij")
    dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
    return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def _pixel_offsets(config: SensorConfig) -> np.ndarray:
    """Un-normalised camera-frame rays (width * height, 3) through the pixel centres: ``(1, -x_c, y_c)``
    in body axes (forward, left, up), row by row from the top-left pixel."""
    tan_x = math.tan(config.fov / 2.0)
    tan_y = tan_x * config.height / config.width
    u = (2.0 * (np.arange(config.width) + 0.5) / config.width - 1.0) * tan_x  # to the right
    v = (1.0 - 2.0 * (np.arange(config.height) + 0.5) / config.height) * tan_y  # up
    vv, uu = np.meshgrid(v, u, indexing="ij")
    return np.stack([np.ones_like(uu), -uu, vv], axis=-1).reshape(-1, 3)


def camera_directions(config: SensorConfig) -> np.ndarray:
    """Unit directions (width * height, 3) of the depth camera's pixels in the body frame (x forward,
    y left, z up), row by row from the top-left pixel."""
    offsets = _pixel_offsets(config)
    return offsets / np.linalg.norm(offsets, axis=1, keepdims=True)


class _BulletRays:
    """Ranges (m) by ``rayTestBatch`` against the room's bodies in the env's client."""

    def __init__(self, client: int, max_range: float, collision_mask: int) -> None:
        self.client, self.max_range, self.mask = client, max_range, collision_mask

    def set_room(self, room: RoomConfig, packed: np.ndarray) -> None:
        """Nothing to do: the rays see the env's own bodies."""

    def cast(self, origin: np.ndarray, rotation: np.ndarray, directions: np.ndarray, out: np.ndarray) -> None:
        starts = np.broadcast_to(origin, directions.shape)
        ray_batch_fractions(self.client, starts, origin + directions * self.max_range, self.mask, out)
        out *= self.max_range

    def close(self) -> None:
        """Nothing to release."""


class _ExactRays:
    """Exact ray-box ranges (m) against the room's packed boxes (:func:`aca_gym.envs.sensors.exact_ranges`)."""

    def __init__(self, max_range: float) -> None:
        self.max_range = max_range
        self.room = np.zeros((1, 8))

    def set_room(self, room: RoomConfig, packed: np.ndarray) -> None:
        self.room = packed

    def cast(self, origin: np.ndarray, rotation: np.ndarray, directions: np.ndarray, out: np.ndarray) -> None:
        exact_ranges(origin[0], origin[1], origin[2], directions, self.max_range, self.room, out)

    def close(self) -> None:
        """Nothing to release."""


class _DepthRenderer:
    """Ranges (m) along the pixel rays from TinyRenderer's depth buffer, in a scene of the room alone."""

    def __init__(self, config: SensorConfig) -> None:
        self.width, self.height = config.width, config.height
        self.near, self.far = DEPTH_NEAR, config.max_range
        self.max_range = config.max_range
        self._scale = np.linalg.norm(_pixel_offsets(config), axis=1)
        self.client = connect_quietly(p.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not connect a PyBullet client for the depth camera")
        self._builder = RoomBuilder(self.client, show_all=True)
        # TinyRenderer samples each pixel at its lower-left corner (column j at x_ndc = 2 j / W - 1, row i
        # from the top at y_ndc = 1 - 2 (i + 1) / H); a frustum shifted by half a pixel right and up puts
        # those samples on the pixel centres that camera_directions uses.
        n = self.near
        half_x = n * math.tan(config.fov / 2.0)
        half_y = half_x * config.height / config.width
        dx, dy = half_x / config.width, half_y / config.height
        self._projection = p.computeProjectionMatrix(
            -half_x + dx, half_x + dx, -half_y + dy, half_y + dy, n, self.far, physicsClientId=self.client
        )

    def set_room(self, room: RoomConfig, packed: np.ndarray) -> None:
        if self._builder.over_budget:  # this client holds only the room: reset it and build afresh
            p.resetSimulation(physicsClientId=self.client)
            self._builder = RoomBuilder(self.client, show_all=True)
        self._builder.build(room)

    def cast(self, origin: np.ndarray, rotation: np.ndarray, directions: np.ndarray, out: np.ndarray) -> None:
        eye = origin.tolist()
        view = p.computeViewMatrix(
            eye, (origin + rotation[:, 0]).tolist(), rotation[:, 2].tolist(), physicsClientId=self.client
        )
        _, _, _, depth, _ = p.getCameraImage(
            self.width,
            self.height,
            view,
            self._projection,
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client,
        )
        buffer = np.asarray(depth, dtype=np.float64).reshape(-1)
        near, far = self.near, self.far
        eye_depth = far * near / (far - (far - near) * buffer)
        np.multiply(eye_depth, self._scale, out=out)
        out[buffer >= 1.0] = self.max_range  # the cleared buffer: nothing drawn along that pixel
        np.minimum(out, self.max_range, out=out)

    def close(self) -> None:
        if self.client >= 0:
            try:
                p.disconnect(physicsClientId=self.client)
            except p.error:
                pass
            self.client = -1


class OnboardSensor:
    """One env's on-board sensor: frames at its rate, noise, dropout and the ``info["sensor"]`` dict.

    Parameters
    ----------
    config : SensorConfig
        The sensor.
    client : int
        The env's PyBullet client (the lidar's ``rayTestBatch`` runs there).
    collision_mask : int
        Collision groups the lidar's rays may hit (the room's, not the vehicle's).
    """

    def __init__(self, config: SensorConfig, client: int, collision_mask: int) -> None:
        self.config = config
        self.max_range = float(config.max_range)
        self.frame_steps = config.frame_steps
        self._turns = config.kind == "depth"
        self._body_directions = camera_directions(config) if self._turns else lidar_directions(config)
        self._body_directions.setflags(write=False)
        if config.caster == "exact":
            self._caster: _ExactRays | _BulletRays | _DepthRenderer = _ExactRays(self.max_range)
        elif config.kind == "lidar":
            self._caster = _BulletRays(client, self.max_range, collision_mask)
        else:
            self._caster = _DepthRenderer(config)
        self._rng = np.random.default_rng()
        self._steps = 0
        self._frame: dict[str, Any] = {}
        self._observed = np.full(config.rays, self.max_range, dtype=np.float32)

    @property
    def rays(self) -> int:
        """Rays per frame."""
        return self._body_directions.shape[0]

    def set_room(self, room: RoomConfig, packed: np.ndarray) -> None:
        """The room changed: ``room`` and its packed boxes (:attr:`aca_gym.envs.collision.RoomGeometry.packed`)."""
        self._caster.set_room(room, packed)

    def reset(self, seed: int | None, position: tuple[float, ...], orientation: tuple[float, ...]) -> dict[str, Any]:
        """Start an episode (a new random stream when ``seed`` is given) and take its first frame."""
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_STREAM_KEY,)))
        self._steps = 0
        return self._capture(position, orientation)

    def step(self, position: tuple[float, ...], orientation: tuple[float, ...]) -> dict[str, Any]:
        """One control step later: a new frame every ``frame_steps`` steps, else the last one repeated
        with ``fresh`` False.  ``position`` (m) and ``orientation`` (quaternion x, y, z, w) are the truth."""
        self._steps += 1
        if self._steps % self.frame_steps:
            return {**self._frame, "fresh": False}
        return self._capture(position, orientation)

    def observed_ranges(self) -> np.ndarray:
        """The last frame's ranges as float32 with NaN (dropouts) read as ``max_range`` (a copy)."""
        return self._observed.copy()

    def close(self) -> None:
        """Release the depth camera's scene."""
        self._caster.close()

    def _capture(self, position: tuple[float, ...], orientation: tuple[float, ...]) -> dict[str, Any]:
        origin = np.array(position, dtype=np.float64)
        if self._turns:
            rotation = np.array(p.getMatrixFromQuaternion(orientation), dtype=np.float64).reshape(3, 3)
            directions = self._body_directions @ rotation.T
            directions.setflags(write=False)
        else:
            rotation = np.eye(3)
            directions = self._body_directions
        ranges = np.empty(self.rays)
        self._caster.cast(origin, rotation, directions, ranges)
        self._corrupt(ranges)
        self._observed[:] = np.where(np.isnan(ranges), self.max_range, ranges)
        origin.setflags(write=False)
        ranges.setflags(write=False)
        self._frame = {
            "kind": self.config.kind,
            "fresh": True,
            "time": self._steps * CONTROL_DT,
            "origin": origin,
            "directions": directions,
            "ranges": ranges,
            "max_range": self.max_range,
            "noise_std": self.config.noise_std,
        }
        return self._frame

    def _corrupt(self, ranges: np.ndarray) -> None:
        """Range noise on the returns (clipped to ``[0, max_range]``), then dropouts (NaN), in place."""
        cfg = self.config
        if cfg.noise_std > 0.0:
            noise = cfg.noise_std * self._rng.standard_normal(ranges.shape[0])
            hit = ranges < self.max_range
            ranges[hit] = np.clip(ranges[hit] + noise[hit], 0.0, self.max_range)
        if cfg.dropout > 0.0:
            ranges[self._rng.random(ranges.shape[0]) < cfg.dropout] = np.nan
