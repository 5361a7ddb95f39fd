# A 3D lidar at the vehicle centre: 64 azimuths x 8 elevation rows over -30..+30 deg, level and
# world-aligned (yaw is held at 0).  Units: Hz, m, rad (see aca_gym/sensor_config.py for each field's range).
kind: lidar
caster: pybullet          # rayTestBatch; exact: ray-box intersection with the room's boxes
rate_hz: 10.0             # a frame every 5 control steps
max_range: 5.0
noise_std: 0.01           # Gaussian std on each returned range
dropout: 0.01             # fraction of rays reading NaN
beams: 64
rows: 8
elevation: [-0.5235987755982988, 0.5235987755982988]
