"""The paper's published values that the schema uses as defaults (no physics here).

Liu et al., Table 1 and Secs. 3.2.2-3.2.3: the Bell 407 fuel-flow fit (Eq. 6, highest
power first, v in m/s and h in m, flow in lb/h) and the three RCS peaks.
"""

PAPER_K1 = (2.073e-14, -2.772e-10, 1.325e-6, 2.682e-2)
PAPER_K2 = (-2.002e-12, 2.142e-8, -1.406e-4, -3.411)
PAPER_K3 = (4.853e-11, -1.296e-7, -1.593e-3, 344.045)

# Azimuth from the nose (deg) and maximum (dBsm) of each peak; 2 deg wide.
PAPER_PEAKS = ((60.0, 13.01), (180.0, 10.0), (300.0, 13.01))
PAPER_PEAK_WIDTH_DEG = 2.0
