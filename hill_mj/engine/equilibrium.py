"""Equilibrium start: put Hill muscles where their fibre and tendon forces balance (OpenSim's equilibrateMuscles).

A Hill muscle is in equilibrium when its CE moves with its MTU, so that its SE length, and with it
the force, does not change: v_ce(x) = v_mtu, with v_ce the velocity law of the muscle's curve family
(:func:`hill_mj.engine.actuator.ce_velocity`, shortening positive) at CE shortening x, and v_mtu the MTU's
shortening velocity (0 for a static pose). The SE stress alpha (L - L_ref + x) (or a nonlinear tendon's
P_T(L - L_ref + x), whose force slot is set to it too) rises with x and the
fibre shortens, so v_ce falls with x and the root is bracketed between

* x = L_ref - L, the SE just taut (stress 0): where v_ce there is at most v_mtu the fibre cannot
  take up the slack faster than the MTU gives it (a relaxed fibre not pulled by its passive element,
  or an MTU shortening faster than the unloaded fibre): the equilibrium is that state, force 0, the
  fibre as long as the MTU leaves beside the slack tendon (it does not move: any shorter fibre
  would do as well, and this one is loaded by the least stretch);
* and a larger x found by doubling the SE stretch from P0 / alpha, up to the shortest fibre
  (:func:`shortest_fibre_projection_L0`).

**Slack and near-slack poses** (OpenSim 4.6's Thelen2003Muscle, measured: its fibre stops at its
minimum length, h / sin(acos(0.1)), 0 without pennation). Where the MTU is no longer than the tendon
slack length plus the shortest fibre's projection, no taut tendon fits: the equilibrium is the slack
state, tendon force 0 and the fibre at its shortest (at any activation). Where the MTU is a little
longer, but the fibre at its shortest would still shorten (static or shortening MTU), the fibre stays
there and the tendon carries what its stretch L - Lse0 - l_p,min gives. OpenSim's
Millard2012EquilibriumMuscle stops its fibre at a longer minimum (also its active force-length curve's
shortest, 0.4441 Lopt by default), and OpenSim's DeGrooteFregly2016Muscle has no equilibrium at a slack
pose (equilibrateMuscles throws): for those classes the slack state here is hill_mj's convention, with
the same tendon force, 0.

Solving on the family's own law (Brent's method on a bracket of a monotone function) makes this
family-agnostic: a new curve family needs nothing here, nor pennation (:mod:`hill_mj.physics.pennation`: s and
v_ce are then those of the fibre's projection on the tendon, which moves with the MTU at equilibrium, and
the law balances the tendon force against the fibre force times cos(alpha)). For a static pose the balance is, per
family, SE stress = P0 q + passive (Hill's hyperbola at v = 0; MuJoCo's P = P0 [A FL + FP]), which the
tests check in closed form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import mujoco
import numpy as np
from scipy.optimize import brentq

from hill_mj.engine.actuator import ce_velocity, rigid_stress, shortest_projection, velocity_law
from hill_mj.engine.model import TENDON_RIGID, ModelError, Muscle, selected_muscles, tendon_slots

__all__ = ["equilibrium_shortening", "balance_shortening", "equilibrate", "shortest_fibre_projection_L0", "slot_stress",
           "EQUILIBRIUM_XTOL_L0"]

#: Absolute tolerance of the equilibrium CE shortening, L0: an SE stress error of alpha times it
#: (1e-10 P0 at a tendon strain of 0.04 on a slack length of 0.25 L0).
EQUILIBRIUM_XTOL_L0 = 1e-12
#: How many doublings of the SE stretch the bracket search tries (from P0 / alpha: up to 2^60 P0).
_MAX_DOUBLINGS = 60


def shortest_fibre_projection_L0(law: tuple) -> float:
    """The shortest fibre's length along the tendon, L0, for a velocity law's constants
    (:func:`hill_mj.engine.actuator.velocity_law`): h cot(MAX_PENNATION_ANGLE_RAD) = 0.1005 h, h the fibre's
    width (:mod:`hill_mj.physics.pennation`; 0 without pennation). The fibre is then h / sin(acos(0.1)) long:
    OpenSim's MuscleFixedWidthPennationModel minimum fibre length, where Thelen2003Muscle puts its fibre
    when the MTU is too short for a taut tendon beside a longer one (measured against OpenSim 4.6 in
    tests/test_slack.py; 0 without pennation there too). A millard2012 fibre's shortest is Millard's own,
    min_norm_active_fiber_length Lopt or that bound (:func:`hill_mj.engine.actuator.millard_constants`), where
    OpenSim's Millard2012EquilibriumMuscle puts a slack muscle's fibre."""
    return float(shortest_projection(law))


def equilibrium_shortening(model: mujoco.MjModel, mu: Muscle, length_L0: float, activation: float,
                           velocity_L0_s: float = 0.0) -> float:
    """The CE shortening s, L0, at which muscle ``mu`` of ``model`` is in equilibrium at MTU length
    ``length_L0`` (L0), activation ``activation`` in [0, 1] and MTU lengthening rate
    ``velocity_L0_s`` (L0/s, as ``d.actuator_velocity``; 0: a static pose): the root of
    v_ce(s) = -velocity_L0_s on the muscle's own velocity law (module docstring).

    Where the tendon is slack at equilibrium (see the module docstring) the SE is just taut,
    s = L_ref - L, and carries nothing; where the MTU is too short for that (a slack pose) the fibre is
    at its shortest, s = Lce_ref - :func:`shortest_fibre_projection_L0`, the tendon slack (force 0).
    Raises :class:`~hill_mj.engine.model.ModelError` where no equilibrium exists (the MTU lengthens faster
    than the fibre can at any force)."""
    owner = f"equilibrium of Hill muscle {mu.name!r}"
    if isinstance(activation, bool) or not isinstance(activation, (int, float)) or not 0.0 <= activation <= 1.0:
        raise ModelError(f"{owner}: activation = {activation!r} is not allowed: it must be in [0, 1]")
    for name, value in (("length_L0", length_L0), ("velocity_L0_s", velocity_L0_s)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ModelError(f"{owner}: {name} = {value!r} is not allowed: it must be a finite number")
    law = velocity_law(model.actuator_dynprm[mu.actuator], model.actuator_gainprm[mu.actuator],
                       tendon_slots(model, mu.actuator))
    return balance_shortening(law, float(length_L0) - mu.length_ref_L0, float(velocity_L0_s), float(activation),
                              owner=owner)


def balance_shortening(law: tuple, e_L0: float, lengthening_L0_s: float, activation: float, *,
                       owner: str = "equilibrium") -> float:
    """:func:`equilibrium_shortening` on a velocity law's constants (:func:`hill_mj.engine.actuator.velocity_law`),
    with e_L0 the MTU length beyond L_ref, L0 (the SE stretch is e + s): what :func:`hill_mj.add_muscle`
    uses before the model exists. ``owner`` names the muscle in errors."""
    P0, alpha, lce_ref = law[1], law[4], law[5]
    e, lengthening, A = float(e_L0), float(lengthening_L0_s), float(activation)
    target = -lengthening  # the CE shortens as fast as the MTU does

    def excess(x: float) -> float:
        return ce_velocity(law, e, lengthening, x, A) - target

    taut, fibre = -e, lce_ref - shortest_fibre_projection_L0(law)  # s = fibre: the shortest fibre
    if law[24] == TENDON_RIGID:  # the fibre where the MTU puts it, at any activation (slack below the slack length)
        return taut
    if taut >= fibre:  # slack: the MTU no longer than the slack length plus the shortest fibre
        return fibre
    if excess(taut) <= 0.0:
        return taut
    if lengthening <= 0.0 and excess(fibre) > 0.0:  # the shortest fibre still shortens: it stays there
        return fibre
    step = P0 / alpha  # the SE stretch at P0
    hi = taut + step
    for _ in range(_MAX_DOUBLINGS):
        hi = min(hi, fibre)
        if excess(hi) <= 0.0:
            break
        if hi == fibre:
            raise ModelError(
                f"{owner}: at activation {A:g} with the MTU lengthening at {lengthening:.6g} L0/s the fibre shortens "
                f"faster than the MTU (lengthens slower) at any tendon stretch up to the whole fibre length; no "
                f"equilibrium exists (a lengthening faster than the fibre can follow, or a fibre that "
                f"cannot carry its passive element's pull)")
        step *= 2.0
        hi = taut + step
    else:  # pragma: no cover - the fibre bound ends the search first
        raise ModelError(f"{owner}: no equilibrium within {_MAX_DOUBLINGS} doublings of the tendon stretch")
    return float(brentq(excess, taut, hi, xtol=EQUILIBRIUM_XTOL_L0, rtol=4 * np.finfo(float).eps, maxiter=200))


def slot_stress(model: mujoco.MjModel, mu: Muscle, length_L0: float, s: float, activation: float,
                lengthening_L0_s: float) -> float:
    """What the force slot z of muscle ``mu`` (a nonlinear tendon) holds at MTU length ``length_L0`` (L0), CE
    shortening ``s`` (L0), activation and MTU lengthening rate (L0/s), mN/mm²: the tendon's stress at its
    stretch, or a rigid tendon's (:func:`hill_mj.engine.actuator.rigid_stress`, which reads the MTU, not s)."""
    if mu.tendon_curve == "rigid":
        law = velocity_law(model.actuator_dynprm[mu.actuator], model.actuator_gainprm[mu.actuator],
                           tendon_slots(model, mu.actuator))
        return rigid_stress(law, length_L0 - mu.length_ref_L0, lengthening_L0_s, activation)
    return mu.tendon_stress(length_L0 - mu.length_ref_L0 + s)


def equilibrate(model: mujoco.MjModel, data: mujoco.MjData, muscles: list[str] | str | None = None, *,
                activation: float | Mapping[str, float] | None = None, moving: bool = False) -> None:
    """Put Hill muscles (all, or those named in ``muscles``) in equilibrium in ``data``'s current pose.

    Each muscle's CE shortening s in ``data.act`` becomes :func:`equilibrium_shortening` at its MTU
    length, so that the SE force equals what the CE carries at that activation (and, with
    ``moving``, at the MTU's present velocity, the CE moving with the MTU; else for a static pose).

    ``activation``: None (default) takes each muscle's present activation (its act A; 1 for a muscle
    without activation dynamics; its clipped ctrl for one whose activation follows its excitation);
    a number in [0, 1], or a mapping from muscle names to numbers, sets it: it is written into act A
    for muscles with activation dynamics (their ctrl is yours and is left alone); a muscle without
    them must be given its own activation (1, or its ctrl), else a :class:`~hill_mj.engine.model.ModelError`.
    The heat is left as it was. Positions (and with ``moving`` velocities) are brought up to date
    first (``mj_fwdPosition``, ``mj_fwdVelocity``). Nothing is written unless every muscle has an
    equilibrium (else a ModelError naming it).

    With ``moving``, an explicit muscle's next act_dot of s is the MTU's shortening velocity; a
    backward-Euler one's is the CE velocity at the end of its step, which differs by the change of
    the law over that step (0 for a static pose).

    :func:`hill_mj.relax` is the same at activation 0.
    """
    table = selected_muscles(model, muscles, "equilibrate")
    if isinstance(activation, Mapping):
        unknown = [n for n in activation if n not in {mu.name for mu in table}]
        if unknown:
            raise ModelError(f"equilibrate: activation names {', '.join(repr(n) for n in unknown)}, not among the "
                             f"muscles equilibrated: {', '.join(repr(mu.name) for mu in table) or '(none)'}")
    mujoco.mj_fwdPosition(model, data)
    if moving:
        mujoco.mj_fwdVelocity(model, data)
    states = []
    for mu in table:
        given = activation.get(mu.name) if isinstance(activation, Mapping) else activation
        present = mu.activation_level(data)
        if given is None:
            A = present
        else:
            if isinstance(given, bool) or not isinstance(given, (int, float)) or not 0.0 <= given <= 1.0:
                raise ModelError(f"equilibrate: activation = {given!r} for Hill muscle {mu.name!r} is not allowed: "
                                 f"it must be in [0, 1]")
            A = float(given)
            if mu.activation_adr < 0 and A != present:
                what = (f"its activation is its ctrl, now {present:g}: set data.ctrl[{mu.actuator}] instead"
                        if mu.follows_excitation else "it has no activation dynamics and is fully active (A = 1)")
                raise ModelError(f"equilibrate: Hill muscle {mu.name!r} cannot be given activation {A:g}: {what}")
        lengthening = float(data.actuator_velocity[mu.actuator]) / mu.length_scale_m if moving else 0.0
        states.append((mu, A, equilibrium_shortening(model, mu, mu.length(data), A, lengthening)))
    for mu, A, s in states:
        data.act[mu.ce_adr] = s
        if mu.force_adr >= 0:  # the force slot of a nonlinear tendon: its stress at that state
            lengthening = float(data.actuator_velocity[mu.actuator]) / mu.length_scale_m if moving else 0.0
            data.act[mu.force_adr] = slot_stress(model, mu, mu.length(data), s, A, lengthening)
        if mu.activation_adr >= 0:
            data.act[mu.activation_adr] = A
