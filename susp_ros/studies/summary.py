"""The sweep's report: ``sweep.md`` and its plots, from the rows of a sweep."""

from __future__ import annotations

from pathlib import Path

#: The metrics of ``sweep.md`` (columns of the rows, :func:`susp_ros.engine.study.flatten` names).
HEADLINE = (
    "body_acceleration.rms",
    "body_acceleration.max",
    "suspension_deflection.max",
    "roll_acceleration.rms",
    "wk_rms_body_acceleration",
    "dynamic_tire_load_rms_ratio.max",
)


def write_summary(rows: list[dict], meta: dict, out_dir: Path) -> Path:
    """``sweep.md`` (per swept key: the mean of each headline metric per controller and value) and
    the plots; returns the Markdown path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("error") is None]
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    swept = [k for k in meta["inputs"] if k != "controller" and len({str(r.get(k)) for r in rows}) > 1]
    lines = ["# Sweep report", "", f"{len(rows)} runs ({len(rows) - len(ok)} failed); inputs: "
             f"{', '.join(meta['inputs'])}; config {meta.get('config')}.", ""]
    for r in rows:
        if r.get("error") is not None:
            lines.append(f"- failed: {', '.join(f'{k}={r.get(k)}' for k in meta['inputs'])}: {r['error']}")
    out_dir.mkdir(parents=True, exist_ok=True)
    for key in swept:
        values = list(dict.fromkeys(r[key] for r in rows))
        lines += [f"## Against `{key}`", "", "Mean over the other inputs.", ""]
        lines += ["| controller | " + key + " | " + " | ".join(HEADLINE) + " |",
                  "|---|---|" + "---|" * len(HEADLINE)]
        fig, axes = plt.subplots(2, 3, figsize=(13, 7))
        for ctl in controllers:
            means = []
            for v in values:
                sel = [r for r in ok if r["controller"] == ctl and r[key] == v]
                m = [sum(r[h] for r in sel) / len(sel) if sel and all(r.get(h) is not None for r in sel) else None
                     for h in HEADLINE]
                means.append(m)
                lines.append(f"| {ctl} | {v} | " + " | ".join("-" if x is None else f"{x:.4g}" for x in m) + " |")
            for j, (ax, h) in enumerate(zip(axes.flat, HEADLINE, strict=True)):
                pts = [(i, m[j]) for i, m in enumerate(means) if m[j] is not None]
                if pts:
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=ctl)
                ax.set_title(h, fontsize=9)
                ax.set_xticks(range(len(values)), [str(v) for v in values], fontsize=7, rotation=30)
                ax.grid(True, lw=0.3)
        axes.flat[0].legend(fontsize=7)
        fig.suptitle(f"against {key}")
        fig.tight_layout()
        png = out_dir / f"sweep_{key.replace('.', '_').replace(':', '_')}.png"
        fig.savefig(png, dpi=80)
        plt.close(fig)
        lines += ["", f"![against {key}]({png.name})", ""]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for ctl in controllers:
        pts = [(r["dynamic_tire_load_rms_ratio.max"], r["wk_rms_body_acceleration"]) for r in ok
               if r["controller"] == ctl and r.get("wk_rms_body_acceleration") is not None]
        if pts:
            ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=12, label=ctl)
    ax.set_xlabel("road holding: RMS dynamic tire load / static (worse side)")
    ax.set_ylabel("comfort: Wk-weighted RMS body acceleration [m/s²]")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "sweep_comfort_vs_road_holding.png", dpi=80)
    plt.close(fig)
    lines += ["## Comfort against road holding", "", "Every run, per controller.", "",
              "![comfort vs road holding](sweep_comfort_vs_road_holding.png)", ""]
    md = out_dir / "sweep.md"
    md.write_text("\n".join(lines))
    return md
