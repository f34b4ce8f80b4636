"""Wall time of ``hill-mj reproduce``, split into simulation, fitting, plotting, tables and recording,
and what the rerun recording adds over the same reproduction without it, all measured in one process.

    python benchmarks/reproduce_time.py [--repeats 3] [--points 15]
"""

from __future__ import annotations

import argparse
import io
import statistics
import tempfile
import time
from pathlib import Path

from hill_mj.reproduce import DEFAULT_POINTS, reproduce


def run(out: Path, points: int, record: bool) -> tuple[float, dict[str, float]]:
    start = time.perf_counter()
    result, _ = reproduce(out, points=points, record=record, output=io.StringIO(), quiet=True)
    return time.perf_counter() - start, result.timings_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--points", type=int, default=DEFAULT_POINTS)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run(Path(tmp) / "warmup", 3, True)  # imports, matplotlib fonts, rerun start-up
        totals = {True: [], False: []}
        splits: dict[str, list[float]] = {}
        for i in range(args.repeats):
            for record in (True, False):
                total, timings = run(Path(tmp) / f"{i}-{record}", args.points, record)
                totals[record].append(total)
                if record:
                    for k, v in timings.items():
                        splits.setdefault(k, []).append(v)
    med = {k: statistics.median(v) for k, v in splits.items()}
    with_rec, without = statistics.median(totals[True]), statistics.median(totals[False])
    plotting = splits["plotting"]
    print(f"hill-mj reproduce, {args.points} clamps per fibre, median of {args.repeats} runs in one process")
    print(f"  total with recording     {with_rec:6.3f} s")
    for k, v in med.items():
        print(f"    {k:<22} {v:6.3f} s")
    print(f"  total without recording  {without:6.3f} s")
    share = med["recording"] / med["simulation"]
    print(f"  recording: {med['recording'] * 1e3:.0f} ms in the process = {100 * share:.1f} % of the simulation time "
          f"(rerun writes the file in its own threads while the figures are drawn)")
    print(f"  totals differ by {1e3 * (with_rec - without):+.0f} ms; plotting alone varies over "
          f"{1e3 * (max(plotting) - min(plotting)):.0f} ms between runs")


if __name__ == "__main__":
    main()
