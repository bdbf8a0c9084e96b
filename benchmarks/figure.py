"""Draw docs/scaling.png from benchmarks/results.json: per-iteration cost against radars
and against nodes per phase, log-log, with the fitted exponents."""

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main(results_path: Path = ROOT / "benchmarks" / "results.json",
         out: Path = ROOT / "docs" / "scaling.png") -> Path:
    data = json.loads(results_path.read_text())["scaling"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, xkey, label, exp in (
            (axes[0], "by_radars", "radars", "radars (20 nodes)", "radar_exponent"),
            (axes[1], "by_nodes", "nodes", "nodes per phase (6 radars)", "node_exponent")):
        xs = [c[xkey] for c in data[key]]
        ys = [c["per_iteration_ms"] for c in data[key]]
        ax.loglog(xs, ys, "o-")
        ax.set_xlabel(label)
        ax.set_ylabel("IPOPT time per iteration (ms)")
        if exp in data:
            ax.set_title(f"fitted growth: exponent {data[exp]:.2f}")
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("radarplan: per-iteration cost of one stealth phase")
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


if __name__ == "__main__":
    print(main(*[Path(a) for a in sys.argv[1:]]))
