"""Check every muscle of OpenSim models against OpenSim itself (hill_mj.limbs.osim_check).

    python experiments/check_osim.py MODEL.osim [MODEL.osim ...] [--poses 5] [--seed 0] [--forward]

For each model: per muscle its OpenSim class, the hill_mj curve family it got, and the largest
|hill_mj - OpenSim| equilibrium tendon force over the default pose and --poses random poses at
activations 1, 0.5, 0.2 and 0, in F0, then a summary line; with --forward also OpenSim's forward runs
(isometric and moving) against hill_mj at 1 and 0.1 ms. Needs OpenSim (pip install opensim).
"""

from __future__ import annotations

import argparse
import os
import sys

from hill_mj.engine.model import ModelError
from hill_mj.physics.params import ParameterError


def main(argv=None, out=sys.stdout) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="+", metavar="MODEL.osim")
    parser.add_argument("--poses", type=int, default=5, help="random poses besides the default one (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random poses (default 0)")
    parser.add_argument("--forward", action="store_true", help="also compare forward runs, isometric and moving")
    parser.add_argument("--duration", type=float, default=1.0, help="forward runs' duration, s (default 1)")
    parser.add_argument("--excitation", type=float, default=0.5, help="forward runs' excitation (default 0.5)")
    parser.add_argument("--span", type=float, default=0.5,
                        help="moving run: the middle fraction of each coordinate's range it covers (default 0.5)")
    parser.add_argument("--linear-tendon", action="store_true", help="hill_mj's linear tendon for every muscle")
    args = parser.parse_args(argv)
    if args.poses < 0:
        parser.exit(2, f"check_osim.py: error: --poses = {args.poses} is not allowed: it must be 0 or more\n")
    if not 0.0 < args.span <= 1.0:
        parser.exit(2, f"check_osim.py: error: --span = {args.span} is not allowed: it must be in (0, 1]\n")
    from hill_mj.limbs import osim_check

    try:
        osim_check.import_opensim()
        for path in args.models:
            if not os.path.isfile(path):
                raise ModelError(f"{path!r}: no such file")
            check = osim_check.check_model(path, n_poses=args.poses, seed=args.seed, linear_tendon=args.linear_tendon)
            out.write(osim_check.format_check(check) + "\n")
            if args.forward:
                for moving in (False, True):
                    run = osim_check.forward_check(path, moving=moving, excitation=args.excitation,
                                                   duration_s=args.duration, linear_tendon=args.linear_tendon,
                                                   span=args.span)
                    out.write(osim_check.format_forward(run) + "\n")
    except (ModelError, ParameterError, OSError) as exc:
        sys.stderr.write(f"check_osim.py: {exc}\n")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
