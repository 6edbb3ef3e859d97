"""Verification of the tracking controllers (installed as ``rspm_drake.analysis``).

Its modules::

    | module | what |
    |---|---|
    | lyapunov | Eq. (50) solved and checked, the printed equation analysed, V_C of Eq. (51) |
    | margins | linearized loops, loop-at-a-time and multiloop margins, continuous and sampled |
    | sdp | every cvxpy/Clarabel solve recorded with its numpy re-check |
    | setups | the laws with the shipped scenarios' gains and box; the analysis families |
    | error_model | the uncertain linear error dynamics and the sampled mismatch set Δ = H⁻¹Ĥ |
    | cqlf | (a) common quadratic Lyapunov function, (b) certified uncertainty radius |
    | ellipsoid | (c) invariant-ellipsoid bound on the tracking error |
    | error_simulation | simulations of the error dynamics and the digital error-model runs |
    | model_validation | the error model against the full explicit model |
    | verification_results | what rspm verify runs and the results of each stage |
    | findings | the report's verdicts and checks, computed from the results |
    | report | report.md, sdp_log.csv and results.json, one function per section |
    | figures | the report's figures |
    | verification | rspm verify: runs the analyses and writes the report |
"""
