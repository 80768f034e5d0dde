"""MPC guidance on the incremental kinematic model solved by APSO, standard PSO or an exact QP;
PD outer loop; reference trajectories; the guidance node.
"""
