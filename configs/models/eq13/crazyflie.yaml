# Shield model of the crazyflie vehicle, identified from flight data (shields/identify.py).
# Units: k_drag, k_p1, k_p3, k_d in 1/s; k_p2 in 1/s^2; gravity in m/s^2.
# Produced by: aca-gym identify --vehicle crazyflie --out configs/models/crazyflie.yaml --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25
vehicle: crazyflie
k_drag: 0.5245822362359823
k_p1: 4.295777907033556
k_p2: 202.26197123889514
k_p3: 0.0
k_d: 24.234350350780883
gravity: 9.81
fit:
  r2_vx: 0.9893028177523729
  r2_vy: 0.9892515422293578
  r2_vz: 0.6038365204427938
  r2_wx: 0.9999980350130552
  r2_wy: 0.9999976783717516
  r2_wz: -8.6703446786629e-06
  samples: 24000
  train_flights: 24
  test_flights: 8
  horizon: 1.25
  p_tau_error_mean: 0.2209256097030569
  p_tau_error_p95: 0.34589816915512983
  p_tau_error_max: 0.384211243357118
command: aca-gym identify --vehicle crazyflie --out configs/models/crazyflie.yaml
  --flights 24 --test-flights 8 --seconds 20.0 --seed 0 --horizon 1.25
