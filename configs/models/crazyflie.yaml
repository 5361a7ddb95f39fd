# Shield model of the crazyflie vehicle, identified from flight data (shields/identify.py).
# Units: k_drag, k_p1, k_p3, k_d in 1/s; k_p2 in 1/s^2; gravity in m/s^2.
# Produced by: aca-gym identify --vehicle crazyflie --out configs/models/crazyflie.yaml --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25
vehicle: crazyflie
k_drag: 0.5416985793451231
k_p1: 4.274771421969147
k_p2: 202.26103916142856
k_p3: 0.0
k_d: 24.2342486645834
gravity: 9.81
fit:
  r2_vx: 0.990702003701718
  r2_vy: 0.990634408429601
  r2_vz: 0.6082501147090711
  r2_wx: 0.9999980179476486
  r2_wy: 0.9999976738409635
  r2_wz: -8.599227677930088e-06
  samples: 24000
  train_flights: 24
  test_flights: 8
  horizon: 1.25
  p_tau_error_mean: 0.20398769725796123
  p_tau_error_p95: 0.3040872139434423
  p_tau_error_max: 0.33691079049990713
command: aca-gym identify --vehicle crazyflie --out configs/models/crazyflie.yaml
  --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25
