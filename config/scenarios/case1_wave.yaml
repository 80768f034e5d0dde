# Paper scenario: Case 1, disturbance 'wave' (Bao et al. 2022, Sec. 4; Tables 3-8).
name: case1_wave
trajectory:
  kind: case1   # helix of MODEL_SPEC 9.1
disturbance:                  # paper: d_i = 0.1 sin(pi/8 t) + 0.1 per NED axis [m/s]
  kind: wave_current
  amplitude: 0.1               # [m/s]
  omega: 0.39269908169872414   # pi/8 [rad/s]
  offset: 0.1                  # [m/s]
initial_state:
  eta: [0.0, 10.0, 0.0, 0.0, 0.0]   # [m, m, m, rad, rad] (paper; 10 m initial error in y)
  nu: [0.0, 0.0, 0.0, 0.0, 0.0]     # over ground [m/s, rad/s]
duration: 100.0                     # [s]
dt: 0.01                            # plant and inner-loop step [s]
seed: 0                             # guidance swarm and random current
model_error:                        # nominal = truth scaled (1.0 = exact model)
  added_mass_scale: 1.0
  damping_scale: 1.0
