"""The control layer: the four task-space laws of the paper (CTC, SMC, SMC + TDE, PC), each
once, with its gains, internal state and linear feedback.
"""
