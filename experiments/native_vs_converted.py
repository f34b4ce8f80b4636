"""The README's conversion figure: a model's joint angles with MuJoCo's muscles (native) and converted to
hill_mj, with a nearly rigid tendon (strain 0.001 at F0) and with the default tendon (0.04), at zero
and at random 0-0.5 excitations, each at the model's own time step (hill_mj.limbs.compare).

    python experiments/native_vs_converted.py [MODEL.xml] [--out docs/conversion] [--joints 3]

Default model: models/arms.xml (28 muscles, most resting on MuJoCo's passive force). Writes
native_vs_converted.png and native_vs_converted.csv (max joint difference, % of range, per case).
"""

from __future__ import annotations

import argparse
import csv
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hill_mj.limbs.compare import CONDITIONS, compare  # noqa: E402
from hill_mj.outputs.layout import ANGLE_RESOLUTION_DEG, noise_floor  # noqa: E402
from hill_mj.models import realistic  # noqa: E402
from hill_mj.outputs.plots import save_figure  # noqa: E402

STRAINS = (0.001, None)  # None: hill_mj's default tendon strain


def draw(runs: dict, joints: int = 3) -> tuple[plt.Figure, list[dict]]:
    """One row per tendon strain of ``runs`` ({strain: Comparison}), one column per excitation: the
    joints that move most, MuJoCo's muscles (solid) against hill_mj (dashed); with the CSV's rows."""
    strains = list(runs)
    first = runs[strains[0]]
    moved = first.plotted_joints(joints)  # the same joints in every panel, so one legend serves a row
    fig, axes = plt.subplots(len(strains), 2, figsize=(12, 3.75 * len(strains)), sharex=True, squeeze=False)
    rows = []
    for r, strain in enumerate(strains):
        c = runs[strain]
        label = "nearly rigid tendon (strain 0.001)" if strain else "default tendon (strain 0.04)"
        for k, cond in enumerate(CONDITIONS):
            ax = axes[r, k]
            nat, hil = c.native[cond], c.hill[cond]
            for i, (name, adr) in enumerate(moved):
                ax.plot(nat.time_s, np.degrees(nat.qpos[:, adr]), color=f"C{i}", lw=2.0, alpha=0.55,
                        label=f"{name}: MuJoCo muscles")
                ax.plot(hil.time_s, np.degrees(hil.qpos[:, adr]), color=f"C{i}", lw=1.1, ls="--",
                        label=f"{name}: hill_mj")
            frac = c.max_joint_difference_of_range(cond)
            ax.set_title(f"{label}, {cond} excitation\nlargest difference {100 * frac:.2g} % of a joint's range",
                         fontsize=9.5)
            ax.set_ylabel("joint angle [deg]")
            ax.grid(alpha=0.3)
            if r == len(strains) - 1:
                ax.set_xlabel("time [s]")
            rows.append({"model": first.name, "tendon_strain": strain or 0.04, "excitation": cond,
                         "max_joint_difference_percent_of_range": 100 * frac,
                         "max_force_F0_native": nat.max_force_F0, "max_force_F0_hill_mj": hil.max_force_F0})
            noise_floor(ax, min_span=ANGLE_RESOLUTION_DEG)
    fig.suptitle(f"{first.name}: {len(first.muscles)} MuJoCo muscles vs the same model converted to hill_mj "
                 f"(MuJoCo's curves, dt {first.timestep_s * 1e3:g} ms)", fontsize=11)
    fig.tight_layout()
    for row in axes:  # beside each row's right panel, after the layout
        row[-1].legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8, frameon=False)
    return fig, rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", nargs="?", default=str(realistic.path(realistic.ARMS)))
    parser.add_argument("--out", default="docs/conversion")
    parser.add_argument("--joints", type=int, default=3, help="joints drawn per panel (those that move most)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the conversion's fallback notes
        runs = {s: compare(args.model, tendon_strain=s, seconds=1.0, repeats=1, timing_steps=10) for s in STRAINS}
    fig, rows = draw(runs, args.joints)
    save_figure(fig, out / "native_vs_converted.png", dpi=110)
    with open(out / "native_vs_converted.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    for row in rows:
        print(f"{row['model']}: tendon strain {row['tendon_strain']:g}, {row['excitation']} excitation: "
              f"joints within {row['max_joint_difference_percent_of_range']:.2g} % of their range")


if __name__ == "__main__":
    main()
