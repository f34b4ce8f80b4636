"""Force–velocity curve of each preset (10 velocities over 0–0.95 Vmax), each clamp run until steady.

    python experiments/force_velocity.py [OUT_DIR]
"""

import sys
from pathlib import Path

import hill_mj
from hill_mj.outputs.plots import plot_force_velocity
from hill_mj.outputs.recording import write_rrd


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    curves = []
    for fiber in hill_mj.PRESETS:
        params = hill_mj.preset(fiber)
        curve = hill_mj.force_velocity(params, hill_mj.velocities_for_points(params, 10), meta={"fiber": fiber})
        curve.to_csv(out / f"{fiber}_force_velocity.csv")
        plot_force_velocity(curve, out / f"{fiber}_force_velocity.png")
        curves.append(curve)
    write_rrd(out / "force_velocity.rrd", curves)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/force_velocity"))
