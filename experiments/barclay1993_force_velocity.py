"""Barclay et al. (1993) Figs 2 and 3: force– and power–velocity of soleus and EDL from MuJoCo clamps.

    python experiments/barclay1993_force_velocity.py [OUT_DIR] [POINTS]

The same runs as ``hill-mj reproduce``; this script does only this protocol.
"""

import sys
from pathlib import Path

from hill_mj.outputs import plots
from hill_mj import reproduce


def main(out: Path, points: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    params = reproduce.paper_params()
    fibers = {}
    for fiber in reproduce.PAPER_FIBERS:
        curve = reproduce.run_force_velocity(params[fiber], fiber, points)
        isometric = reproduce.run_isometric(params[fiber], fiber)  # the analysis needs its heat rate
        fibers[fiber] = reproduce.analyse(fiber, params[fiber], curve, isometric)
        curve.to_csv(out / f"{fiber}_force_velocity.csv")
        r = fibers[fiber]
        print(f"{fiber}: fitted P0 = {r.fit.P0_mN_mm2:.5g} mN/mm², a/P0 = {r.fit.a_rel:.4g}, b = {r.fit.b_L0_s:.4g} L0/s; "
              f"peak power {r.peak_power_mW_g:.1f} mW/g at {r.peak_velocity_L0_s:.3g} L0/s")
    plots.figure2_force_velocity(fibers, out / "fig2_force_velocity.png")
    plots.figure3_power_velocity(fibers, out / "fig3_power_velocity.png")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/barclay1993"),
         int(sys.argv[2]) if len(sys.argv) > 2 else reproduce.DEFAULT_POINTS)
