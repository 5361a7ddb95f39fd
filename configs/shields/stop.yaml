# Baseline "stop" (docs/shield.md, Baselines): brake to hover when the time to collision predicted under the
# operator's command (the ACA model and facets, grown by r + margin) drops below stop_ttc.
method: stop
tau: 1.25              # s, prediction horizon of the time to collision
step: 0.02             # s, RK4 step
margin: 0.05           # m, facets grown by r + margin
margin_mode: inflate
model_structure: tilt-compensated
stop_ttc: 1.0          # s, in (0, tau]: brake below this predicted time to collision
stop_speed: 0.1        # m/s: the brake levels once the horizontal speed is below this
