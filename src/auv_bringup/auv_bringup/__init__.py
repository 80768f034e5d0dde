"""Scenario runner, lockstep launcher, MCAP recorder and replay, offline MAE analysis and
figures for the AUV stack.
"""
