"""The control layer: the four task-space laws of the paper (CTC, SMC, SMC + TDE, PC), each
once, with its gains, internal state and linear feedback. Its modules::

    | module | what |
    |---|---|
    | laws | the registry LAWS (one ControlLaw per law) and the front door |
    | common | Eq. (36), the model terms, the tracking errors, the gain matrices |
    | ctc, smc, tde, pc | each law: gains, acceleration, tick, feedback, state |
    | state | named internal-state fields packed into Drake's flat vector |
    | feedback | the linear feedback at zero error from a law's own acceleration |
"""
