"""Velocity control: NTSMC with an adaptive RBF-NN compensator, linear SMC and PD baselines;
the velocity controller node.
"""
