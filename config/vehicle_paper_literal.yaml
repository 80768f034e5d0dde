# Paper-literal vehicle (MODEL_SPEC 2.9 option 2): identical to vehicle.yaml but with
# coriolis: rigid_only (C_A = 0, no Munk moments), so the +-20 N m moment bounds of
# Table 2 are feasible. Used by the case*_none_paper_literal scenarios.
vehicle:
  mass: 183.0                                         # m [kg]
  inertia_y: 56.1                                     # I_y [kg m^2]
  inertia_z: 54.5                                     # I_z [kg m^2]
  added_mass: [35.78, 159.26, 151.31, 39.29, 41.71]   # -X_udot..-N_rdot [kg, kg m^2]
  linear_damping: [5.77, 37.13, 35.94, 10.71, 9.96]   # -X_u..-N_r [kg/s, kg m^2/s]
  quadratic_damping: [17.77, 150.23, 147.76, 26.55, 26.71]  # -X_u|u|.. [kg/m, kg m^2]
  gravity: 9.81                                       # g [m/s^2]
  weight: 1795.23                                     # W = m g [N]
  buoyancy: 1795.23                                   # B [N], neutral (Assumption 1)
  r_b: [0.0, 0.0, -0.02]                              # CB w.r.t. CG, body FRD [m] (spec 2.7)
  coriolis: rigid_only                                # paper-literal: no added-mass Coriolis (spec 2.9)
thrusters:
  l_y: 0.8                    # arm of the two sway thrusters at x = +-l_y [m] (spec 2.7)
  l_z: 0.8                    # arm of the two heave thrusters at x = +-l_z [m]
  t_min: [-90.0, -90.0, -90.0, -90.0, -90.0]   # reverse thrust limit [N] (9 kgf)
  t_max: [135.0, 135.0, 135.0, 135.0, 135.0]   # forward thrust limit [N] (13.5 kgf)
