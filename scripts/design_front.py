"""The measured Pareto front of knee_hybrid's design rounds as a picture.

    .venv/bin/python scripts/design_front.py     # report/design_knee_hybrid.json -> report/design_front.png

Each point is a design that no design of any round beats on both axes (worst bump margin, mean
Wk change over the design's road cases); the star is the shipped law
(report/tuning_knee_hybrid_robust.json), which the roads-first objective chose for its road-target
shortfall, a third axis this picture does not show.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    doc = json.loads((ROOT / "report" / "design_knee_hybrid.json").read_text())
    chosen = doc["shipped"]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name in dict.fromkeys(f["round"] for f in doc["front"]):
        pts = [(f["bump_margin"], f["mean_wk_change_pct"]) for f in doc["front"] if f["round"] == name]
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=14, label=f"front, round {name}")
    ax.scatter([chosen["bump_margin"]], [chosen["mean_wk_change_pct"]], marker="*", s=120, color="r",
               label="shipped (best mean Wk with a bump margin <= 25 %)")
    ax.axvline(0.0, color="k", lw=0.6, ls="--")
    ax.set_xlabel("worst bump margin [%] (< 0: all 16 targets met)")
    ax.set_ylabel("mean Wk RMS change vs passive, design roads [%]")
    ax.set_title("knee_hybrid: measured front of the designs evaluated")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(ROOT / "report" / "design_front.png", dpi=90)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
