"""Controller design on linear hover models, verified on the flapping FMU.

    from design.plant import Plant           # A, B, Bw with names and the trim
    from design.lqr import lqr               # LQR, continuous or discrete with delay (integral=...)
    from design.hinf import hinf             # H-infinity state feedback by LMI
    from design.lmi import lmi_pole_placement
    from design.hinfsyn import hinfsyn       # H-infinity output feedback from a sensor set
    from design.robust_maps import on_declared_uncertainty    # robust over the declared family of maps
    from design.lqr_delays import over_declared_uncertainty   # one LQR gain over the declared delays
    from design.compare import continuous_vs_discrete_lqr
    from design.verify import simulate_closed_loop, SCENARIOS
    from design.controller import StateFeedback, OutputFeedback, load_controller   # JSON in and out

The package knows nothing of wings: it takes matrices with names and a trim point.
"""
