# Bitcraze Crazyflie 2.x-like nano quadrotor.
# Units: kg, kg m^2, m, N, 1/s, rad, Hz (see aca_gym/vehicle.py for each field's meaning and range).
name: crazyflie
mass: 0.027
inertia: [1.4e-5, 1.4e-5, 2.17e-5]
radius: 0.08                  # bounding sphere incl. the propellers
arm_length: 0.046
max_rotor_thrust: 0.16        # thrust/weight about 2.4
min_rotor_thrust: 0.0
yaw_torque_coefficient: 0.006
drag_coefficient: 0.6         # top speed at full tilt: g tan(0.35) / 0.6 = 6.0 m/s
vz_max: 0.8
tilt_max: 0.35
vz_gain: 4.0
attitude_gain: 200.0          # natural frequency 14 rad/s
rate_damping: 24.0            # damping ratio 0.85
yaw_gain: 4.0
yaw_rate_damping: 4.0
physics_hz: 500               # 10 substeps per 50 Hz control cycle
