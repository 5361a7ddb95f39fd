"""``ACAShield``: the ACA filter as a Gymnasium action-shielding wrapper.

    env = ACAShield(gymnasium.make("ACARoom-v0"))          # configs/shields/default.yaml
    env = ACAShield(gymnasium.make("ACARoom-v0"), config="paper")   # the paper's literal filter
    env = ACAShield(gymnasium.make("ACARoom-v0"), config="cbf")     # a baseline: stop, cp or cbf
    env = ACAShield(gymnasium.make("ACARoom-v0"), obstacles=FixedFacets(wall))   # avoid these facets only
    env = ACAShield(gymnasium.make("ACARoom-v0", sensor="lidar"), perception="sensed")   # its own map

The wrapper takes the env's normalised actions in [-1, 1]^3, converts them to physical commands
(``action * command_limits``), lets :class:`~aca_gym.shields.filter.ACAFilter` change them minimally, and
steps the env with the result.  When no collision is predicted the very action object it was given is
passed on.  ``info["shield"]`` of every step holds:

=======================  ==========================================================================
``delta_u``              float64 (3,): du in physical units (m/s, rad, rad); exactly 0 on pass-through
``delta_u_norm``         its Euclidean norm
``delta_u_cost``         du^T R du (-)
``intervened``           bool: a collision was predicted under the operator's command
``fallback``             bool: the braking fallback was used (infeasible or still colliding)
``action``               the normalised action actually applied (float32 (3,))
``constraints``          halfspace constraints built this step (0 on pass-through)
``active_constraints``   rows (halfspaces, bounds) active at the solution
``time_to_collision``    s, first predicted hit under the operator's command (inf if none)
``episode_interventions``, ``episode_fallbacks``   counts since the last reset
``predicted_path``       (N + 1, 3) m under the applied command, only with ``return_paths=True``
``map_update_s``         sensed only: s spent integrating this step's ``info["sensor"]`` (0 if stale)
``map_frames``           sensed only: sensor frames in the map since the last reset
=======================  ==========================================================================

It reads the env only through the protocol of :mod:`aca_gym.shields.protocol` (never importing
``aca_gym.envs``) and its geometry only through its obstacle source (:mod:`aca_gym.shields.obstacles`; by
default the env's ``obstacle_facets``), which it re-reads on every reset (scenarios may redraw the room).
With ``perception="sensed"`` it never reads the env's geometry: it keeps its own voxel map
(:class:`~aca_gym.shields.perception.SensedMap`), built from ``info["sensor"]`` on every reset and updated
after every step, and the filter searches its hits on that map.
It is picklable (SB3 ``SubprocVecEnv``) if its env and source are.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium
import numpy as np

from aca_gym.constants import ACTION_TOLERANCE, CONTROL_DT
from aca_gym.model_registry import resolve_model
from aca_gym.shields.baselines import filter_class
from aca_gym.shields.chain import check_inner_chain
from aca_gym.shields.config import (
    ModelConfig,
    ShieldConfig,
    bundled_model,
    load_model_config,
    load_shield_config,
)
from aca_gym.shields.obstacles import EnvFacets, ObstacleSource, check_source
from aca_gym.shields.perception import SensedMap
from aca_gym.shields.protocol import (
    check_protocol,
    read_limits,
    read_radius,
    read_state,
    read_vehicle_name,
)
from aca_gym.shields.safe_settings import check_settings
from aca_gym.user_warnings import warn_user

__all__ = ["ACAShield"]

#: Filters that can search their hits on the sensed map (the others read facet arrays directly).
_SENSED_METHODS = ("aca", "stop")


def _model_of(base: Any, structure: str) -> ModelConfig:
    """The model of the env's vehicle when none is given: a registered resolver's (:mod:`aca_gym.model_registry`;
    ``import aca_gym`` identifies one for a vehicle of the user's own), else the bundled one of its name."""
    resolved = resolve_model(base, structure)
    if resolved is not None:
        return load_model_config(resolved)
    name = read_vehicle_name(base)
    try:
        return bundled_model(name, structure)
    except ValueError as exc:
        raise ValueError(
            f"model: no model for vehicle {name!r} ({exc}); identify one with `aca-gym identify --vehicle "
            "FILE.yaml --out MODEL.yaml` and pass ACAShield(env, model='MODEL.yaml')"
        ) from None


class ACAShield(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """Shield an env's actions with the ACA filter.

    Parameters
    ----------
    env : gymnasium.Env
        An env whose ``unwrapped`` provides the protocol (state, robot_radius, command_limits,
        vehicle_name, and obstacle_facets unless ``obstacles`` is given).  Wrappers between the shield and
        ``env.unwrapped`` must pass each command unchanged for one control step, or be ``Autoreset`` over an
        env with ``reset_count``; any other is refused (:mod:`aca_gym.shields.chain`).  Any wrapper may sit
        outside the shield.
    tau : float, optional
        Time horizon (s); default from ``config`` (1.25 s).  The default method accepts [1.25, 5] s (at least
        ``horizon_per_half_rise`` half-rise times of the vehicle's tilt), the horizons measured safe; other
        methods (0, 10] s (:mod:`aca_gym.shields.safe_settings`).
    margin : float, optional
        Safety margin (m): a layer beyond r that no predicted path may enter (or, with ``margin_mode="offset"``,
        the paper's increase of c); the default method accepts [0.05, 0.3] m, others [0, 1] m.
    R : array_like, optional
        Weight of du^T R du: a positive diagonal (3,) or an SPD (3, 3) matrix in physical units;
        default diag(1/vz_max^2, 1/tilt_max^2, 1/tilt_max^2).
    constraint_time : {"deepest", "tau"}, optional
        Where the halfspace constraint is placed; ``"tau"`` is the paper's.
    max_constraints : int, optional
        Iterations (= constraints) per step, in [1, 12]; the paper's is 3.
    model : ModelConfig, mapping, str or Path, optional
        The prediction model; default: the bundled model of ``vehicle_name`` in the config's
        ``model_structure`` (``configs/models/<vehicle_name>.yaml``, tilt-compensated; the paper's filter:
        ``configs/models/eq13/<vehicle_name>.yaml``), identified coefficients.
    return_paths : bool, optional
        Add ``predicted_path`` to ``info["shield"]``.
    intervention_penalty : float, optional
        lambda >= 0: the reward is reduced by lambda du^T R du.
    config : ShieldConfig, mapping, str or Path, optional
        Base settings (a bundled name such as ``"default"`` or ``"paper"``, or a YAML path); the keyword
        arguments above override its fields.  Its ``method`` selects the filter: ``"aca"`` (the ACA filter)
        or a baseline (``"stop"``, ``"cp"``, ``"cbf"``: :mod:`aca_gym.shields.baselines`; bundled as
        ``config="stop"`` etc.), each filling the same ``info["shield"]`` record.
    obstacles : ObstacleSource, optional
        Where the geometry comes from: any object with ``facets(inflate) -> (F, 3, 3)`` (m, normals into
        free space), read on every reset, e.g. :class:`~aca_gym.shields.obstacles.FixedFacets` or a
        :class:`~aca_gym.room.RoomConfig`; default ``EnvFacets(env)``, the env's ``obstacle_facets``.
    perception : {"oracle", "sensed"}, optional
        ``"oracle"`` (default): the obstacle source above.  ``"sensed"``: the shield's own voxel map from the
        env's ``info["sensor"]`` (make the env with ``sensor="lidar"`` or ``"depth"``); O = occupied and
        unknown space; ``obstacle_facets`` is never called.  The ACA filter and the ``stop`` baseline only.
    sensitivities : {"forward", "central"}, optional
        How G = dp/du is computed (:class:`~aca_gym.shields.filter.ACAFilter`); default ``"forward"``.
    **overrides
        Any other :class:`~aca_gym.shield_config.ShieldConfig` field (``step``, ``normal``, ``fallback``,
        ``fd_step``).

    Raises
    ------
    ValueError
        Naming the parameter and its allowed range, for any bad setting; on reset, naming ``obstacles``
        if the source returns anything but finite (F, 3, 3) facets.
        Naming the wrapper, for an inner wrapper that holds, repeats or changes the command, or resets the
        env unseen (:mod:`aca_gym.shields.chain`).
    TypeError
        If the env does not provide the protocol, or ``obstacles`` has no ``facets`` method.
    """

    #: A shield beneath another applies only commands it checked itself (:mod:`aca_gym.shields.chain`).
    shield_transparent = True

    def __init__(
        self,
        env: gymnasium.Env,
        tau: float | None = None,
        margin: float | None = None,
        R: Any = None,
        constraint_time: str | None = None,
        max_constraints: int | None = None,
        model: ModelConfig | Mapping[str, Any] | str | Path | None = None,
        return_paths: bool | None = None,
        intervention_penalty: float | None = None,
        config: ShieldConfig | Mapping[str, Any] | str | Path | None = None,
        obstacles: ObstacleSource | None = None,
        perception: str | None = None,
        sensitivities: str | None = None,
        **overrides: Any,
    ) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(
            self,
            tau=tau,
            margin=margin,
            R=R,
            constraint_time=constraint_time,
            max_constraints=max_constraints,
            model=model,
            return_paths=return_paths,
            intervention_penalty=intervention_penalty,
            config=config,
            obstacles=obstacles,
            perception=perception,
            sensitivities=sensitivities,
            **overrides,
        )
        gymnasium.Wrapper.__init__(self, env)
        base = env.unwrapped
        check_inner_chain(env, counts_resets=hasattr(base, "reset_count"))
        #: The env's ``reset_count`` when the shield last read its obstacles (None: the env counts no resets);
        #: compared each step, so a reset beneath the shield (an inner Autoreset, a call of
        #: env.unwrapped.reset()) makes it re-read the room.
        self._reset_count: int | None = None
        changes = {
            key: value
            for key, value in dict(
                tau=tau,
                margin=margin,
                constraint_time=constraint_time,
                max_constraints=max_constraints,
                return_paths=return_paths,
                intervention_penalty=intervention_penalty,
                perception=perception,
                sensitivities=sensitivities,
                **overrides,
            ).items()
            if value is not None
        }
        cfg = load_shield_config(config)
        self.config = cfg.replace(**changes) if changes else cfg
        self.sensed = self.config.perception == "sensed"
        if self.sensed and obstacles is not None:
            raise ValueError("obstacles cannot be given with perception='sensed' (the shield's map is the source)")
        if self.sensed and self.config.method not in _SENSED_METHODS:
            raise ValueError(
                f"perception='sensed' works with method {' or '.join(_SENSED_METHODS)}, not {self.config.method!r} "
                "(that baseline reads the facets themselves)"
            )
        check_protocol(env, facets=obstacles is None and not self.sensed)
        self.obstacles: ObstacleSource | None = (
            None if self.sensed else (EnvFacets(env) if obstacles is None else check_source(obstacles))
        )
        declarer = base if obstacles is None else obstacles
        if self.obstacles is not None and not hasattr(declarer, "enclosure_facets"):
            warn_user(
                f"the obstacle source {self.obstacles!r} declares no enclosure_facets: none of its facets is "
                "treated as the room's boundary (a convex enclosure), so a path that leaves a room beyond a "
                "wall's triangle is not seen; give it the attribute (the number of leading facets that bound "
                "the room, docs/api.md)"
            )
        limits = read_limits(base)
        self.model = load_model_config(model) if model is not None else _model_of(base, self.config.model_structure)
        check_settings(self.config, self.model)
        self._weight = R if R is not None else self.config.R
        #: The filter class the config's ``method`` selects (``aca``: ACAFilter; baselines: shields.baselines).
        self.filter_class = filter_class(self.config.method)
        self.filter = self._make_filter(limits, read_radius(base))
        self.command_limits = limits
        #: The shield's map (perception="sensed"), made on the first reset; None for the oracle.
        self.sensed_map: SensedMap | None = None
        self._facets_ready = False
        self.episode_interventions = 0
        self.episode_fallbacks = 0

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """Reset the env (seed and options passed through) and re-read the obstacle source (grown by r, and true)."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._start_episode(info)
        return obs, info

    def _start_episode(self, info: Mapping[str, Any]) -> None:
        """A new filter on the episode's obstacles (or a new map from ``info["sensor"]``), counters at zero."""
        base = self.env.unwrapped
        self.filter = self._make_filter(self.command_limits, read_radius(base))
        if self.sensed:
            self._reset_map(info)
        else:
            try:
                self.filter.set_source(self.obstacles)
            except ValueError as exc:
                grow = self.filter.detection_inflate
                raise ValueError(
                    f"the obstacle source's facets for the shield (grown by {grow:g} m: robot_radius "
                    f"{self.filter.robot_radius:g} m, margin {self.config.margin:g} m) are refused: {exc}"
                ) from exc
        self._facets_ready = True
        self._reset_count = getattr(base, "reset_count", None)
        self.episode_interventions = 0
        self.episode_fallbacks = 0

    def _reset_beneath(self) -> bool:
        """Whether an inner wrapper reset the env since the shield last read its obstacles."""
        return self._reset_count is not None and self.env.unwrapped.reset_count != self._reset_count

    def _make_filter(self, limits: np.ndarray, radius: float):
        period = float(getattr(self.env.unwrapped, "control_dt", CONTROL_DT))
        return self.filter_class(
            self.model,
            self.config,
            limits,
            radius,
            self._weight,
            sensitivities=self.config.sensitivities,
            control_period=period,
        )

    def _reset_map(self, info: Mapping[str, Any]) -> None:
        """A new map from the reset's ``info["sensor"]``, centred on the sensor origin, as the filter's geometry."""
        reading = info.get("sensor")
        if reading is None:
            raise ValueError(
                "perception='sensed' needs info['sensor']: make the env with sensor='lidar' or 'depth' "
                "(gymnasium.make('ACARoom-v0', sensor='lidar'))"
            )
        if self.sensed_map is None:
            inflate = self.filter.detection_inflate
            self.sensed_map = SensedMap(
                start_bubble=inflate + 0.1, max_distance=max(0.5, inflate + 0.15), fill=self.config.map_fill
            )
        self.sensed_map.reset(reading["origin"], reading)
        self.filter.set_geometry(self.sensed_map.geometry)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Shield ``action`` (normalised, [-1, 1]^3), step the env with the result, report in info["shield"]."""
        if not self._facets_ready:
            raise RuntimeError("ACAShield.step() called before reset(): the obstacles are read on reset")
        if self._reset_beneath():
            if self.sensed:
                raise RuntimeError(
                    "the env was reset beneath the sensed shield outside a step: reset it through the shield"
                )
            self._start_episode({})
        normalised = self._check_action(action)
        decision = self.filter.decide(read_state(self.env.unwrapped), normalised * self.command_limits)
        if decision.intervened:
            applied = np.clip(decision.command / self.command_limits, -1.0, 1.0).astype(np.float32)
            self.episode_interventions += 1
            self.episode_fallbacks += int(decision.fallback)
        else:
            applied = action
        obs, reward, terminated, truncated, info = self.env.step(applied)
        restarted = self._reset_beneath()
        if restarted:  # an inner Autoreset began a new episode: its room, its state (its reading is the map's first)
            self._start_episode(info)
        if self.config.intervention_penalty > 0.0:
            reward = float(reward) - self.config.intervention_penalty * decision.delta_u_cost
        shield = {
            "delta_u": decision.delta_u,
            "delta_u_norm": math.sqrt(float(decision.delta_u @ decision.delta_u)),
            "delta_u_cost": decision.delta_u_cost,
            "intervened": decision.intervened,
            "fallback": decision.fallback,
            "action": applied,
            "constraints": decision.constraints,
            "active_constraints": decision.active_constraints,
            "time_to_collision": decision.time_to_collision,
            "episode_interventions": self.episode_interventions,
            "episode_fallbacks": self.episode_fallbacks,
        }
        if self.config.return_paths:
            shield["predicted_path"] = decision.path
        if self.sensed and not restarted:
            reading = info.get("sensor")
            if reading is None:
                raise ValueError("perception='sensed' needs info['sensor'] on every step; this step's info has none")
            t0 = time.perf_counter()
            self.sensed_map.update(reading)
            shield["map_update_s"] = time.perf_counter() - t0
            shield["map_frames"] = self.sensed_map.frames
        info = dict(info)
        info["shield"] = shield
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ helpers
    def _check_action(self, action: Any) -> np.ndarray:
        try:
            arr = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise TypeError(f"action must be numeric (normalised vz, roll, pitch in [-1, 1]), got {action!r}") from err
        if arr.shape != (3,):
            raise ValueError(f"action must have shape (3,) (normalised vz, roll, pitch), got {arr.shape}")
        # Scalar tests, cheaper than np.all/np.any on every control step.  Each component is compared on its
        # own: NaN fails every comparison (max() would drop it), inf exceeds the bound.
        a0, a1, a2 = abs(float(arr[0])), abs(float(arr[1])), abs(float(arr[2]))
        bound = 1.0 + ACTION_TOLERANCE
        if not (a0 <= bound and a1 <= bound and a2 <= bound):
            raise ValueError(f"action = {arr.tolist()} must be finite and lie in [-1, 1]^3")
        return arr if a0 <= 1.0 and a1 <= 1.0 and a2 <= 1.0 else np.clip(arr, -1.0, 1.0)
