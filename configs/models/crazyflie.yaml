# Shield model of the crazyflie vehicle, identified from flight data (shields/identify.py).
# Structure: tilt-compensated collective.
# Units: k_drag, k_p1, k_p3, k_d in 1/s; k_p2 in 1/s^2; gravity in m/s^2.
# Produced by: aca-gym identify --vehicle crazyflie --out configs/models/crazyflie.yaml --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25 --structure tilt-compensated
vehicle: crazyflie
tilt_compensation: true
k_drag: 0.5990315914076637
k_p1: 4.0150388085872235
k_p2: 202.26197123889514
k_p3: 0.0
k_d: 24.234350350780883
gravity: 9.81
fit:
  r2_vx: 0.9999828177341723
  r2_vy: 0.9999828230106556
  r2_vz: 0.9999999233974615
  r2_wx: 0.9999980350130552
  r2_wy: 0.9999976783717516
  r2_wz: -8.6703446786629e-06
  samples: 24000
  train_flights: 24
  test_flights: 8
  horizon: 1.25
  p_tau_error_mean: 0.025707365540289594
  p_tau_error_p95: 0.07192100939349655
  p_tau_error_max: 0.11609795948172835
command: aca-gym identify --vehicle crazyflie --out configs/models/crazyflie.yaml
  --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25 --structure
  tilt-compensated
