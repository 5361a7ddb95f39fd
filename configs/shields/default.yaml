# The shield's default: the variant that measured safest on the safety battery (docs/shield.md).
tau: 1.25              # s, the paper's critically damped horizon
step: 0.02             # s, RK4 step (the path is a segment between steps)
margin: 0.05           # m, a layer beyond r that no predicted path may enter
margin_mode: inflate
constraint_time: deepest
max_constraints: 12     # iterations per cycle; measured safest with deepest (docs/shield.md)
normal: surface        # the Minkowski sum's normal (nearest true-surface point); paper: facet
fallback: brake
fd_step: 0.001         # central-difference step, fraction of each command's limit
R: null                # diag(1/vz_max^2, 1/tilt_max^2, 1/tilt_max^2)
intervention_penalty: 0.0
model_structure: tilt-compensated   # configs/models/<vehicle>.yaml (docs/shield.md, failure classes)
horizon_per_half_rise: 2.0       # -, tau >= 2 half-rise times of the model's tilt (class (u))
return_paths: false
disturbance_observer: true       # estimate the model's acceleration error online (docs/shield.md)
observer_time_constant: 0.3      # s, its low-pass time constant
observer_axes: xyz
observer_model: scale            # thrust scale + horizontal bias (docs/shield.md, failure classes (d), (g))
observer_scale_prior: 0.3        # -, the thrust scale's uncertainty at a reset (failure classes (q), (r))
