"""Configuration of the ACA shield (:class:`ShieldConfig`) and of the model it predicts with (:class:`ModelConfig`).

Both are frozen, range-checked dataclasses (``aca_gym.config.Config``) loaded from YAML:
``configs/shields/<name>.yaml`` (``default``: the variant that measured safest on the safety battery;
``paper``: the paper's literal filter) and ``configs/models/<vehicle>.yaml`` (coefficients identified from
flight data by ``aca-gym identify``, with the fit report and the command that produced them).

The model (docs/shield.md, "The model": the paper's Eq. 12-15 with gravity restored) is::

    p' = v
    v' = -k_drag v + R(r) [0, 0, g + k_p1 (u1 - v_z)]^T - [0, 0, g]^T
    r' = w
    w' = [k_p2 (u2 - r_x) - k_d w_x,  k_p2 (u3 - r_y) - k_d w_y,  -k_p3 w_z]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from aca_gym.config import Config, param
from aca_gym.constants import GRAVITY

__all__ = [
    "FitReport",
    "ModelConfig",
    "ShieldConfig",
    "CONSTRAINT_TIMES",
    "MARGIN_MODES",
    "MAX_WEIGHT",
    "MAX_TAU",
    "HORIZON_PER_HALF_RISE",
    "NORMALS",
    "FALLBACKS",
    "MODEL_STRUCTURES",
    "OBSERVER_AXES",
    "OBSERVER_MODELS",
    "METHODS",
    "PERCEPTIONS",
    "SENSITIVITIES",
    "bundled_model",
    "load_model_config",
    "load_shield_config",
]

#: Where the halfspace constraint is placed along the predicted path.
CONSTRAINT_TIMES = ("tau", "deepest")
#: Which normal a hit's halfspace uses: the inflated facet's, or the Minkowski sum's (nearest true point).
NORMALS = ("surface", "facet")
#: How the safety margin enters: a layer the path may not enter, or an offset of c only (the paper's).
MARGIN_MODES = ("inflate", "offset")
#: The default of ``ShieldConfig.horizon_per_half_rise``: the shortest horizon the shield may look ahead, in
#: half-rise times of the model's tilt (:func:`aca_gym.shields.model.tilt_half_rise_time`): a brake acts only as
#: its tilt builds up, so a horizon shorter than the attitude loop's response cannot tell a brake that works from
#: one that does not (docs/shield.md, "A vehicle of one's own").  The bundled vehicles' half-rise times are 0.15 s
#: (ardrone2) and 0.11 s (crazyflie), far below the default tau / 2.
HORIZON_PER_HALF_RISE = 2.0
#: The longest horizon tau (s) a config accepts.
MAX_TAU = 10.0
#: The largest entry of the weight R: du^T R du must stay finite for |du| of a few units (1e308 overflowed it).
MAX_WEIGHT = 1e300
#: What the shield does when the problem is infeasible or a collision is still predicted at the end.
FALLBACKS = ("brake", "last")
#: Which filter a config selects: the ACA filter, or a baseline (:mod:`aca_gym.shields.baselines`).
METHODS = ("aca", "stop", "cp", "cbf")
#: Where the shield's obstacles come from: the env's true facets, or its own map from on-board sensor readings.
PERCEPTIONS = ("oracle", "sensed")
#: How the filter computes G = dp/du: forward-mode derivative of the rollout, or central differences.
SENSITIVITIES = ("forward", "central")
#: Which world axes the disturbance observer estimates.
OBSERVER_AXES = ("xyz", "z")
#: The disturbance observer's error model: an additive acceleration bias, or a thrust scale and a horizontal bias.
OBSERVER_MODELS = ("bias", "scale")
#: Bundled prediction models: the tilt-compensated fit (``configs/models/<vehicle>.yaml``) or the paper's Eq. 13
#: (``configs/models/eq13/<vehicle>.yaml``).
MODEL_STRUCTURES = ("tilt-compensated", "eq13")


@dataclass(frozen=True)
class FitReport(Config):
    """How well an identified model fits the flight data it was identified from (and held-out flights)."""

    r2_vx: float = param(0.0, unit="-", high=1.0, doc="R^2 of the v_x' equation (training data)")
    r2_vy: float = param(0.0, unit="-", high=1.0, doc="R^2 of the v_y' equation (training data)")
    r2_vz: float = param(0.0, unit="-", high=1.0, doc="R^2 of the v_z' equation (training data)")
    r2_wx: float = param(0.0, unit="-", high=1.0, doc="R^2 of the w_x' equation (training data)")
    r2_wy: float = param(0.0, unit="-", high=1.0, doc="R^2 of the w_y' equation (training data)")
    r2_wz: float = param(0.0, unit="-", high=1.0, doc="R^2 of the w_z' equation (training data)")
    samples: int = param(0, unit="-", low=0, doc="training samples (control cycles)")
    train_flights: int = param(0, unit="-", low=0, doc="flights used for the fit")
    test_flights: int = param(0, unit="-", low=0, doc="held-out flights used for the prediction error")
    horizon: float = param(1.25, unit="s", low=0.0, doc="prediction horizon of the error below")
    p_tau_error_mean: float = param(0.0, unit="m", low=0.0, doc="mean |p(tau) predicted - flown|, held out")
    p_tau_error_p95: float = param(0.0, unit="m", low=0.0, doc="95th percentile of that error")
    p_tau_error_max: float = param(0.0, unit="m", low=0.0, doc="largest such error")


@dataclass(frozen=True)
class ModelConfig(Config):
    """Coefficients of the shield's quadrotor model (the equations in this module's docstring).

    Bundled models: ``configs/models/<vehicle>.yaml``; ``ModelConfig.load(None)`` gives the field defaults.
    """

    config_kind: ClassVar[str | None] = "models"

    vehicle: str = param("ardrone2", doc="vehicle config the coefficients were identified on")
    k_drag: float = param(0.3, unit="1/s", low=0.0, high=50.0, doc="linear drag coefficient")
    k_p1: float = param(3.0, unit="1/s", low=0.0, high=200.0, low_open=True, doc="vertical velocity loop gain")
    k_p2: float = param(100.0, unit="1/s^2", low=0.0, high=10000.0, low_open=True, doc="attitude stiffness")
    k_p3: float = param(10.0, unit="1/s", low=0.0, high=1000.0, doc="yaw rate damping")
    k_d: float = param(15.0, unit="1/s", low=0.0, high=1000.0, doc="attitude rate damping")
    gravity: float = param(GRAVITY, unit="m/s^2", low=0.0, high=100.0, doc="gravitational acceleration g")
    tilt_compensation: bool = param(
        False,
        doc="true: the collective is divided by cos(tilt) (floored at 0.5) and cancels the vertical drag, as "
        "the onboard controller does; false: the paper's Eq. 13",
    )
    fit: FitReport | None = param(None, doc="fit quality reported by the identification")
    command: str = param("", doc="the command that produced these coefficients")

    @property
    def coefficients(self) -> tuple[float, float, float, float, float, float]:
        """``(k_drag, k_p1, k_p2, k_p3, k_d, gravity)`` in the order the compiled model expects."""
        return (self.k_drag, self.k_p1, self.k_p2, self.k_p3, self.k_d, self.gravity)


@dataclass(frozen=True)
class ShieldConfig(Config):
    """Settings of the ACA filter (docs/shield.md, "One control cycle" and "Options").

    Bundled: ``configs/shields/<name>.yaml``; ``ShieldConfig.load(None)`` loads ``default``.
    ``R`` is the diagonal of the weight matrix in physical units (1/(m/s)^2, 1/rad^2, 1/rad^2); ``None``
    means diag(1/vz_max^2, 1/tilt_max^2, 1/tilt_max^2), so each input's full range weighs the same.
    """

    config_kind: ClassVar[str | None] = "shields"
    default_config: ClassVar[str | None] = "default"

    tau: float = param(1.25, unit="s", low=0.0, high=MAX_TAU, low_open=True, doc="time horizon of the prediction")
    step: float = param(
        0.02,
        unit="s",
        low=0.0,
        high=0.02,
        low_open=True,
        doc="RK4 step of the extrapolation (the path is a segment between steps)",
    )
    margin: float = param(0.05, unit="m", low=0.0, high=1.0, doc="safety margin (see margin_mode)")
    margin_mode: str = param(
        "inflate",
        choices=MARGIN_MODES,
        doc="'inflate' (facets grown by r + margin: no predicted path may "
        "enter the margin) or 'offset' (the paper's: grown by r, c += margin)",
    )
    constraint_time: str = param(
        "deepest",
        choices=CONSTRAINT_TIMES,
        doc="'tau' (the paper's: constrain p(tau)) or 'deepest' (the deepest point of the path behind the hit facet)",
    )
    max_constraints: int = param(
        12, unit="-", low=1, high=12, doc="iterations = constraints per cycle (the paper's d = 3)"
    )
    normal: str = param(
        "surface",
        choices=NORMALS,
        doc="'surface' (from the nearest point of the true surface: the "
        "Minkowski sum's normal) or 'facet' (the paper's: the inflated facet's)",
    )
    fallback: str = param(
        "brake",
        choices=FALLBACKS,
        doc="'brake' (best of braking candidates, see docs/shield.md) or 'last' "
        "(the paper's: apply the last iterate anyway)",
    )
    fd_step: float = param(
        1e-3, unit="-", low=1e-7, high=0.1, doc="central-difference step for G, as a fraction of each command's limit"
    )
    R: tuple[float, ...] | None = param(
        None,
        low=0.0,
        low_open=True,
        high=MAX_WEIGHT,
        length=3,
        doc="diagonal of the weight matrix R (physical units)",
    )
    intervention_penalty: float = param(
        0.0, unit="-", low=0.0, high=1e6, doc="lambda: reward -= lambda du^T R du (finite: inf would make 0 * inf)"
    )
    model_structure: str = param(
        "tilt-compensated",
        choices=MODEL_STRUCTURES,
        doc="which bundled model the shield predicts with when none is given: 'tilt-compensated' "
        "(configs/models/<vehicle>.yaml) or 'eq13' (the paper's Eq. 13, configs/models/eq13/<vehicle>.yaml)",
    )
    horizon_per_half_rise: float = param(
        HORIZON_PER_HALF_RISE,
        unit="-",
        low=0.0,
        high=10.0,
        doc="the least tau, in half-rise times of the model's tilt (shields.model.tilt_half_rise_time): a shorter "
        "tau is refused (ValueError), since the horizon would not see a brake act (docs/shield.md, class (u); "
        "the bundled vehicles' floors are 0.30 s and 0.22 s, below the default method's measured 0.75 s: "
        "shields/safe_settings.py). 0 takes tau as given (the paper's filter)",
    )
    return_paths: bool = param(False, doc="put the predicted path (N, 3) into info['shield']")
    disturbance_observer: bool = param(
        True,
        doc="estimate the model's constant acceleration error online from the states seen and add it to the "
        "prediction (docs/shield.md, 'Disturbance observer'); the paper's filter: false",
    )
    observer_time_constant: float = param(
        0.3,
        unit="s",
        low=0.0,
        high=5.0,
        low_open=True,
        doc="time constant of the disturbance observer's low-pass filter",
    )
    observer_axes: str = param(
        "xyz",
        choices=OBSERVER_AXES,
        doc="which acceleration errors the observer estimates: 'xyz' (all three world axes) or 'z' (vertical only; "
        "with observer_model 'scale': the thrust scale only)",
    )
    observer_model: str = param(
        "scale",
        choices=OBSERVER_MODELS,
        doc="the observer's error model: 'bias' (a constant world-frame acceleration d, m/s^2, added to v') or "
        "'scale' (a thrust scale s, -, on the collective, estimated from the residual along the thrust, and a "
        "horizontal bias d_x, d_y from the rest; no vertical bias: at hover it cannot be told from s); "
        "docs/shield.md, Failure classes (d) and (g)",
    )
    observer_scale_prior: float = param(
        0.3,
        unit="-",
        low=0.0,
        high=0.5,
        doc="w_0: the half-width of the thrust scale's uncertainty at a reset (observer_model 'scale'): while the "
        "error left from it, w_0 (1 - K)^n after n observed cycles, is above 0.01 the shield also predicts with "
        "the scale -+ that error (the operator's path must be free and a command verified under all three); 0.3 "
        "covers mass +-15 % with a thrust error of +-10 %; 0: the estimate alone (docs/shield.md, failure classes "
        "(q), (r))",
    )
    perception: str = param(
        "oracle",
        choices=PERCEPTIONS,
        doc="'oracle' (the env's true facets, obstacle_facets) or 'sensed' (the shield's own voxel map from "
        "info['sensor']: O = occupied + unknown, docs/shield.md 'Sensed perception'; needs an env sensor)",
    )
    map_fill: float = param(
        0.0,
        unit="m",
        low=0.0,
        high=1.5,
        doc="perception 'sensed': half-size of the cube by which the map's observed free space is closed before O "
        "is taken (VoxelMap fill). 0 (default): no closing, every voxel no ray crossed is O, as the paper's O asks. "
        "A closing fills gaps between rays, but also any obstacle thinner than the gap that lies between free "
        "voxels: with 0.15 m a 2 cm slab seen edge-on was filled and hit (docs/shield.md, Sensed perception)",
    )
    sensitivities: str = param(
        "forward",
        choices=SENSITIVITIES,
        doc="how G = dp/du is computed: 'forward' (the exact derivative of the RK4 rollout) or 'central' "
        "(central differences of 6 rollouts, steps fd_step x limits)",
    )
    method: str = param(
        "aca",
        choices=METHODS,
        doc="the filter: 'aca' (the ACA filter), or a baseline (docs/shield.md, Baselines): 'stop' (brake to "
        "hover below a time to collision), 'cp' (PX4-style collision prevention), 'cbf' (control barrier QP)",
    )
    # -- stop: brake to hover when the predicted time to collision drops below stop_ttc.
    stop_ttc: float = param(
        1.0,
        unit="s",
        low=0.0,
        high=10.0,
        low_open=True,
        doc="stop: brake when the time to collision predicted under the command is below this (<= tau)",
    )
    stop_speed: float = param(
        0.1, unit="m/s", low=0.0, high=5.0, doc="stop/cp/cbf brake: horizontal speed below which the brake levels"
    )
    # -- cp: PX4-style collision prevention (CP_DIST, CP_DELAY, CP_GUIDE_ANG, CP_GO_NO_DATA, MPC_ACC_HOR, MPC_XY_P).
    cp_dist: float = param(
        0.3, unit="m", low=0.0, high=5.0, doc="cp: distance beyond the bounding sphere to keep (PX4 CP_DIST)"
    )
    cp_delay: float = param(
        0.2, unit="s", low=0.0, high=2.0, doc="cp: delay of sensing and velocity tracking (PX4 CP_DELAY)"
    )
    cp_guide_angle: float = param(
        0.5235987755982988,
        unit="rad",
        low=0.0,
        high=1.5707963267948966,
        doc="cp: the setpoint may turn by up to this toward a freer bin (PX4 CP_GUIDE_ANG, 30 deg)",
    )
    cp_go_no_data: bool = param(False, doc="cp: allow motion toward bins without data (PX4 CP_GO_NO_DATA)")
    cp_accel: float = param(
        3.0, unit="m/s^2", low=0.0, high=20.0, low_open=True, doc="cp: braking deceleration (PX4 MPC_ACC_HOR)"
    )
    cp_position_gain: float = param(
        0.95, unit="1/s", low=0.0, high=10.0, low_open=True, doc="cp: speed per metre of stopping distance (MPC_XY_P)"
    )
    cp_velocity_gain: float = param(
        2.0, unit="1/s", low=0.0, high=20.0, doc="cp: P gain from the velocity error to the commanded acceleration"
    )
    cp_bins: int = param(72, unit="-", low=4, high=360, doc="cp: horizontal range bins (PX4: 72 of 5 deg)")
    cp_range: float = param(
        10.0, unit="m", low=0.0, high=100.0, low_open=True, doc="cp: range of the bins; farther is no data"
    )
    # -- cbf: minimal change keeping h = distance - r - margin with h_dot >= -cbf_alpha h (second order).
    cbf_alpha: float = param(
        1.0, unit="1/s", low=0.0, high=50.0, low_open=True, doc="cbf: rate alpha of h_dot >= -alpha h"
    )
    cbf_alpha2: float = param(
        4.0,
        unit="1/s",
        low=0.0,
        high=50.0,
        low_open=True,
        doc="cbf: rate of the second-order barrier psi = h_dot + alpha h, psi_dot >= -alpha2 psi",
    )
    cbf_range: float = param(
        2.0, unit="m", low=0.0, high=20.0, low_open=True, doc="cbf: obstacles farther than this add no constraint"
    )
    cbf_max_constraints: int = param(6, unit="-", low=1, high=12, doc="cbf: barrier constraints (nearest obstacles)")

    def _validate(self) -> None:
        if self.step > self.tau:
            raise ValueError(f"ShieldConfig.step = {self.step:g} s must not exceed tau = {self.tau:g} s")
        if self.method == "stop" and self.stop_ttc > self.tau:
            raise ValueError(
                f"ShieldConfig.stop_ttc = {self.stop_ttc:g} s must not exceed tau = {self.tau:g} s "
                "(the time to collision is predicted over tau)"
            )


def load_model_config(model: ModelConfig | Mapping[str, Any] | str | Path) -> ModelConfig:
    """``ModelConfig.load(model)``: from itself, a mapping, a bundled name (``configs/models/``) or a path."""
    return ModelConfig.load(model)


def bundled_model(vehicle: str, structure: str = "tilt-compensated") -> ModelConfig:
    """The bundled model of ``vehicle`` in one of :data:`MODEL_STRUCTURES`.

    Raises
    ------
    ValueError
        For an unknown structure, a vehicle without a bundled model, or a file whose ``tilt_compensation``
        contradicts the folder it lies in.
    """
    if structure not in MODEL_STRUCTURES:
        raise ValueError(f"model_structure = {structure!r} must be one of {', '.join(MODEL_STRUCTURES)}")
    model = ModelConfig.load(vehicle if structure == "tilt-compensated" else f"eq13/{vehicle}")
    if model.tilt_compensation != (structure == "tilt-compensated"):
        raise ValueError(
            f"the bundled {structure} model of {vehicle!r} has tilt_compensation = {model.tilt_compensation}"
        )
    return model


def load_shield_config(config: ShieldConfig | Mapping[str, Any] | str | Path | None) -> ShieldConfig:
    """``ShieldConfig.load(config)``: from itself, a mapping, a bundled name (``configs/shields/``), a path,
    or None for ``default``."""
    return ShieldConfig.load(config)
