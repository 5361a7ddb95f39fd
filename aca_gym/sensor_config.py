"""On-board range sensors: a 3D lidar or a forward depth camera, read into ``info["sensor"]``.

A :class:`SensorConfig` is given to the env as ``gymnasium.make("ACARoom-v0", sensor="lidar")`` (a string
picks that kind's bundled default, ``configs/sensors/<kind>.yaml``), as a mapping (its ``kind`` picks the
bundled default, the other keys replace its values) or as a ``sensor:`` block of a scenario or vehicle
YAML::

    SensorConfig.load("lidar")
    SensorConfig.load({"kind": "depth", "width": 64, "height": 48, "dropout": 0.0})

Every field has a unit and a range; a field of the other kind (``beams`` on a depth camera) is a
ValueError naming it.  The env turns each frame into rays (docs/env.md, "Sensors"): ``origin`` (m),
unit ``directions`` (world frame) and ``ranges`` (m; ``max_range``: no return; NaN: a dropout).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from aca_gym.config import Config, config_file, load_yaml, param
from aca_gym.constants import CONTROL_HZ

__all__ = ["SensorConfig", "SENSOR_KINDS", "SENSOR_CASTERS", "coerce_sensor"]

#: The sensor kinds, each with a bundled default ``configs/sensors/<kind>.yaml``.
SENSOR_KINDS = ("lidar", "depth")
#: How the ranges are computed: ``pybullet`` (lidar: ``rayTestBatch``; depth: the TinyRenderer depth
#: buffer) or ``exact`` (exact ray-box intersection with the room's boxes along the same rays).
SENSOR_CASTERS = ("pybullet", "exact")
#: Fields that only one kind uses (the other kind must leave them at their defaults).
_KIND_FIELDS = {"lidar": ("beams", "rows", "elevation"), "depth": ("width", "height", "fov")}


@dataclass(frozen=True)
class SensorConfig(Config):
    """One on-board range sensor: its kind, frame rate, range, noise, dropout and geometry.

    Bundled: ``configs/sensors/lidar.yaml`` and ``depth.yaml``; :meth:`load` of a mapping starts from the
    bundled default of its ``kind``.
    """

    config_kind: ClassVar[str | None] = "sensors"

    kind: str = param("lidar", choices=SENSOR_KINDS, doc="lidar (3D scanner) or depth (forward camera)")
    caster: str = param(
        "pybullet",
        choices=SENSOR_CASTERS,
        doc="pybullet (lidar: rayTestBatch; depth: TinyRenderer depth buffer) or exact (ray-box intersection)",
    )
    rate_hz: float = param(
        10.0,
        unit="Hz",
        low=0.0,
        low_open=True,
        high=float(CONTROL_HZ),
        doc="frame rate; a frame every round(50 / rate_hz) control steps from reset",
    )
    max_range: float = param(
        5.0, unit="m", low=0.1, high=100.0, doc="longest range; a ray without a return within it reads this"
    )
    noise_std: float = param(
        0.01, unit="m", low=0.0, high=1.0, doc="std of Gaussian noise on each returned range (clipped to [0, max])"
    )
    dropout: float = param(
        0.01, unit="-", low=0.0, high=1.0, high_open=True, doc="fraction of rays that read NaN (no information)"
    )
    beams: int = param(64, unit="-", low=1, high=4096, doc="lidar: azimuths per row, evenly over 360 deg")
    rows: int = param(8, unit="-", low=1, high=256, doc="lidar: elevation rows, evenly over elevation")
    elevation: tuple[float, ...] = param(
        (-math.pi / 6.0, math.pi / 6.0),
        unit="rad",
        low=-math.pi / 2.0,
        high=math.pi / 2.0,
        length=2,
        doc="lidar: lowest and highest row's elevation above the horizontal",
    )
    width: int = param(32, unit="px", low=1, high=1024, doc="depth: image width (one ray per pixel)")
    height: int = param(24, unit="px", low=1, high=1024, doc="depth: image height")
    fov: float = param(
        math.pi / 2.0, unit="rad", low=0.05, high=3.0, doc="depth: horizontal field of view (vertical from the aspect)"
    )

    def _validate(self) -> None:
        low, high = self.elevation
        if low > high:
            raise ValueError(f"SensorConfig.elevation = [{low:g}, {high:g}] rad: the first must be <= the second")
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        for kind, names in _KIND_FIELDS.items():
            if kind == self.kind:
                continue
            for name in names:
                if getattr(self, name) != defaults[name]:
                    raise ValueError(
                        f"SensorConfig.{name} applies to kind {kind!r} only, not to kind {self.kind!r}; "
                        f"the {self.kind} keys are {', '.join(_KIND_FIELDS[self.kind])}"
                    )

    @property
    def rays(self) -> int:
        """Rays per frame: ``beams * rows`` (lidar) or ``width * height`` (depth)."""
        return self.beams * self.rows if self.kind == "lidar" else self.width * self.height

    @property
    def frame_steps(self) -> int:
        """Control steps between frames: ``round(50 / rate_hz)``, at least 1."""
        return max(1, round(CONTROL_HZ / self.rate_hz))

    @classmethod
    def load(cls, source: SensorConfig | str | Path | Mapping[str, Any] | Any = None) -> SensorConfig:
        """A bundled sensor (``lidar``, ``depth``), a YAML file, a mapping or an instance.

        A mapping needs ``kind``; its other keys replace those of that kind's bundled default.  ``None``
        is a ValueError (the env treats an absent sensor as no sensor).
        """
        if source is None:
            raise ValueError(f"SensorConfig.load needs a kind ({', '.join(SENSOR_KINDS)}), a mapping or a YAML path")
        if isinstance(source, (str, Path)) and not isinstance(source, cls):
            path = config_file(cls.config_kind, source)
            data = load_yaml(path)
            if str(source) in SENSOR_KINDS:
                return cls.from_dict(data, where=str(path))
            return cls._from_kind_default(data, where=str(path))
        if isinstance(source, Mapping):
            return cls._from_kind_default(source, where=cls.__name__)
        return super().load(source)

    @classmethod
    def _from_kind_default(cls, data: Mapping[str, Any], where: str) -> SensorConfig:
        """``data`` (which names its ``kind``) over the bundled default of that kind."""
        if not isinstance(data, Mapping):
            raise TypeError(f"{where} must be a mapping, got {type(data).__name__}")
        kind = data.get("kind")
        if kind is None:
            raise ValueError(f"{where}: the key 'kind' is required ({', '.join(SENSOR_KINDS)})")
        if kind not in SENSOR_KINDS:
            raise ValueError(f"{where}.kind = {kind!r} must be one of {', '.join(map(repr, SENSOR_KINDS))}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known, key=str)
        if unknown:
            raise ValueError(f"{where}: unknown key {unknown[0]!r}; known keys: {', '.join(sorted(known))}")
        base = cls.load(kind).to_dict()
        return cls.from_dict({**base, **data}, where=where)


def coerce_sensor(value: Any, label: str) -> SensorConfig | None:
    """The ``sensor:`` field of a scenario or vehicle: None, a kind, a YAML path, a mapping or a config."""
    if value is None or isinstance(value, SensorConfig):
        return value
    if isinstance(value, (str, Path, Mapping)):
        try:
            return SensorConfig.load(value)
        except (ValueError, TypeError) as exc:
            raise type(exc)(f"{label}: {exc}") from None
    raise TypeError(f"{label} must be a sensor kind ({', '.join(SENSOR_KINDS)}), a mapping or null, got {value!r}")
