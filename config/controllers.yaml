# Controller combinations: guidance (outer loop) + velocity controller (inner loop).
# Names used by `make run CONTROLLER=...` and the scenario runner. Guidance profiles are
# those of auv_guidance_mpc.mpc.PROFILES (paper | improved | pso | qp); any other key under
# `guidance` overrides an MpcConfig / PsoConfig field.
pd_pd:                      # paper baseline: position PD -> velocity PD, no model
  guidance: {method: pd, pitch_max: 0.0}
  velocity: {law: pd}
mpc_pso_smc:                # paper baseline: MPC by standard PSO + linear SMC
  guidance: {method: mpc, profile: pso, pitch_max: 0.0}
  velocity: {law: smc}
mpc_apso_ntsmc:             # the paper's method: MPC by APSO + NTSMC with RBF compensator
  guidance: {method: mpc, profile: paper, pitch_max: 0.0}   # spec 7.2-7.4: power law, rho-s RBF
  velocity: {law: ntsmc, rbf: true, linear_zone: 0.0, rbf_signal: rho_s, rbf_gamma: 5.0}
mpc_qp_ntsmc:               # exact QP guidance (global optimum of the frozen-J MPC), with
  guidance: {method: mpc, profile: qp, pitch_max: 0.0}   # the paper's velocity loop as above
  velocity: {law: ntsmc, rbf: true, linear_zone: 0.0, rbf_signal: rho_s, rbf_gamma: 5.0}
mpc_apso_ntsmc_improved:    # warm start, velocity clamp, nonlinear (rollout) prediction,
  # Ts 0.5 s and position weight 4x the paper's (Case 2 x: 0.297 -> 0.125 -> 0.037 m), the
  # operational envelope (pitch barrier 30 deg on the measured pitch with a 0.6 s lead, Munk
  # products with pitch relief, heading within 45 deg of the reference's); NTSMC
  # without the sampled-data chatter, error-driven RBF law, its model terms at the velocity
  # relative to the estimated water current, the heave pair's whole pitch authority
  # (+-180 N m). Measurements: docs/DESIGN.md.
  guidance: {method: mpc, profile: improved, prediction: rollout, Ts: 0.5,
             gamma_x: [0.2, 0.2, 0.2, 0.2, 0.2], pitch_max: 0.5236, munk_max: 0.5,
             munk_relief: 0.25, heading_max: 0.7854, pitch_lead: 0.6}
  velocity: {law: ntsmc, rbf: true, linear_zone: 0.5, rbf_signal: error, rbf_gamma: 20.0,
             current_observer: 3.0, limits: wide_pitch}
mpc_apso_ntsmc_paper_literal:   # the paper's method with Table 2's +-20 N m moment bounds;
  guidance: {method: mpc, profile: paper, pitch_max: 0.0}   # feasible only without Munk
  velocity: {law: ntsmc, rbf: true, limits: paper_literal,   # moments (case*_paper_literal)
             linear_zone: 0.0, rbf_signal: rho_s, rbf_gamma: 5.0}
