"""The simulation layer: typed scenario files, the closed-loop diagram builder, simulate() and
its RunResult, run folders and tracking metrics.
"""
