"""The Python API on a bundled scenario: solve with an override, read, write, plot.

    python examples/api_example.py OUT_DIR
"""

import sys
import tempfile
from pathlib import Path

import radarplan

ROOT = Path(__file__).resolve().parent.parent


def main(out_dir: Path) -> radarplan.PlanResult:
    plan = radarplan.solve(ROOT / "scenarios" / "far_radar.yaml",
                           overrides={"objective.preset": "min_time"})
    print(plan)                                   # verdict, time, distance, fuel
    frame = plan.to_dataframe()                   # the trajectory.csv columns
    print(frame[["time_s", "x_km", "y_km", "pd_network"]].tail(3))
    plan.write(out_dir / "result", figures=False)  # the result folder of `radarplan solve`
    plan.plot(out_dir / "figures", fmt="svg")
    return plan


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()))
