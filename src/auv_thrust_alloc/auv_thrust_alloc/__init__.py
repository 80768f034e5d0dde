"""Thrust allocation of a body wrench to the five thrusters of the AUV, with saturation modes,
and its ROS 2 node.
"""
