"""One constant-velocity clamp (isometric hold, then shortening at 0.3 Vmax) for each preset.

    python experiments/isovelocity.py [OUT_DIR]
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
        params = hill_mj.preset(fiber)
        trace = hill_mj.isovelocity(params, 0.3 * params.Vmax_L0_s, meta={"fiber": fiber})
        trace.to_csv(out / f"{fiber}_isovelocity.csv")
        plot_trace(trace, out / f"{fiber}_isovelocity.png")
        traces.append(trace)
    write_rrd(out / "isovelocity.rrd", traces)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/isovelocity"))
