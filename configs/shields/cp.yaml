# Baseline "cp" (docs/shield.md, Baselines): PX4-style collision prevention.  The command's steady-state
# velocity setpoint is limited per range bin (72 horizontal + up + down, from the env's geometry) to what can
# stop within the remaining distance, then mapped back to (vz, roll, pitch).
method: cp
tau: 1.25              # s, only for the reported time to collision
margin: 0.0            # m, the bins measure to the facets grown by r + margin (cp_dist is the keep-out)
margin_mode: inflate
model_structure: tilt-compensated
cp_dist: 0.3           # m beyond the bounding sphere (PX4 CP_DIST)
cp_delay: 0.2          # s (PX4 CP_DELAY; PX4's default 0.4 s includes sensor latency, none here)
cp_guide_angle: 0.5235987755982988   # rad = 30 deg (PX4 CP_GUIDE_ANG)
cp_go_no_data: false   # PX4 CP_GO_NO_DATA
cp_accel: 3.0          # m/s^2 (PX4 MPC_ACC_HOR; the vehicle reaches g tan(0.4) = 4.1)
cp_position_gain: 0.95 # 1/s (PX4 MPC_XY_P)
cp_velocity_gain: 2.0  # 1/s, velocity error -> acceleration
cp_bins: 72            # horizontal bins of 5 deg
cp_range: 10.0         # m, farther is no data
