"""Published numbers the reproduction is compared with, each with its source and units.

The Hill constants of the presets (P0, a/P0, b, k) are in :mod:`hill_mj.physics.params`; this module
holds what the papers *report* beyond them.
"""

from __future__ import annotations

import dataclasses

__all__ = ["Reported", "BARCLAY_1993", "BARCLAY_1993_RATIOS", "BARCLAY_1996", "HOLMES_2006_TABLE1", "HolmesRow"]

BARCLAY = "Barclay, Constable & Gibbs 1993, J Physiol 472:61-80"
HOLMES = "Holmes 2006, Adv Physiol Educ 30:67-72, Table 1"


@dataclasses.dataclass(frozen=True)
class Reported:
    """A published value: mean, spread as published (None if none is given), unit, where from."""

    value: float
    spread: float | None
    unit: str
    source: str


#: Per fibre, at 21 °C. Heat rates and energy ratios are mean ± the spread printed in the abstract.
BARCLAY_1993 = {
    "soleus": {
        "isometric_heat_rate": Reported(26.8, 2.7, "mW/g", f"{BARCLAY}, abstract"),
        "peak_power": Reported(23.6, None, "mW/g", BARCLAY),
        "energy_rate_ratio_095": Reported(5.21, 0.58, "1", f"{BARCLAY}, abstract"),
    },
    "edl": {
        "isometric_heat_rate": Reported(134.2, 11.4, "mW/g", f"{BARCLAY}, abstract"),
        "peak_power": Reported(57.2, None, "mW/g", BARCLAY),
        "energy_rate_ratio_095": Reported(1.62, 0.37, "1", f"{BARCLAY}, abstract"),
    },
}

#: EDL / soleus ratios as the abstract words them ("2.5-fold", "3-fold", "one-fifth").
BARCLAY_1993_RATIOS = {
    "Vmax": Reported(2.5, None, "1", f"{BARCLAY}, abstract"),
    "peak_power": Reported(3.0, None, "1", f"{BARCLAY}, abstract"),
    "isometric_heat_rate": Reported(5.0, None, "1", f"{BARCLAY}, abstract"),
}


#: Peak mechanical efficiency (work / (heat + work)) of mouse soleus and EDL at 25 °C, 4 °C warmer
#: than the 1993 experiments the presets come from.
BARCLAY_1996 = {
    "soleus": {"peak_efficiency": Reported(0.425, None, "1", "Barclay 1996, J Physiol 497:781-794 (25 °C)")},
    "edl": {"peak_efficiency": Reported(0.333, None, "1", "Barclay 1996, J Physiol 497:781-794 (25 °C)")},
}


@dataclasses.dataclass(frozen=True)
class HolmesRow:
    """One printed row of Holmes's Table 1 (isometric tetanus, 1000 Euler steps over 5 s)."""

    time_s: float
    force_mN_mm2: float
    se_length_L0: float | None = None
    ce_length_L0: float | None = None


#: Holmes adds Gaussian noise of SD P0/100 to the force, so his forces are one noisy draw;
#: his lengths are printed to 3 decimals.
HOLMES_2006_TABLE1 = {
    "duration_s": 5.0,
    "steps": 1000,
    "noise_sd_fraction_of_P0": 0.01,
    "rows": (HolmesRow(0.005, 8.93), HolmesRow(5.0, 145.99, 0.400, 0.600)),
    "source": HOLMES,
}
