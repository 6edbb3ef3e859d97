"""The model layer: robot description, kinematics, explicit task-space dynamics, compiled
kernels and the Drake tree. Plain arrays in and out; no LeafSystems.
"""
