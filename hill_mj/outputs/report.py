"""The validation report: simulated quantities against published ones, as CSV and Markdown.

Each row holds a model value (from the simulation, see :func:`hill_mj.reproduce.analyse`), a
reference value with its source and unit, the relative difference (model - reference) /
reference, a tolerance and a verdict: ``pass`` within the tolerance, ``differs`` outside it.
Reference values never come from the simulated parameters, except for the isometric rise times,
whose reference is the closed form of the parameters simulated (a numerical check).
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import math
import os
from typing import TYPE_CHECKING, Mapping

import mujoco

from hill_mj.physics import hill
from hill_mj._io import atomic_open
from hill_mj.physics.params import preset
from hill_mj.physics.references import BARCLAY, BARCLAY_1993, BARCLAY_1993_RATIOS, BARCLAY_1996, HOLMES_2006_TABLE1
from hill_mj.outputs.trace import Trace

if TYPE_CHECKING:
    from hill_mj.reproduce import FiberResults, Reproduction

__all__ = ["Row", "VALIDATION_COLUMNS", "validation_rows", "write_validation_csv", "write_validation_md",
           "write_shortening_runs"]

#: Tolerance for quantities the simulation must reproduce from its own constants (fit recovery).
RECOVERY_RTOL = 0.005
#: Tolerance for the EDL/soleus ratios, which the abstract gives to one or two digits.
RATIO_RTOL = 0.10
#: Tolerance for the peak powers, which are given without a spread: an assumed 10 %.
PEAK_POWER_RTOL = 0.10
#: Tolerance for the isometric rise times against the closed form (sampling at dt, interpolated).
RISE_TIME_RTOL = 0.002
#: Tolerance for peak efficiencies, given without a spread (and at 25 °C, not 21 °C): an assumed 10 %.
EFFICIENCY_RTOL = 0.10
#: Holmes's printed forces must lie within this many of his noise SDs.
HOLMES_SDS = 2.0

VALIDATION_COLUMNS = ("quantity", "fiber", "model_value", "reference_value", "units", "source",
                      "relative_difference", "tolerance", "verdict")


@dataclasses.dataclass(frozen=True)
class Row:
    quantity: str
    fiber: str
    model_value: float
    reference_value: float
    units: str
    source: str
    tolerance: str
    passed: bool
    note: str = ""

    @property
    def relative_difference(self) -> float:
        return (self.model_value - self.reference_value) / self.reference_value

    @property
    def verdict(self) -> str:
        return "pass" if self.passed else "differs"


def _relative(quantity, fiber, model, reference, units, source, rtol, note="") -> Row:
    ok = abs(model - reference) <= rtol * abs(reference)
    return Row(quantity, fiber, float(model), float(reference), units, source, f"±{100 * rtol:.3g} %", ok, note)


def _spread(quantity, fiber, model, reported, note="") -> Row:
    """Within two published spreads of the published mean."""
    rtol = 2 * reported.spread / reported.value
    return _relative(quantity, fiber, model, reported.value, reported.unit,
                     f"{reported.source} ({reported.value:g} ± {reported.spread:g})", rtol, note)


def validation_rows(fibers: Mapping[str, "FiberResults"], holmes: Trace) -> list[Row]:
    """Every comparison of the report, in order."""
    rows: list[Row] = []
    constants = f"{BARCLAY}: b/(a/P0) from its constants"
    for fiber, r in fibers.items():
        ref = preset(fiber)  # Barclay's constants, whatever was simulated
        ref_peak = hill.peak_power(ref)
        reported = BARCLAY_1993[fiber]
        rows += [
            _relative("Vmax (fitted hyperbola)", fiber, r.fit.Vmax_L0_s, ref.Vmax_L0_s, "L0/s", constants, RECOVERY_RTOL),
            _relative("P0 (fitted hyperbola)", fiber, r.fit.P0_mN_mm2, ref.P0_mN_mm2, "mN/mm²", BARCLAY, RECOVERY_RTOL),
            _relative("a/P0 (fitted hyperbola)", fiber, r.fit.a_rel, ref.a_rel, "1", BARCLAY, RECOVERY_RTOL),
            _relative("b (fitted hyperbola)", fiber, r.fit.b_L0_s, ref.b_L0_s, "L0/s", BARCLAY, RECOVERY_RTOL),
            _relative("peak power", fiber, r.peak_power_mW_g, reported["peak_power"].value, "mW/g",
                      f"{reported['peak_power'].source} (reported peak)", PEAK_POWER_RTOL,
                      "peak of the hyperbola fitted to the simulated points; power = stress × strain rate ÷ density"),
            _relative("velocity at peak power", fiber, r.peak_velocity_L0_s, ref_peak.velocity_L0_s, "L0/s",
                      f"{BARCLAY}: Hill's curve from its constants", RECOVERY_RTOL),
            _relative("force at peak power", fiber, r.peak_force_mN_mm2, ref_peak.force_mN_mm2, "mN/mm²",
                      f"{BARCLAY}: Hill's curve from its constants", RECOVERY_RTOL),
            _spread("isometric heat rate", fiber, r.isometric_heat_rate_mW_g, reported["isometric_heat_rate"],
                    "slope of the simulated heat 2-3 s into the tetanus; k is a model input"),
            _spread("(heat rate + power) / isometric heat rate at 0.95 Vmax", fiber, r.energy_rate_ratio_095,
                    reported["energy_rate_ratio_095"], "Hill's shortening heat a·v gives (k + b (P0 - P)) / k"),
            _relative("time to 0.5 P0 (isometric)", fiber, r.time_to_half_P0_s,
                      float(hill.isometric_rise_time(r.params, 0.5 * r.params.P0_mN_mm2)), "s",
                      "closed form t(P) of the simulated parameters", RISE_TIME_RTOL),
            _relative("time to 0.9 P0 (isometric)", fiber, r.time_to_90_P0_s,
                      float(hill.isometric_rise_time(r.params, 0.9 * r.params.P0_mN_mm2)), "s",
                      "closed form t(P) of the simulated parameters", RISE_TIME_RTOL),
        ]
    rows += energetics_rows(fibers)
    if "soleus" in fibers and "edl" in fibers:
        s, e = fibers["soleus"], fibers["edl"]
        for quantity, model in (
            ("Vmax", e.fit.Vmax_L0_s / s.fit.Vmax_L0_s),
            ("peak_power", e.peak_power_mW_g / s.peak_power_mW_g),
            ("isometric_heat_rate", e.isometric_heat_rate_mW_g / s.isometric_heat_rate_mW_g),
        ):
            ref = BARCLAY_1993_RATIOS[quantity]
            rows.append(_relative(f"EDL/soleus ratio of {quantity.replace('_', ' ')}", "edl/soleus", model,
                                  ref.value, "1", ref.source, RATIO_RTOL))
    rows += holmes_rows(holmes)
    return rows


def _coefficients(result) -> str:
    """The fitted shortening-heat coefficients, "soleus 51.1, EDL 13.8" (refitted where the parameters
    are not the preset's: :func:`hill_mj.physics.energetics.barclay1993_shortening_heat`)."""
    from hill_mj.physics.params import preset

    parts = []
    for fiber, r in result.fibers.items():
        er = r.energetics.get("shortening_heat")
        if er is not None:
            refitted = "" if r.params == preset(fiber) else " refitted to the changed parameters"
            parts.append(f"{fiber if fiber == 'soleus' else fiber.upper()} {er.heat_model.coefficient_mN_mm2:.3g}{refitted}")
    return ", ".join(parts)


def energetics_rows(fibers: Mapping[str, "FiberResults"]) -> list[Row]:
    """Per fibre and heat model: peak efficiency (Barclay 1996) and the 0.95 Vmax energy ratio (1993)."""
    rows = []
    for fiber, r in fibers.items():
        for option, er in r.energetics.items():
            peak = BARCLAY_1996.get(fiber, {}).get("peak_efficiency")
            if peak is not None:
                rows.append(_relative(
                    f"peak mechanical efficiency ({option})", fiber, er.peak_efficiency, peak.value, "1", peak.source,
                    EFFICIENCY_RTOL, f"at v = {er.peak_efficiency_velocity_L0_s / r.params.Vmax_L0_s:.3f} Vmax; "
                                     "work / (heat + work) on the fitted hyperbola with the model's heat rate"))
            reported = BARCLAY_1993.get(fiber, {}).get("energy_rate_ratio_095")
            if option != "hill1938" and reported is not None:
                note = ("the coefficient was fitted to this value" if option == "shortening_heat"
                        else "a model built for human muscle at 37 °C, not fitted")
                rows.append(_spread(f"(heat rate + power) / isometric heat rate at 0.95 Vmax ({option})", fiber,
                                    float(er.energy_rate_ratio[-1]), reported, note))
    return rows


def write_energetics_csv(fibers: Mapping[str, "FiberResults"], path: str | os.PathLike) -> None:
    """Per fibre, heat model and clamp: velocity, force, power, heat rate, efficiency, energy ratio."""
    with atomic_open(path, "energetics CSV", newline="") as f:
        w = csv.writer(f)
        w.writerow(["fiber", "energetics", "velocity_L0_s", "velocity_rel", "force_mN_mm2", "power_mW_g",
                    "heat_rate_mW_g", "efficiency", "energy_rate_ratio"])
        for fiber, r in fibers.items():
            for option, er in r.energetics.items():
                c = er.curve
                power = c.power_mW_g
                for i in range(len(c)):
                    w.writerow([fiber, option, _fmt(c.velocity_L0_s[i]), _fmt(c.velocity_rel[i]),
                                _fmt(c.force_mN_mm2[i]), _fmt(power[i]), _fmt(er.heat_rate_mW_g[i]),
                                _fmt(er.efficiency[i]), _fmt(er.energy_rate_ratio[i])])


def holmes_rows(holmes: Trace) -> list[Row]:
    """Holmes's printed Table 1 against the simulation: forces in noise SDs, lengths to 3 decimals."""
    sd = HOLMES_2006_TABLE1["noise_sd_fraction_of_P0"] * holmes.params.P0_mN_mm2
    source = HOLMES_2006_TABLE1["source"]
    rows = []
    for printed in HOLMES_2006_TABLE1["rows"]:
        i = int(abs(holmes.time_s - printed.time_s).argmin())
        P = float(holmes.force_mN_mm2[i])
        diff_sd = (P - printed.force_mN_mm2) / sd
        rows.append(Row(f"force at t = {printed.time_s:g} s", "holmes2006", P, printed.force_mN_mm2, "mN/mm²",
                        source, f"±{HOLMES_SDS:g} noise SD ({HOLMES_SDS * sd:.2f} mN/mm²)",
                        abs(diff_sd) <= HOLMES_SDS, f"difference {diff_sd:+.2f} noise SD (SD = P0/100 = {sd:.2f})"))
        for quantity, printed_value, model in (
            ("SE length", printed.se_length_L0, holmes.se_length_L0[i]),
            ("CE length", printed.ce_length_L0, holmes.ce_length_L0[i]),
        ):
            if printed_value is not None:
                rows.append(Row(f"{quantity} at t = {printed.time_s:g} s", "holmes2006", float(model), printed_value,
                                "L0", source, "equal to 3 decimals", round(float(model), 3) == printed_value))
    return rows


def _fmt(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.6g}"


def write_validation_csv(rows: list[Row], path: str | os.PathLike) -> None:
    with atomic_open(path, "validation CSV", newline="") as f:
        w = csv.writer(f)
        w.writerow(VALIDATION_COLUMNS + ("note",))
        for r in rows:
            w.writerow([r.quantity, r.fiber, repr(r.model_value), repr(r.reference_value), r.units, r.source,
                        repr(r.relative_difference), r.tolerance, r.verdict, r.note])


def write_shortening_runs(fibers: Mapping[str, "FiberResults"], path: str | os.PathLike) -> None:
    """Per clamp: velocity, hold, how long and how far it shortened before its force was steady."""
    with atomic_open(path, "shortening-runs CSV", newline="") as f:
        w = csv.writer(f)
        w.writerow(["fiber", "velocity_L0_s", "velocity_rel", "hold_s", "settle_time_s", "shortening_distance_L0",
                    "steady_error_estimate", "steady_force_mN_mm2"])
        for fiber, r in fibers.items():
            c = r.curve
            for i, trace in enumerate(c.traces):
                w.writerow([fiber, _fmt(c.velocity_L0_s[i]), _fmt(c.velocity_rel[i]), _fmt(trace.meta["hold_s"]),
                            _fmt(c.settle_time_s[i]), _fmt(c.shortening_distance_L0[i]),
                            f"{c.steady_error_estimate[i]:.3g}", repr(float(c.force_mN_mm2[i]))])


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def departures(fibers: Mapping[str, "FiberResults"]) -> str:
    """The paragraphs on where the classic Hill model departs from Barclay's data, with their numbers."""
    s, e = fibers.get("soleus"), fibers.get("edl")
    if s is None or e is None:
        return ""
    sp, ep = BARCLAY_1993["soleus"]["peak_power"].value, BARCLAY_1993["edl"]["peak_power"].value
    sr, er = (BARCLAY_1993[f]["energy_rate_ratio_095"].value for f in ("soleus", "edl"))
    longest = max(s.curve.shortening_distance_L0.max(), e.curve.shortening_distance_L0.max())
    return (
        f"**Power.** The fitted hyperbolas recover the constants the model was given, and the EDL/soleus "
        f"ratios of Vmax ({e.fit.Vmax_L0_s / s.fit.Vmax_L0_s:.2f}) and peak power "
        f"({e.peak_power_mW_g / s.peak_power_mW_g:.2f}) match the abstract's 2.5- and 3-fold. But the peak "
        f"powers computed from the physics (stress × strain rate ÷ {s.params.density_kg_m3:g} kg/m³) are "
        f"{s.peak_power_mW_g:.1f} mW/g for soleus and {e.peak_power_mW_g:.1f} mW/g for EDL, "
        f"{100 * (s.peak_power_mW_g / sp - 1):+.0f} % and {100 * (e.peak_power_mW_g / ep - 1):+.0f} % above the "
        f"reported {sp:g} and {ep:g} mW/g (whose own ratio, {ep / sp:.2f}, is not the abstract's 3-fold). The "
        f"model is not rescaled to hide this. Hill's constants fix the peak at a·b·(s − 1)² with "
        f"s = sqrt(1 + P0/a), so the difference lies in what the constants are normalised by, which this "
        f"reproduction cannot settle: b may be per a different reference length (fibre or fibre-bundle "
        f"length, or a length at another sarcomere spacing) than the one power is divided by; the mass in "
        f"mW/g is that of the whole preparation, not all of which is shortening fibre, while the model "
        f"treats every gram as contractile; and a peak read from measured points need not equal the "
        f"maximum of a hyperbola fitted to them.\n\n"
        f"**Energy.** With Hill's (1938) heat of shortening a·v, the CE's total energy rate is k + b (P0 − P), "
        f"so at 0.95 Vmax it is {s.energy_rate_ratio_095:.2f} times the isometric heat rate for soleus and "
        f"{e.energy_rate_ratio_095:.2f} times for EDL. Barclay measured {sr:g} and {er:g}: soleus liberates "
        f"more extra energy while shortening than the model allows, and EDL far less. One coefficient "
        f"shared by the force–velocity curve and the shortening heat cannot give both; mammalian fibres need "
        f"a shortening-heat coefficient of their own.\n\n"
        f"**Protocol.** The model has no force–length relation, so each clamp shortens for as long as its "
        f"force needs to settle (up to {longest:.2f} L0 here) without the excursion changing the force. A real "
        f"fibre bundle shortening that far would leave the plateau of its force–length curve; a model with a "
        f"force–length relation would need shorter clamps or a looser steady-state criterion."
    )


def write_validation_md(result: "Reproduction", rows: list[Row], path: str | os.PathLike, *,
                        date: datetime.date | None = None) -> None:
    """The report. Without ``date`` (the default) it depends only on the inputs and the versions, so
    reruns give the same bytes on any day."""
    from hill_mj import __version__

    lines = [
        "# hill_mj validation: Barclay, Constable & Gibbs 1993 and Holmes 2006\n",
        f"Generated by `hill-mj reproduce`{f' on {date.isoformat()}' if date else ''} with hill_mj {__version__} "
        f"and MuJoCo {mujoco.__version__}. Every model value comes from the MuJoCo simulations written beside "
        f"this file; relative difference = (model − reference) / reference; a row passes within its tolerance.\n",
        "## Parameters simulated\n",
    ]
    param_rows = []
    for fiber, p in [(f, r.params) for f, r in result.fibers.items()] + [("holmes2006", result.holmes.params)]:
        ref = preset(fiber)
        changed = [k for k, v in p.as_dict().items() if v != getattr(ref, k)]
        param_rows.append([fiber, f"{p.P0_mN_mm2:.5g}", f"{p.a_rel:.4g}", f"{p.b_L0_s:.4g}", f"{p.k_mW_g:.4g}",
                           f"{p.alpha_mN_mm2_per_L0:.5g}", f"{p.Lse0_L0:g}",
                           ", ".join(changed) + " changed from the preset" if changed else "the preset"])
    lines.append(_md_table(["fibre", "P0 [mN/mm²]", "a/P0", "b [L0/s]", "k [mW/g]", "alpha [mN/mm² per L0]",
                            "Lse0 [L0]", ""], param_rows))
    lines.append("\n## Comparisons\n")
    lines.append(_md_table(
        ["quantity", "fibre", "model", "reference", "units", "rel. diff.", "tolerance", "verdict", "source / note"],
        [[r.quantity, r.fiber, _fmt(r.model_value), _fmt(r.reference_value), r.units,
          f"{100 * r.relative_difference:+.2f} %", r.tolerance, f"**{r.verdict}**",
          r.source + (f"; {r.note}" if r.note else "")] for r in rows]))
    sd = HOLMES_2006_TABLE1["noise_sd_fraction_of_P0"] * result.holmes.params.P0_mN_mm2
    lines.append(f"\n## Holmes 2006 Table 1, side by side\n\nHolmes adds Gaussian noise of SD P0/100 = {sd:.2f} "
                 f"mN/mm² to each printed force, so his forces are one noisy draw; the simulation is noise-free.\n")
    lines.append(_md_table(["t [s]", "quantity", "Holmes (printed)", "hill_mj", "difference", "in noise SDs"],
                           [[f"{r.quantity.split('= ')[1]}", r.quantity.split(" at")[0], _fmt(r.reference_value),
                             f"{r.model_value:.5g}", f"{r.model_value - r.reference_value:+.3g}",
                             f"{(r.model_value - r.reference_value) / sd:+.2f}" if r.units == "mN/mm²" else "—"]
                            for r in rows if r.fiber == "holmes2006"]))
    rtol = min(r.curve.meta["steady_rtol"] for r in result.fibers.values())
    rtol_text = f"{rtol:g}".replace("e-0", "e-")  # 1e-7, not 1e-07
    lines.append("\n## Shortening needed before each force was steady\n\nThe steady force is read once the "
                 f"bound on its remaining relative error, from the CE's own relaxation rate, is below {rtol_text} "
                 "(`hill_mj.protocols.rig`); the Hill model "
                 "here has no force–length relation, so the distance shortened does not change the force.\n")
    run_rows = []
    for fiber, r in result.fibers.items():
        c = r.curve
        for i in range(len(c)):
            run_rows.append([fiber, f"{c.velocity_rel[i]:.3f}", f"{c.velocity_L0_s[i]:.4g}", f"{c.settle_time_s[i]:.3g}",
                             f"{c.shortening_distance_L0[i]:.3f}", f"{c.force_mN_mm2[i]:.6g}"])
    lines.append(_md_table(["fibre", "v/Vmax", "v [L0/s]", "shortened for [s]", "distance [L0]", "steady P [mN/mm²]"],
                           run_rows))
    energy_rows = [[fiber, option, f"{er.isometric_heat_rate_mW_g:.4g}", f"{er.energy_rate_ratio[-1]:.3g}",
                    f"{er.peak_efficiency:.3f}", f"{er.peak_efficiency_velocity_L0_s / r.params.Vmax_L0_s:.3f}"]
                   for fiber, r in result.fibers.items() for option, er in r.energetics.items()]
    if energy_rows:
        lines.append(
            "\n## Energetics under each heat model\n\n`hill1938`: dH/dt = k + a v (the model of every other result); "
            f"`shortening_heat`: k + c v with c fitted to Barclay's 0.95 Vmax energy ratio ({_coefficients(result)} "
            "mN/mm²); `umberger2003`: Umberger et al. 2003 as in OpenSim (full activation, pure slow soleus, pure "
            "fast EDL). Every number is read from MuJoCo runs with that heat model (`energetics.csv`). Reference: "
            "(heat rate + power)/isometric heat rate at 0.95 Vmax 5.21 ± 0.58 (soleus) and 1.62 ± 0.37 (EDL), "
            "Barclay 1993 at 21 °C; peak efficiency 0.425 (soleus) and 0.333 (EDL), Barclay 1996 at 25 °C.\n")
        lines.append(_md_table(["fibre", "heat model", "isometric heat rate [mW/g]", "ratio at 0.95 Vmax",
                                "peak efficiency", "at v/Vmax"], energy_rows))
    text = departures(result.fibers)
    if text:
        lines.append("\n## Where the classic Hill model departs from the data\n\n" + text + "\n")
    with atomic_open(path, "validation report") as f:
        f.write("\n".join(lines))
