# Baseline "cbf" (docs/shield.md, Baselines): the minimal change (same R) that keeps the second-order barrier
# of h = signed distance - r - margin with h_dot >= -cbf_alpha h, on the double integrator, solved exactly.
method: cbf
tau: 1.25              # s, only for the reported time to collision
margin: 0.1            # m beyond r (absorbs the attitude lag the double integrator ignores)
margin_mode: inflate
model_structure: tilt-compensated
R: null                # diag(1/vz_max^2, 1/tilt_max^2, 1/tilt_max^2), as ACA
cbf_alpha: 1.0         # 1/s
cbf_alpha2: 4.0        # 1/s
cbf_range: 2.0         # m: obstacles farther than this give no constraint
cbf_max_constraints: 6
stop_speed: 0.1        # m/s, the brake on an infeasible problem
