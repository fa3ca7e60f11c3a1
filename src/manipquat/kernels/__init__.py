"""Compiled scalar kernels of the per-step work (numba), each written once.

Nothing here is imported by ``import manipquat``: the robot, control and sim layers load the
kernels they need when they are built.
"""
