"""5-DOF AUV plant (Fossen model of Bao et al. 2022), ocean-current disturbance injector and
their ROS 2 nodes.
"""
