# The shield's default: the variant that measured safest on the safety battery (docs/shield.md).
tau: 1.25              # s, the paper's critically damped horizon
step: 0.02             # s, RK4 step (the path is a segment between steps)
margin: 0.05           # m, added to c = n^T p_col
constraint_time: deepest
max_constraints: 6
fallback: brake
fd_step: 0.001         # central-difference step, fraction of each command's limit
R: null                # diag(1/vz_max^2, 1/tilt_max^2, 1/tilt_max^2)
intervention_penalty: 0.0
return_paths: false
