"""A control law of your own, run offline through the package's engine: no ROS, no graph.

    python examples/offline_law.py [--scenario different_time] [--duration 2.0] [--config config/params.yaml]

Runs the passive suspension, the package's continuous skyhook (``make_controller("skyhook", ...)``)
and ``OnOffSkyhook`` below on one scenario of the offline engine (``susp_ros.engine.experiment.run``,
the engine behind ``python -m susp_ros.sim``) and prints their metrics with the change against
passive. ``OnOffSkyhook`` is a user-defined :class:`susp_ros.control.Controller`: it implements
``_areas(x)`` (the two orifice areas for state x) and the engine runs it in its Python loop, with
the same period stepper, valve and fallbacks as the package's own laws. Once it does what you want
offline, the same law in a node of your own drives the plant over ROS (docs/controller.md).
"""

from __future__ import annotations

import argparse

import numpy as np

from susp_ros.control import Controller, make_controller
from susp_ros.engine.experiment import run
from susp_ros.model.layout import DTHETA, DZ_B, DZ_LW, DZ_RW
from susp_ros.model.params import load_params
from susp_ros.model.plant import Plant

#: (metric key, kind, label) of the printed table.
SHOWN = (
    ("body_acceleration", "rms", "body acc. RMS [m/s^2]"),
    ("roll_acceleration", "rms", "roll acc. RMS [rad/s^2]"),
    ("suspension_deflection", "max", "deflection max [m]"),
)


class OnOffSkyhook(Controller):
    """Two-state skyhook per strut: the hardest orifice (A_min) when the damper's force can push the
    body against its velocity at the strut (body velocity and strut rate of opposite signs), the
    softest (A_max) otherwise (docs/model.md 1: strut rate = wheel velocity - body velocity at the strut)."""

    name = "on_off_skyhook"

    def _areas(self, x: np.ndarray) -> tuple[float, float]:
        a = self.params.vehicle.half_track
        body = (x[DZ_B] + a * x[DTHETA], x[DZ_B] - a * x[DTHETA])  # body velocity at the left, right strut
        rate = (x[DZ_LW] - body[0], x[DZ_RW] - body[1])  # strut compression rates
        return tuple(self.area_min if v * sd < 0.0 else self.area_max for v, sd in zip(body, rate, strict=True))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="different_time", help="same_time, different_time, iso8608:C:1, ...")
    ap.add_argument("--duration", type=float, default=2.0, help="run length [s] of sim time")
    ap.add_argument("--config", help="params file (default: config/params.yaml)")
    args = ap.parse_args(argv)
    params = load_params(args.config)
    plant = Plant(params)
    laws = {"passive": make_controller("passive", params, plant), "skyhook": make_controller("skyhook", params, plant),
            OnOffSkyhook.name: OnOffSkyhook(params, plant)}
    metrics = {name: run(params, args.scenario, law, duration_s=args.duration, plant=plant)[1]
               for name, law in laws.items()}
    print(f"{args.scenario}, {args.duration:g} s (offline engine)")
    print(f"| controller | {' | '.join(label for _, _, label in SHOWN)} |")
    print("|---" * (len(SHOWN) + 1) + "|")
    for name, m in metrics.items():
        cells = []
        for key, kind, _ in SHOWN:
            value, base = m[key][kind], metrics["passive"][key][kind]
            cells.append(f"{value:.6g}" + ("" if name == "passive" else f" ({100 * (value / base - 1):+.1f} %)"))
        print(f"| {name} | {' | '.join(cells)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
