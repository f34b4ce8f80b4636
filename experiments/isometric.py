"""Isometric tetanus of each preset: CSV, figure and rerun recording in an output directory.

    python experiments/isometric.py [OUT_DIR]
"""

import sys
from pathlib import Path

import hill_mj
from hill_mj.outputs.plots import plot_trace
from hill_mj.outputs.recording import write_rrd


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    traces = []
    for fiber in hill_mj.PRESETS:
        trace = hill_mj.isometric(hill_mj.preset(fiber), duration_s=3.0, meta={"fiber": fiber})
        trace.to_csv(out / f"{fiber}_isometric.csv")
        plot_trace(trace, out / f"{fiber}_isometric.png")
        traces.append(trace)
    write_rrd(out / "isometric.rrd", traces)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/isometric"))
