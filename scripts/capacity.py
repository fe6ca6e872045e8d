"""The ``capacity`` experiment: entry flow of a saturated two-lane entry vs circulating flow.

Example::

    python scripts/capacity.py --seeds 3 --out results/capacity

For every conflicting flow of ``--flows`` (arrivals on the arm upstream of the saturated
one, veh/h) and every seed, :func:`roundabout_bench.capacity.measure_capacity` runs the
``capacity`` scenario (``--warmup`` + ``--duration`` simulated seconds) and appends a row to
``capacity.csv`` as soon as it ends; then the all-arms-saturated point (every entry lane of
the four arms queued, no other demand). A progress bar goes to stderr. At the end it prints
per flow the mean entry flow per lane and in total with its standard deviation over seeds,
the HCM 2010 capacity at the measured circulating flow and their ratio, and draws
``capacity.png`` (:func:`roundabout_bench.figures.capacity_figure`). Rows already in the CSV
are kept and not rerun. ``--override KEY=VALUE [KEY=VALUE ...]`` (repeatable; values read
as JSON when they parse) passes config overrides to every run, e.g. ``--override
forced_entry_share=0 careless_lc_share=0 skip_exit_lc_share=0`` for drivers without failure
modes; use a separate ``--out`` for them, rows are keyed by point, flow and seed only.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from tqdm import tqdm

from roundabout_bench.capacity import CAPACITY_FLOWS, hcm2010_two_lane, measure_capacity
from roundabout_bench.cli import parse_override
from roundabout_bench.figures import capacity_figure

FIELDS = ("point", "conflict_flow", "seed", "entry_left", "entry_right", "entry_total",
          "circ_inner", "circ_outer", "circulating", "collisions")
ALL_ARMS = "all_arms"
ONE_ARM = "one_arm"


def _read(path: Path) -> list[dict[str, float | str]]:
    if not path.exists():
        return []
    with path.open() as fh:
        return [{k: (v if k == "point" else float(v)) for k, v in row.items()}
                for row in csv.DictReader(fh)]


def _table(rows: list[dict[str, float | str]]) -> str:
    lines = ["| point | q_conflict [veh/h] | v_c [veh/h] | left [veh/h] | right [veh/h] | "
             "total [veh/h] (sd) | HCM 2010 L / R / total | ratio L / R / total | "
             "collisions |", "|" + " --- |" * 9]
    keys = sorted({(str(r["point"]), float(r["conflict_flow"])) for r in rows},
                  key=lambda k: (k[0] != ONE_ARM, k[1]))
    for point, flow in keys:
        sel = [r for r in rows if r["point"] == point and r["conflict_flow"] == flow]
        m = {k: float(np.mean([float(r[k]) for r in sel])) for k in FIELDS[3:]}
        sd = float(np.std([float(r["entry_total"]) for r in sel]))
        h_l, h_r = hcm2010_two_lane(m["circulating"])
        lines.append(
            f"| {point} | {flow:.0f} | {m['circulating']:.0f} | {m['entry_left']:.0f} | "
            f"{m['entry_right']:.0f} | {m['entry_total']:.0f} ({sd:.0f}) | {h_l:.0f} / "
            f"{h_r:.0f} / {h_l + h_r:.0f} | {m['entry_left'] / h_l:.2f} / "
            f"{m['entry_right'] / h_r:.2f} / {m['entry_total'] / (h_l + h_r):.2f} | "
            f"{m['collisions'] * len(sel):.0f} in {len(sel)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--flows", default=",".join(f"{q:g}" for q in CAPACITY_FLOWS),
                        help="conflicting flows, comma-separated [veh/h]")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0 ... n-1 per point")
    parser.add_argument("--warmup", type=float, default=120.0, help="[s]")
    parser.add_argument("--duration", type=float, default=900.0, help="counting period [s]")
    parser.add_argument("--no-all-arms", action="store_true",
                        help="skip the all-arms-saturated point")
    parser.add_argument("--override", type=parse_override, nargs="+", action="extend",
                        default=[], metavar="KEY=VALUE",
                        help="config override for every run (JSON value), repeatable")
    parser.add_argument("--out", type=Path, default=Path("results/capacity"))
    args = parser.parse_args(argv)
    overrides = dict(args.override)
    flows = [float(q) for q in args.flows.split(",") if q]
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "capacity.csv"
    rows = _read(path)
    done = {(str(r["point"]), float(r["conflict_flow"]), int(r["seed"])) for r in rows}
    jobs = [(ONE_ARM, q, s) for q in flows for s in range(args.seeds)]
    if not args.no_all_arms:
        jobs += [(ALL_ARMS, 0.0, s) for s in range(args.seeds)]
    jobs = [j for j in jobs if j not in done]
    new_file = not path.exists()
    with path.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        if new_file:
            writer.writeheader()
        for point, flow, seed in tqdm(jobs, desc="capacity", unit="run"):
            arms = (0, 1, 2, 3) if point == ALL_ARMS else (0,)
            res = measure_capacity(flow, seed, saturated_arms=arms, warmup=args.warmup,
                                   duration=args.duration, **overrides)
            row = {"point": point, "conflict_flow": flow, "seed": seed, **res}
            writer.writerow(row)
            fh.flush()
            rows.append(row)
    print(_table(rows))
    print(capacity_figure(rows, args.out / "capacity.png"))


if __name__ == "__main__":
    main()
