"""Holmes (2006) Table 1: the isometric tetanus of his teaching simulation, 1000 Euler steps over 5 s.

    python experiments/holmes2006_table1.py [OUT_DIR]
"""

import sys
from pathlib import Path

from hill_mj.outputs import report
from hill_mj import reproduce


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    trace = reproduce.run_holmes_table1(reproduce.paper_params()["holmes2006"])
    trace.to_csv(out / "holmes2006_isometric.csv")
    for row in report.holmes_rows(trace):
        print(f"{row.quantity:<22} Holmes {row.reference_value:>8.4g}   hill_mj {row.model_value:>9.5g}   "
              f"{row.verdict:<7} {row.note}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/holmes2006"))
