# Shield model of the ardrone2 vehicle, identified from flight data (shields/identify.py).
# Units: k_drag, k_p1, k_p3, k_d in 1/s; k_p2 in 1/s^2; gravity in m/s^2.
# Produced by: aca-gym identify --vehicle ardrone2 --out configs/models/ardrone2.yaml --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25
vehicle: ardrone2
k_drag: 0.701175951017403
k_p1: 3.2415299106960416
k_p2: 98.75117000383247
k_p3: 0.0
k_d: 15.697404371329593
gravity: 9.81
fit:
  r2_vx: 0.9844554276776726
  r2_vy: 0.9842168359960213
  r2_vz: 0.3833201988955178
  r2_wx: 0.9938148945979948
  r2_wy: 0.9929755586662012
  r2_wz: -1.989036123939414e-05
  samples: 24000
  train_flights: 24
  test_flights: 8
  horizon: 1.25
  p_tau_error_mean: 0.30476564873823325
  p_tau_error_p95: 0.4591008822910947
  p_tau_error_max: 0.49598505842564883
command: aca-gym identify --vehicle ardrone2 --out configs/models/ardrone2.yaml --flights
  24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25
