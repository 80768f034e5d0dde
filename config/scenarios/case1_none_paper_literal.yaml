# Case 1, no disturbance, on the paper-literal vehicle (C_A = 0): with CONTROLLER=
# mpc_apso_ntsmc_paper_literal the +-20 N m bounds of Table 2 hold (MODEL_SPEC 2.9 option 2).
name: case1_none_paper_literal
trajectory:
  kind: case1   # helix of MODEL_SPEC 9.1
disturbance:
  kind: none
initial_state:
  eta: [0.0, 10.0, 0.0, 0.0, 0.0]   # [m, m, m, rad, rad] (paper; 10 m initial error in y)
  nu: [0.0, 0.0, 0.0, 0.0, 0.0]     # over ground [m/s, rad/s]
duration: 100.0                     # [s]
dt: 0.01                            # plant and inner-loop step [s]
seed: 0                             # guidance swarm and random current
model_error:                        # nominal = truth scaled (1.0 = exact model)
  added_mass_scale: 1.0
  damping_scale: 1.0
vehicle: vehicle_paper_literal.yaml         # coriolis: rigid_only
