# A forward depth camera at the vehicle centre looking along the body's +x axis (it tilts with roll and
# pitch), 32 x 24 pixels over a 90 deg horizontal field of view, one ray per pixel.
# Units: Hz, m, px, rad (see aca_gym/sensor_config.py for each field's range).
kind: depth
caster: pybullet          # TinyRenderer depth buffer; exact: ray-box intersection along the pixel rays
rate_hz: 10.0             # a frame every 5 control steps
max_range: 5.0
noise_std: 0.01           # Gaussian std on each returned range
dropout: 0.01             # fraction of rays reading NaN
width: 32
height: 24
fov: 1.5707963267948966   # horizontal; vertical = 2 atan(tan(fov / 2) * height / width)
