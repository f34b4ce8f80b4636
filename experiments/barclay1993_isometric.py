"""Barclay et al. (1993) Fig. 4: isometric tetanus force and heat of soleus and EDL in MuJoCo.

    python experiments/barclay1993_isometric.py [OUT_DIR]
"""

import sys
from pathlib import Path

from hill_mj.outputs import plots
from hill_mj import reproduce


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    params = reproduce.paper_params()
    fibers = {}
    for fiber in reproduce.PAPER_FIBERS:
        isometric = reproduce.run_isometric(params[fiber], fiber)
        curve = reproduce.run_force_velocity(params[fiber], fiber, 3)  # the analysis needs a fit; 3 clamps do
        fibers[fiber] = r = reproduce.analyse(fiber, params[fiber], curve, isometric)
        isometric.to_csv(out / f"{fiber}_isometric.csv")
        print(f"{fiber}: heat rate after the plateau {r.isometric_heat_rate_mW_g:.2f} mW/g; "
              f"0.5 P0 at {r.time_to_half_P0_s * 1e3:.1f} ms, 0.9 P0 at {r.time_to_90_P0_s * 1e3:.1f} ms")
    plots.figure4_isometric(fibers, out / "fig4_isometric.png")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/barclay1993"))
