"""Analysis of whirl-rig records: pure functions on arrays, results as frozen dataclasses.

Modules (import them directly; this package imports nothing at start-up). The
backward/forward convention (``whirl_phase_deg``, ``classify_whirl``) is shared with
the predictions package and lives in :mod:`whirlrig.base.whirl`.

``identify``         the front door: ``identify(t_s, {"pitch": .., "yaw": ..}, method="auto")``
``signals``          seeded synthetic free-decay and ambient test records
``preprocess``       validation, line removal, zero-phase low-pass and decimation
``era``              ERA and NExT-ERA (Juang & Pappa 1985; James et al. 1993)
``ssi``              covariance-driven SSI (Peeters & De Roeck 1999)
``rdt``              random decrement (Cole 1973; Ibrahim 1977)
``logdec``           logarithmic decrement (peaks and Hilbert envelope)
``stabilization``    stabilization diagram, EMAC, MSV, MAC, automatic selection
``refine``           least-squares (maximum-likelihood) polish of free-decay poles
``decay_detect``     taps/releases and free-decay windows in a record
``uncertainty``      Cramer-Rao bound, least-squares covariance, multi-window spread
``extrapolate``      flutter speed from the decay-rate trend and the Zimmerman-Weissenburger margin
``compare``          measured against predicted modes
``calibrate``        pylon stiffness/damping fitted to ground-test modes (model callback)
"""
