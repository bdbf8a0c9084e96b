"""Write ridge.asc, the synthetic DEM of ridge.yaml (deterministic: no random numbers).

An east-west ridge 20 km south of the route (crest 1100-1500 m, 6 km wide), rolling
hills of about 150 m elsewhere, a river valley cut north-south through the hills at
x = 35 km, and sea level on the southern plain where the radar stands.  500 m cells,
140 x 120 km, in the scenario's frame (metres).  Run: python make_dem.py
"""

from pathlib import Path

import numpy as np

CELL_M = 500.0
X0_M, Y0_M = -70_000.0, -60_000.0
NX, NY = 281, 241


def altitude_m(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    km_x, km_y = x / 1e3, y / 1e3
    crest = 1300.0 + 200.0 * np.sin(2 * np.pi * km_x / 45.0)
    ridge = crest * np.exp(-0.5 * ((km_y + 20.0) / 3.0) ** 2)
    ridge *= 1.0 / (1.0 + np.exp((np.abs(km_x) - 55.0) / 3.0))       # ends before the edges
    hills = 150.0 * (1 + np.sin(2 * np.pi * km_x / 17.0) * np.cos(2 * np.pi * km_y / 13.0))
    hills *= 1.0 / (1.0 + np.exp(-(km_y + 14.0) / 2.0))                # north of the ridge
    valley = 1.0 - 0.8 * np.exp(-0.5 * ((km_x - 35.0) / 2.0) ** 2)
    return np.maximum(ridge, hills * valley)


def main() -> None:
    x = X0_M + CELL_M * np.arange(NX)
    y = Y0_M + CELL_M * np.arange(NY)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    z = altitude_m(gx, gy)
    lines = [f"ncols {NX}", f"nrows {NY}", f"xllcenter {X0_M:.1f}", f"yllcenter {Y0_M:.1f}",
             f"cellsize {CELL_M:.1f}", "nodata_value -9999"]
    # ESRI rows run from north to south.
    lines += [" ".join(f"{v:.1f}" for v in z[:, j]) for j in range(NY - 1, -1, -1)]
    Path(__file__).with_name("ridge.asc").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
