"""Each change of issue 19 alone, on a subset of LASA shapes (the table in docs/learning.md).

    .venv/bin/python benchmarks/lasa_ablation.py [--shapes Angle,BendedLine,...] [--json]

Starts from the protocol before issue 19 (``previous``: Euclidean Lyapunov function, samples
0, 5, …, 995) and changes one thing at a time, then the learned-P protocol with a symmetric
velocity error (κ = 1) and the levers tried for the reach at the horizon, then the new default
and its variants.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from rich.console import Console
from rich.table import Table

from taskgames.experiments import lasa

SUBSET = "Angle,BendedLine,CShape,GShape,Leaf_1,NShape,Sshape,Worm"
PREV = lasa.PROTOCOLS["previous"]
NEW = lasa.PROTOCOLS["default"]
MSE1 = dataclasses.replace(NEW, slow_weight=1.0)
VARIANTS = {
    "previous default (Euclidean V, from start)": PREV,
    "  time-segment init instead of EM": dataclasses.replace(PREV, init="time"),
    "  K = 4": dataclasses.replace(PREV, n_components=4),
    "  K = 8": dataclasses.replace(PREV, n_components=8),
    "  K = 10": dataclasses.replace(PREV, n_components=10),
    "  λ = 0 (MSE only)": dataclasses.replace(PREV, lik_weight=0.0),
    "  λ = 0.1": dataclasses.replace(PREV, lik_weight=0.1),
    "  margin ε = 0.05": dataclasses.replace(PREV, eps=0.05),
    "  subsample 2": dataclasses.replace(PREV, subsample=2),
    "  subsample 10": dataclasses.replace(PREV, subsample=10),
    "  1000 iterations": dataclasses.replace(PREV, max_iter=1000),
    "  target = end point (samples counted from the end)": dataclasses.replace(PREV,
                                                                               align="end"),
    "  learned Lyapunov metric P": dataclasses.replace(PREV, lyapunov_metric="learned"),
    "learned P, from the end, κ = 1 (the default before κ)": MSE1,
    "  + last 5 % of each demo weighted 5x": dataclasses.replace(MSE1, end_weight=4.0),
    "  + last 5 % of each demo weighted 11x": dataclasses.replace(MSE1, end_weight=10.0),
    "  + slower-than-demo error weighted κ = 2": dataclasses.replace(MSE1, slow_weight=2.0),
    "  + κ = 4": dataclasses.replace(MSE1, slow_weight=4.0),
    "  + κ = 8": dataclasses.replace(MSE1, slow_weight=8.0),
    f"new default (κ = {NEW.slow_weight:g})": NEW,
    "  + K = 8": dataclasses.replace(NEW, n_components=8),
    "  + margin ε = 0.05": dataclasses.replace(NEW, eps=0.05),
    "  + λ = 0 (MSE only)": dataclasses.replace(NEW, lik_weight=0.0),
    "  + time-segment init": dataclasses.replace(NEW, init="time"),
    "  1000 iterations, λ = 0 (reference protocol)": lasa.PROTOCOLS["reference"],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default=SUBSET)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    shapes = [s for s in args.shapes.split(",") if s]
    rows = {}
    for name, proto in VARIANTS.items():
        rows[name] = lasa.run(shapes, proto, "seds", progress=not args.json)["mean"]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    t = Table(title=f"LASA ablation, mean of {len(shapes)} shapes")
    for c in ("variant", "vRMSE", "SEA", "DTW", "reach@T", "reach@10T", "CPU s"):
        t.add_column(c)
    for name, m in rows.items():
        t.add_row(name, f"{m['vrmse']:.2f}", f"{m['sea']:.0f}", f"{m['dtw']:.0f}",
                  f"{m['reached_h']}/{len(shapes)}", f"{m['reached_10h']}/{len(shapes)}",
                  f"{m['train_cpu_s']:.2f}")
    Console().print(t)


if __name__ == "__main__":
    main()
