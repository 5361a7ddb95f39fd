# Shield model of the ardrone2 vehicle, identified from flight data (shields/identify.py).
# Structure: tilt-compensated collective.
# Units: k_drag, k_p1, k_p3, k_d in 1/s; k_p2 in 1/s^2; gravity in m/s^2.
# Produced by: aca-gym identify --vehicle ardrone2 --out configs/models/ardrone2.yaml --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25 --structure tilt-compensated
vehicle: ardrone2
tilt_compensation: true
k_drag: 0.797794229002103
k_p1: 2.9932304983674958
k_p2: 99.05419838125636
k_p3: 0.0
k_d: 15.742780638352789
gravity: 9.81
fit:
  r2_vx: 0.9999037696559466
  r2_vy: 0.9999072415247854
  r2_vz: 0.9986422014326051
  r2_wx: 0.9944334937215416
  r2_wy: 0.9937119706373669
  r2_wz: -1.0926156633894735e-05
  samples: 24000
  train_flights: 24
  test_flights: 8
  horizon: 1.25
  p_tau_error_mean: 0.04202407828115617
  p_tau_error_p95: 0.11757535560793764
  p_tau_error_max: 0.14568623170132988
command: aca-gym identify --vehicle ardrone2 --out configs/models/ardrone2.yaml
  --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25 --structure
  tilt-compensated
