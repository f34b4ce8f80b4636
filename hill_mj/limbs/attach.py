"""Attach a Hill muscle–tendon unit, sized in physical units, to any tendon of any MjSpec.

A fibre preset (``soleus``, ``edl``, ``holmes2006``) gives the muscle its dimensionless shape:
a/P0, b (in CE lengths per second), its specific tension P0, its heat rate per mass and its
activation time constants. You give its size: the maximal isometric force (or the physiological
cross-sectional area), the optimal CE length and the tendon slack length, in metres, and the
tendon's stiffness (as its strain at the maximal force, or in N/m).

The muscle's reference state is the model's initial pose: there its SE is just taut and its CE
spans the rest of the tendon, L0 = the tendon length at qpos0 (the Hill model's own L0, "the
initial muscle–tendon length"). The conversion to the normalised model (:mod:`hill_mj.engine.model`):

    X = L0 [m],  F = F0 / P0 [N per mN/mm²],  Lse0 = L_slack / L0,  Lopt = L_opt / L0,
    b [L0/s] = b [L_opt/s] × L_opt / L0,  alpha = P0 / (strain × Lse0)  (or stiffness × X / F).

The heat rate per mass k applies to the muscle's mass, by default its fibre volume × 1060 kg/m³
(PCSA × L_opt × density); the normalised model's density is set to make its volume (PCSA × L0)
weigh that mass.

A muscle slack at the initial pose (its tendon no longer than the slack length plus the stretch at F0)
is normalised by its nominal length instead, X = L_slack + L_opt cos(pennation), and its reset state is
its equilibrium at the initial pose (:mod:`hill_mj.engine.equilibrium`): slack, tendon force 0, the fibre at
its shortest, so that it is the same muscle as one attached taut wherever the MTU later lengthens
(tests/test_slack.py).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco

from hill_mj.physics import units
from hill_mj.physics.curves import DeGrooteCurves, MillardCurves, MuJoCoCurves, ThelenCurves, passive_rest_stress
from hill_mj.physics.energetics import HeatModel
from hill_mj.engine.model import (ECCENTRIC_FORCE_RATIO, EXCITATION, FORCE_LENGTH_SHAPE, ModelError, add_muscle,
                                  check_curves_argument)
from hill_mj.physics.params import ACTIVATION_PRESETS, Activation, HillParams, ParameterError, preset
from hill_mj.physics.pennation import PENNATION_FAMILIES, check_pennation_angle, fibre_width

__all__ = ["attach_muscle", "AttachedMuscle", "DEFAULT_TENDON_STRAIN", "tendon_lengths_at_reset"]

#: Tendon strain at the maximal isometric force, Thelen (2003) J Biomech Eng 125:70 (0.04).
DEFAULT_TENDON_STRAIN = 0.04


@dataclasses.dataclass(frozen=True)
class AttachedMuscle:
    """What :func:`attach_muscle` added: the normalised parameters and the scales to physical units."""

    name: str
    params: HillParams
    force_scale_N: float  # N per mN/mm²
    length_scale_m: float  # m per L0: the tendon length at the initial pose (slack there: the nominal length)
    mass_kg: float
    max_force_N: float


def tendon_lengths_at_reset(spec: mujoco.MjSpec) -> dict[str, float]:
    """Every named tendon's length at the model's initial pose (qpos0), in metres."""
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ModelError(f"the model does not compile, so its tendon lengths are unknown: {exc}") from None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return {model.tendon(i).name: float(data.ten_length[i]) for i in range(model.ntendon) if model.tendon(i).name}


#: The least SE stretch at F0 attach_muscle accepts, as a fraction of the tendon's length at the
#: initial pose. The SE force is alpha times the stretch, the difference of two lengths of order 1
#: (in L0): below about 1e-15 of them rounding alone is the whole stretch. Measured on a 0.3 m MTU at
#: full excitation: a stretch of 1.3e-13 x gives the rigid-tendon force within 0.01 % of F0, 3e-15 x
#: within 2 %, 1.5e-17 x no force at all; this bound keeps a margin of 100 over the first.
MIN_SE_STRETCH_FRACTION = 1e-12


def _reference_length_m(pose_m: float, optimal_m: float, slack_m: float, pennation_rad: float, max_force_N: float,
                        tendon_strain: float | None, stiffness_N_m: float | None) -> float:
    """The MTU length X, m, that attach_muscle normalises by: the tendon's length at the initial pose where
    a taut tendon fits there with room to stretch to F0 (longer than the slack length by more than the
    stretch at F0), else (a muscle slack, or nearly, at the initial pose) its nominal length, the slack
    length plus the optimal fibre's length along the tendon, L_slack + L_opt cos(pennation). The stretch
    at F0 (strain x L_slack, or F0 / stiffness) does not depend on X."""
    given = stiffness_N_m if stiffness_N_m is not None else (
        DEFAULT_TENDON_STRAIN if tendon_strain is None else tendon_strain)
    if isinstance(given, bool) or not isinstance(given, (int, float)) or not 0.0 < given < math.inf:
        return pose_m  # attach_muscle refuses the value itself, naming it
    stretch_m = max_force_N / given if stiffness_N_m is not None else given * slack_m
    if pose_m - slack_m > stretch_m:
        return pose_m
    return slack_m + optimal_m * math.cos(pennation_rad)


def _value(owner: str, name: str, value, unit: str, *, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and (
        value >= 0 if allow_zero else value > 0)
    if not ok:
        rule = "zero or positive and finite" if allow_zero else "positive and finite"
        raise ParameterError(f"{owner}: {name} = {value!r} {unit} is not allowed: it must be {rule}")
    return float(value)


def attach_muscle(
    spec: mujoco.MjSpec,
    *,
    name: str,
    tendon: str,
    optimal_length_m: float,
    tendon_slack_length_m: float,
    max_force_N: float | None = None,
    pcsa_mm2: float | None = None,
    fiber: str = "edl",
    a_rel: float | None = None,
    b_per_s: float | None = None,
    tendon_strain: float | None = None,
    se_stiffness_N_m: float | None = None,
    k_mW_g: float | None = None,
    mass_kg: float | None = None,
    activation: Activation | str | None = "fiber",
    force_length: bool = False,
    eccentric_force_ratio: float = ECCENTRIC_FORCE_RATIO,
    heat_model: HeatModel | None = None,
    tendon_length_m: float | None = None,
    curves: str = "hill",
    mujoco_curves: MuJoCoCurves | None = None,
    degroote_curves: DeGrooteCurves | None = None,
    thelen_curves: ThelenCurves | None = None,
    millard_curves: MillardCurves | None = None,
    implicit: bool = True,
    activation_update: str | None = None,
    replace: bool = False,
    initial_activation: float | None = None,
    pennation_angle_rad: float = 0.0,
    tendon_curve: str = "linear",
) -> AttachedMuscle:
    """Add a Hill MTU called ``name`` on the tendon ``tendon`` (fixed or spatial) of ``spec``.

    Args:
        optimal_length_m: optimal CE (fibre) length L_opt, m.
        tendon_slack_length_m: SE slack length L_slack, m.
        max_force_N / pcsa_mm2: the maximal isometric force F0, N, or the physiological
            cross-sectional area, mm² (then F0 = PCSA × the fibre's P0); give exactly one.
        fiber: the preset giving a/P0, b, P0, k and the activation time constants.
        a_rel, b_per_s: Hill's a/P0 and b in optimal CE lengths per second (default: the fibre's).
        tendon_strain / se_stiffness_N_m: the SE's strain at F0 (default
            :data:`DEFAULT_TENDON_STRAIN`) or its stiffness, N/m; give at most one.
        k_mW_g: isometric heat rate per mass (default: the fibre's).
        mass_kg: the muscle's mass (default: PCSA × L_opt × 1060 kg/m³).
        activation: "fiber" (the fibre's time constants), an :class:`~hill_mj.physics.params.Activation`,
            None for maximal activation with no excitation input, or "excitation"
            (:data:`hill_mj.EXCITATION`) for no activation dynamics, the activation equal to the excitation.
        force_length: add the Gaussian force–length relation (Thelen 2003, shape 0.45).
        eccentric_force_ratio: the lengthening branch's plateau (default 1.8; 0 keeps Hill's
            hyperbola, under which a relaxed muscle brakes any stretch, see :func:`add_muscle`).
        heat_model: one of :mod:`hill_mj.physics.energetics` (default: Hill 1938).
        tendon_length_m: the tendon's length at the initial pose, if known (else the spec is
            compiled to measure it).
        curves: the CE's curve family (:mod:`hill_mj.physics.curves`): "hill" (Hill's hyperbola, the
            options above) or "mujoco" (MuJoCo's own curves from ``mujoco_curves``, including its
            vmax; ``b_per_s``, ``force_length`` and ``eccentric_force_ratio`` then do not apply), or
            "degroote2016" (De Groote et al. 2016's curves as OpenSim has them, from ``degroote_curves``,
            including its max_contraction_velocity; the same options do not apply, nor ``mujoco_curves``), or
            "thelen2003" (Thelen 2003's curves as OpenSim's Thelen2003Muscle has them, from
            ``thelen_curves``, including its max_contraction_velocity and Af, which set a/P0 and b; nor
            do ``a_rel`` and ``b_per_s`` apply).
        mujoco_curves: a MuJoCo muscle's curves (:class:`hill_mj.physics.curves.MuJoCoCurves`; default
            MuJoCo's defaults for the "mujoco" family); for the "hill" family its ``fpmax`` and
            ``lmax`` give the passive element (None: none).
        degroote_curves: the "degroote2016" family's curves (:class:`hill_mj.physics.curves.DeGrooteCurves`,
            default OpenSim's defaults). Its ``tendon_strain_at_one_norm_force`` is the linear tendon's
            strain at F0 unless ``tendon_strain`` or ``se_stiffness_N_m`` is given (hill_mj's tendon is
            linear; De Groote's exponential tendon curve is not applied).
        thelen_curves: the "thelen2003" family's curves (:class:`hill_mj.physics.curves.ThelenCurves`, default
            OpenSim's defaults). Its ``FmaxTendonStrain`` is the linear tendon's strain at F0 unless
            ``tendon_strain`` or ``se_stiffness_N_m`` is given (Thelen's toe-and-line tendon curve,
            :func:`hill_mj.physics.curves.thelen_tendon_force`, is not applied).
        millard_curves: the "millard2012" family's curves (:class:`hill_mj.physics.curves.MillardCurves`, default
            OpenSim 4.6's defaults: the damped model): their max_contraction_velocity sets b (``b_per_s``
            does not apply), their ``tendon_strain_at_one_norm_force`` the tendon's strain at F0 unless
            ``tendon_strain`` or ``se_stiffness_N_m`` is given; ``tendon_curve="millard2012"`` applies
            Millard's toe-and-line tendon curve.
        implicit: the backward-Euler update of the fibre–tendon loop, stable at any time step
            (default); False for the explicit one.
        activation_update: "exact" (the default with ``implicit``: the activation ODE solved over
            the step, accurate at any time step) or "euler" (MuJoCo's own Euler step of it, as its
            muscles have; the default without ``implicit``, and what conversions use); for De Groote's
            law (``Activation.degroote2016()``) "log-rk4", its one update and default.
        replace: turn the existing actuator ``name`` into the Hill muscle, in place (as
            :func:`hill_mj.convert_muscles` does).
        initial_activation: None (default): the reset state is the muscle's rest, below. A value in
            [0, 1]: the reset state (the model's initial pose) is the muscle's equilibrium at that
            activation, its SE carrying what the CE does there (:func:`hill_mj.equilibrate`'s
            balance; at 0 the rest). ``mj_resetData`` zeroes an activation state, so set act A (and
            ctrl) to this activation after a reset, or the muscle starts from A = 0.
        pennation_angle_rad: the fibres' pennation angle at their optimal length, rad, in [0, pi/2)
            (OpenSim's ``pennation_angle_at_optimal``; default 0, none): the constant-thickness model of
            :mod:`hill_mj.physics.pennation`, for ``curves="degroote2016"``, ``"thelen2003"`` and ``"millard2012"``. The fibres' length along the
            tendon at the initial pose is then the tendon length less the slack length (the fibres
            themselves are sqrt(that² + (L_opt sin(pennation))²) long).
        tendon_curve: the SE's force-strain curve, "linear" (default) or, for ``curves="degroote2016"``,
            "degroote2016": De Groote's exponential, for ``curves="thelen2003"``, "thelen2003": Thelen's toe
            and line, for ``curves="millard2012"``, "millard2012": Millard's Bézier toe and line, through the same
            strain at F0; for any of these three families "rigid", OpenSim's ``ignore_tendon_compliance``
            (:func:`hill_mj.add_muscle`), and for ``curves="mujoco"`` "rigid", MuJoCo's own muscle on the fibre
            (without the compliant update's fibre damping) (what :func:`hill_mj.convert_muscles` gives with ``tendon_strain=0``;
            the tendon's strain at F0 is then recorded, never applied).

    With a passive element the muscle's reference state (the model's initial pose) is its rest:
    the SE carries what the stretched passive element pulls (:func:`hill_mj.engine.model.rest_shortening`);
    a "thelen2003" or "millard2012" muscle's, never below its minimum_activation, and a nonlinear tendon's, is its
    equilibrium at activation 0.
    """
    owner = f"attach_muscle({name!r})"
    pennation = check_pennation_angle(pennation_angle_rad, owner)
    if pennation != 0.0 and curves not in PENNATION_FAMILIES:
        raise ParameterError(f"{owner}: pennation_angle_rad = {pennation_angle_rad!r} rad needs curves="
                             f"{', '.join(repr(f) for f in PENNATION_FAMILIES[:-1])} or {PENNATION_FAMILIES[-1]!r} (the {curves!r} family has no "
                             f"parameter slot for a pennation angle); use 0")
    shape = preset(fiber)
    L_opt = _value(owner, "optimal_length_m", optimal_length_m, "m")
    L_slack = _value(owner, "tendon_slack_length_m", tendon_slack_length_m, "m")
    if (max_force_N is None) == (pcsa_mm2 is None):
        raise ParameterError(f"{owner}: give exactly one of max_force_N and pcsa_mm2 "
                             f"(got max_force_N = {max_force_N!r}, pcsa_mm2 = {pcsa_mm2!r})")
    P0 = shape.P0_mN_mm2
    if max_force_N is not None:
        F0 = _value(owner, "max_force_N", max_force_N, "N")
    else:
        F0 = float(units.stress_to_force_N(P0, _value(owner, "pcsa_mm2", pcsa_mm2, "mm²")))
    area_mm2 = float(units.force_N_to_stress(F0, 1.0)) / P0  # F0 / P0 in mm²
    check_curves_argument(owner, "thelen_curves", thelen_curves, ThelenCurves, "hill_mj.ThelenCurves", "thelen2003",
                          curves)
    if curves == "thelen2003":
        thelen_curves = ThelenCurves() if thelen_curves is None else thelen_curves
        for option, value, off in (("a_rel", a_rel, None), ("b_per_s", b_per_s, None),
                                   ("mujoco_curves", mujoco_curves, None), ("degroote_curves", degroote_curves, None),
                                   ("force_length", force_length, False)):
            if value is not off:
                raise ParameterError(f"{owner}: {option} = {value!r} does not apply to curves='thelen2003' (its "
                                     f"curves, Af = a/P0 and speed come from thelen_curves)")
        a_rel = thelen_curves.Af
        b_per_s = thelen_curves.max_contraction_velocity * a_rel  # so that Vmax = b / a_rel = vmax
        eccentric_force_ratio = 0.0
        if tendon_strain is None and se_stiffness_N_m is None:
            tendon_strain = thelen_curves.FmaxTendonStrain
    a_rel = shape.a_rel if a_rel is None else _value(owner, "a_rel", a_rel, "(a/P0)")
    if curves == "mujoco":
        mujoco_curves = MuJoCoCurves() if mujoco_curves is None else mujoco_curves
        if b_per_s is not None:
            raise ParameterError(f"{owner}: b_per_s belongs to the 'hill' curves; the 'mujoco' curves take their "
                                 f"speed from mujoco_curves.vmax_Lopt_s")
        b_per_s = mujoco_curves.vmax_Lopt_s * a_rel  # so that Vmax = b / a_rel = vmax
        force_length, eccentric_force_ratio = False, 0.0
    check_curves_argument(owner, "degroote_curves", degroote_curves, DeGrooteCurves, "hill_mj.DeGrooteCurves",
                          "degroote2016", curves)
    check_curves_argument(owner, "millard_curves", millard_curves, MillardCurves,
                          "hill_mj.physics.curves.MillardCurves", "millard2012", curves)
    if curves == "millard2012":
        millard_curves = MillardCurves() if millard_curves is None else millard_curves
        for option, value, off in (("b_per_s", b_per_s, None), ("mujoco_curves", mujoco_curves, None),
                                   ("degroote_curves", degroote_curves, None), ("force_length", force_length, False)):
            if value is not off:
                raise ParameterError(f"{owner}: {option} = {value!r} does not apply to curves='millard2012' (its "
                                     f"curves and speed come from millard_curves)")
        b_per_s = millard_curves.max_contraction_velocity * a_rel  # so that Vmax = b / a_rel = vmax
        eccentric_force_ratio = 0.0
        if tendon_strain is None and se_stiffness_N_m is None:
            tendon_strain = millard_curves.tendon_strain_at_one_norm_force
    if curves == "degroote2016":
        degroote_curves = DeGrooteCurves() if degroote_curves is None else degroote_curves
        for option, value, off in (("b_per_s", b_per_s, None), ("mujoco_curves", mujoco_curves, None),
                                   ("force_length", force_length, False)):
            if value is not off:
                raise ParameterError(f"{owner}: {option} = {value!r} does not apply to curves='degroote2016' (its "
                                     f"curves and speed come from degroote_curves)")
        b_per_s = degroote_curves.max_contraction_velocity * a_rel  # so that Vmax = b / a_rel = vmax
        eccentric_force_ratio = 0.0
        if tendon_strain is None and se_stiffness_N_m is None:
            tendon_strain = degroote_curves.tendon_strain_at_one_norm_force
    b_per_s = shape.b_L0_s / shape.Lce0_L0 if b_per_s is None else _value(owner, "b_per_s", b_per_s, "L_opt/s")
    if tendon_strain is not None and se_stiffness_N_m is not None:
        raise ParameterError(f"{owner}: give at most one of tendon_strain and se_stiffness_N_m")
    k = shape.k_mW_g if k_mW_g is None else _value(owner, "k_mW_g", k_mW_g, "mW/g", allow_zero=True)
    if isinstance(activation, str) and activation != EXCITATION:
        if activation != "fiber":
            raise ParameterError(f"{owner}: activation = {activation!r}: use 'fiber', an Activation, "
                                 f"{EXCITATION!r} or None")
        activation = ACTIVATION_PRESETS[fiber]
    if activation_update is None and isinstance(activation, Activation) and activation.law == "degroote2016":
        activation_update = "log-rk4"  # De Groote's law has this one update

    if tendon_length_m is None:
        lengths = tendon_lengths_at_reset(spec)
        if tendon not in lengths:
            raise ModelError(f"{owner}: tendon {tendon!r} not in the model; its tendons are: "
                             f"{', '.join(repr(t) for t in lengths) or '(none)'}")
        tendon_length_m = lengths[tendon]
    X_pose = _value(owner, "tendon length at the initial pose", tendon_length_m, "m")
    X = _reference_length_m(X_pose, L_opt, L_slack, pennation, F0, tendon_strain, se_stiffness_N_m)
    F = F0 / P0
    Lse0 = L_slack / X
    if se_stiffness_N_m is not None:
        alpha = _value(owner, "se_stiffness_N_m", se_stiffness_N_m, "N/m") * X / F
    else:
        strain = DEFAULT_TENDON_STRAIN if tendon_strain is None else _value(owner, "tendon_strain", tendon_strain, "")
        alpha = P0 / (strain * Lse0)
    stretch_m = P0 / alpha * X  # SE stretch at F0
    if stretch_m < MIN_SE_STRETCH_FRACTION * X:
        raise ParameterError(
            f"{owner}: at its maximal force {F0:.6g} N the tendon would stretch by only {stretch_m:.3g} m, "
            f"{stretch_m / X:.3g} x the tendon length {X:.6g} m (below MIN_SE_STRETCH_FRACTION = "
            f"{MIN_SE_STRETCH_FRACTION:g}): too stiff for its force to be resolved; use a longer "
            f"tendon_slack_length_m (now {L_slack:.3g} m), a larger tendon_strain or a smaller se_stiffness_N_m"
        )
    if stretch_m >= X - L_slack:
        raise ParameterError(
            f"{owner}: at its maximal force {F0:.6g} N the tendon would stretch by {stretch_m:.6g} m, at least the "
            f"whole fibre length at the {'initial pose' if X == X_pose else 'reference length'} ({X - L_slack:.6g} m "
            f"= tendon length {X:.6g} m - slack length {L_slack:.6g} m); use a stiffer tendon (smaller "
            f"tendon_strain) or a shorter slack length"
        )
    mass = (units.MUSCLE_DENSITY_KG_M3 * area_mm2 * 1e-6 * L_opt if mass_kg is None
            else _value(owner, "mass_kg", mass_kg, "kg"))
    density = mass / (area_mm2 * 1e-6 * X)
    try:
        params = HillParams(P0, a_rel * P0, b_per_s * L_opt / X, alpha, Lse0, k, density)
    except ParameterError as exc:
        raise ParameterError(f"{owner}: {exc}") from None
    passive = degroote_curves if curves == "degroote2016" else mujoco_curves
    nonlinear = tendon_curve != "linear"
    pull = 0.0 if passive is None or curves in ("thelen2003", "millard2012") or nonlinear else passive_rest_stress(
        params.Lce0_L0, L_opt / X, P0, alpha, passive, fibre_width_L0=fibre_width(L_opt / X, pennation))
    if (curves in ("thelen2003", "millard2012") or nonlinear) and initial_activation is None:  # its rest: the balance at activation 0
        initial_activation = 0.0
    if X != X_pose:  # slack at the initial pose: the reset state is the balance there (the slack state)
        pull, initial_activation = 0.0, 0.0 if initial_activation is None else initial_activation
    start = {} if initial_activation is None else {"initial_activation": initial_activation,
                                                   "initial_length_L0": X_pose / X}
    add_muscle(spec, params, name=name, tendon=tendon, length_ref_L0=1.0 - pull / alpha, heat_model=heat_model,
               activation=activation, force_length_shape=FORCE_LENGTH_SHAPE if force_length else 0.0,
               optimal_length_L0=L_opt / X, eccentric_force_ratio=eccentric_force_ratio, force_scale_N=F,
               length_scale_m=X, mass_kg=mass, curves=curves, mujoco_curves=mujoco_curves,
               degroote_curves=degroote_curves if curves == "degroote2016" else None,
               thelen_curves=thelen_curves if curves == "thelen2003" else None,
               millard_curves=dataclasses.replace(millard_curves, tendon_strain_at_one_norm_force=P0 / (alpha * Lse0))
               if curves == "millard2012" else None, implicit=implicit,
               activation_update=activation_update or ("exact" if implicit and activation != EXCITATION else "euler"),
               replace=replace, pennation_angle_rad=pennation, tendon_curve=tendon_curve, **start)
    return AttachedMuscle(name, params, F, X, mass, F0)
