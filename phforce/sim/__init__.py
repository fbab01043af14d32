"""The MuJoCo validation plant and what runs on it.

``plant`` (the arm and its environment in MuJoCo, the sensor wrench, the simulation loop),
``simulate`` (``phforce simulate``: one closed-loop run of a spec's scenario on the C or NumPy
backend), ``export`` (the plant as an MJCF file) and ``metrics`` (the figures of a run: |f - f*|,
the free coordinates' errors, the recovery after a push).
"""
