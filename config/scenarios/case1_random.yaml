# Paper scenario: Case 1, disturbance 'random' (Bao et al. 2022, Sec. 4; Tables 3-8).
name: case1_random
trajectory:
  kind: case1   # helix of MODEL_SPEC 9.1
disturbance:                  # paper: d_i = 0.1 rand(1) per NED axis, held 0.1 s (spec 3.3)
  kind: random
  amplitude: 0.1               # [m/s]
  period: 0.1                  # [s]
initial_state:
  eta: [0.0, 10.0, 0.0, 0.0, 0.0]   # [m, m, m, rad, rad] (paper; 10 m initial error in y)
  nu: [0.0, 0.0, 0.0, 0.0, 0.0]     # over ground [m/s, rad/s]
duration: 100.0                     # [s]
dt: 0.01                            # plant and inner-loop step [s]
seed: 0                             # guidance swarm and random current
model_error:                        # nominal = truth scaled (1.0 = exact model)
  added_mass_scale: 1.0
  damping_scale: 1.0
