# Parrot AR.Drone 2.0-like quadrotor (the paper's vehicle), with its indoor hull.
# Units: kg, kg m^2, m, N, 1/s, rad, Hz (see aca_gym/vehicle.py for each field's meaning and range).
name: ardrone2
mass: 0.42
inertia: [0.0045, 0.0045, 0.0080]
radius: 0.3                   # bounding sphere incl. the hull
arm_length: 0.18
max_rotor_thrust: 2.2         # thrust/weight about 2.1
min_rotor_thrust: 0.0
yaw_torque_coefficient: 0.016
drag_coefficient: 0.8         # top speed at full tilt: g tan(0.4) / 0.8 = 5.2 m/s
vz_max: 1.0
tilt_max: 0.4                 # the paper's aggressive mode
vz_gain: 3.0
attitude_gain: 100.0          # natural frequency 10 rad/s
rate_damping: 16.0            # damping ratio 0.8
yaw_gain: 4.0
yaw_rate_damping: 4.0
physics_hz: 250               # 5 substeps per 50 Hz control cycle
