"""The Hill callback: one stateless function serving every Hill muscle of every model.

A Hill muscle is one MuJoCo actuator with dyntype "user" (:mod:`hill_mj.model`), so MuJoCo asks
``mjcb_act_dyn(m, d, i)`` for its ``act_dot`` each time it evaluates the dynamics (once per Euler
step, four times per RK4 step, and from ``mj_forward``). :func:`act_dyn` reads the muscle's MTU
length L (``d.actuator_length``, metres, times 1/X), its state ``act = [(A,) H, s]`` and its
excitation u (``d.ctrl``), and writes

    dA/dt = (u - A) / tau(u, A)                  MuJoCo's muscle activation dynamics (if any)
    dH/dt = max(A (h + c v_ce), 0)               (Hill 1938: h = k, c = a; or the muscle's heat model)
    ds/dt = v_ce = b (q P0 - P) / (a + P),       P = max(alpha (L - L_ref + s), 0)

where q = A f_L(Lce) is the CE's force capacity (f_L = 1 without a force–length relation).
MuJoCo then integrates ``act`` and applies the SE force -P itself. Nothing about the muscle is
kept in Python: the parameters come from the model and the state from ``d``, so the callback may
be called any number of times per step, from any of MuJoCo's entry points.

What *is* cached, per ``MjData``, is how to reach its arrays and each Hill actuator's constants as
plain floats, because building them costs more than the update. The cache entry is dropped when
the ``MjData`` is garbage collected; call :func:`forget` after editing a model's Hill parameters.

The formulas are those of :func:`hill_mj.hill.ce_velocity` and :mod:`hill_mj.energetics`, written
out inline because a function call costs as much as the arithmetic; the tests check that they
agree, and that the compiled kernel (:mod:`hill_mj.fast`, the default engine) gives the same bits.

``mjcb_act_dyn`` is a single global slot. :func:`install` keeps whatever callback was there and
hands it every user-dyntype actuator that is not a Hill muscle; :func:`uninstall` puts it back.
hill_mj leaves ``mjcb_control`` to you.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import weakref
from typing import Callable, Iterator

import mujoco

from hill_mj import plugin
from hill_mj.model import HEAT_LINEAR, HEAT_UMBERGER, HEAT_VELOCITY_DEPENDENT, muscles

__all__ = ["act_dyn", "update", "install", "uninstall", "installed", "is_installed", "engine", "forget",
           "ENGINES", "DEFAULT_ENGINE"]

# Cache: id(MjData) -> one row per actuator: None, or a Hill muscle's views and constants (see _build).
_cache: dict[int, tuple] = {}


def _build(m: mujoco.MjModel, d: mujoco.MjData) -> list:
    """Cache for ``d``: one row per actuator, None or a Hill muscle's views of ``d``'s arrays and
    its constants, read from its parameter slots, where the compiled kernel reads them too (see
    :mod:`hill_mj.model`). A row is (what the rig's plain muscle needs, the rest)."""
    table = muscles(m)  # finds the muscles and checks that their records agree
    # memoryviews index to plain Python floats, faster than numpy scalars.
    length, act, ctrl, dot, velocity = (memoryview(x) for x in (d.actuator_length, d.act, d.ctrl, d.act_dot,
                                                                d.actuator_velocity))
    rows: list = [None] * m.nu
    for mu in table:
        i = mu.actuator
        _, P0, a, b, alpha, l_ref, lce_ref, inv_x, shape, lopt = (float(x) for x in m.actuator_dynprm[i])
        _, ecc, vcap, tau_act, tau_deact, tau_y = (float(x) for x in m.actuator_gainprm[i, :6])
        h, c, code, x1, x2, x3 = (float(x) for x in m.actuator_biasprm[i, 3:9])
        heat = None if code == HEAT_LINEAR else _nonlinear_heat(code, h, c, x1, x2, x3, lopt, b * P0 / a)
        plain = mu.activation is None and shape == 0.0 and ecc == 0.0 and heat is None
        rows[i] = ((plain, length, act, dot, mu.ce_adr, mu.heat_adr, alpha, l_ref, inv_x, P0, a, b, h, c),
                   (ctrl, velocity, mu.activation_adr, lce_ref, shape, lopt, ecc, vcap, tau_act, tau_deact, tau_y, heat))
    _cache[id(d)] = rows
    # Dropped when d dies, before its id can be reused by another MjData.
    weakref.finalize(d, forget_id, id(d))
    return rows


def forget_id(key: int) -> None:
    _cache.pop(key, None)


def act_dyn(m: mujoco.MjModel, d: mujoco.MjData, i: int, _cache: dict = _cache, _id: Callable = id) -> float:
    """``mjcb_act_dyn`` for Hill muscles: write actuator ``i``'s act_dot if it is a Hill muscle.

    :func:`install` makes MuJoCo call it; call it yourself from your own ``mjcb_act_dyn`` if you
    prefer to manage the slot. Returns 1.0 for a Hill muscle (MuJoCo ignores the value for its
    actdim > 1) and 0.0 for any other actuator (what MuJoCo takes as act_dot of a one-dimensional
    user actuator, as if there were no callback), so the value also says whether it was one.
    """
    try:
        row = _cache[_id(d)][i]
    except KeyError:
        row = _build(m, d)[i]
    if row is None:
        return 0.0
    plain, length, act, dot, j_ce, j_heat, alpha, l_ref, inv_x, P0, a, b, h, c = row[0]
    s = act[j_ce]
    P = alpha * (length[i] * inv_x - l_ref + s)
    if P < 0.0:
        P = 0.0
    if plain:  # maximal activation, Hill's heat, no force-length or lengthening branch: the rig
        v = b * (P0 - P) / (a + P)
        dot[j_ce] = v
        rate = h + c * v
        dot[j_heat] = rate if rate > 0.0 else 0.0  # no heat is absorbed
        return 1.0
    ctrl, velocity, j_act, lce_ref, shape, lopt, ecc, vcap, tau_act, tau_deact, tau_y, heat = row[1]
    A = 1.0
    if j_act >= 0:  # MuJoCo's muscle activation dynamics (mju_muscleDynamics, no smoothing)
        u = ctrl[i]
        u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
        a_raw = act[j_act]
        A = 0.0 if a_raw < 0.0 else (1.0 if a_raw > 1.0 else a_raw)
        du = u - a_raw
        tau = tau_act * (0.5 + 1.5 * A) if du > 0.0 else tau_deact / (0.5 + 1.5 * A)
        dot[j_act] = du / (tau if tau > 1e-15 else 1e-15)
    q = A  # force capacity: activation times the force-length factor
    if shape > 0.0:
        x = (lce_ref - s) / lopt - 1.0
        q = A * math.exp(-x * x / shape)
    qP0 = q * P0
    if ecc > 0.0 and P > qP0:  # lengthening branch, towards the eccentric plateau ecc q P0
        lengthening = velocity[i] * inv_x
        floor = -(lengthening if lengthening > 0.0 else 0.0) - (P - qP0) / (alpha * tau_y)
        den = ecc * qP0 - P
        v = b * (ecc - 1.0) * qP0 / (a + qP0) * (qP0 - P) / den if den > 0.0 else floor
        if v < floor:  # the CE follows a lengthening MTU while its SE relaxes onto q P0
            v = floor
        if v < -vcap:
            v = -vcap
    else:
        v = b * (qP0 - P) / (a + P)
    dot[j_ce] = v
    rate = A * (h + c * v) if heat is None else heat(v, A)
    dot[j_heat] = rate if rate > 0.0 else 0.0  # no heat is absorbed
    return 1.0


def update(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """Write the act_dot of every Hill muscle of ``m`` for the state in ``d`` (as MuJoCo's calls
    to :func:`act_dyn` would, without running the rest of the dynamics)."""
    for mu in muscles(m):
        act_dyn(m, d, mu.actuator)


def _nonlinear_heat(code: float, h: float, c: float, x1: float, x2: float, x3: float, lopt: float,
                    vmax: float) -> Callable[[float, float], float]:
    """dH/dt(v_ce, A) of a nonlinear heat model from its kernel constants, in the order of
    operations the compiled kernel uses (the tests compare both with hill_mj.energetics)."""
    if code == HEAT_VELOCITY_DEPENDENT:  # h, c0 and c1/Vmax

        def heat(v: float, A: float) -> float:
            return A * (h + c * (1.0 + x1 * (v if v > 0.0 else 0.0)) * v)

        return heat
    if code == HEAT_UMBERGER:  # r, S, density/1000; Vmax per CE length
        r, S, to_model = x1, x2, x3
        vmax_opt = vmax / lopt
        alpha_st, alpha_ft = 100.0 / (vmax_opt / 2.5), 153.0 / vmax_opt
        maintenance = S * (128.0 * (1.0 - r) + 25.0)

        def heat(v: float, A: float) -> float:
            vn = v / lopt
            if vn >= 0.0:
                slow = alpha_st * vn
                rate = A**0.6 * maintenance + S * A * A * ((slow if slow < 100.0 else 100.0) * r + alpha_ft * vn * (1.0 - r))
            else:
                rate = A**0.6 * maintenance + S * A * 4.0 * alpha_st * -vn
            return (rate if rate > 1.0 else 1.0) * to_model

        return heat
    raise ValueError(f"unknown heat model code {code!r} in a Hill actuator")


def forget(d: mujoco.MjData | None = None) -> None:
    """Drop the cached parameters of ``d`` (all data if None), e.g. after editing Hill parameters."""
    if d is None:
        _cache.clear()
    else:
        forget_id(id(d))


# --- the global slot -------------------------------------------------------------------------

#: Which update :func:`install` uses by default: "auto" (compiled if available, see
#: :mod:`hill_mj.fast`), "compiled" or "python". The environment variable HILL_MJ_ENGINE sets it.
ENGINES = ("auto", "compiled", "python")
DEFAULT_ENGINE = os.environ.get("HILL_MJ_ENGINE", "auto")

_installed: list = []  # stack of (our function, the callback it replaced, engine used)


def _resolve(engine: str):
    """The compiled kernel library for ``engine``, or None for the Python update."""
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: choose one of {', '.join(ENGINES)}")
    if engine == "python":
        return None
    from hill_mj import fast

    lib = fast.kernel()
    if lib is None and engine == "compiled":
        raise RuntimeError(f"hill_mj: the compiled kernel is not available: {fast.why_unavailable()}")
    return lib


def _chain(previous, lib) -> Callable[[mujoco.MjModel, mujoco.MjData, int], float]:
    """A Python ``mjcb_act_dyn``: the Hill update (compiled with ``lib``, else Python) for Hill
    muscles, ``previous`` (Python or ctypes) for every other user-dyntype actuator."""
    if lib is not None:
        one = lib.hill_mj_act_dyn_one

        def hill(m, d, i):
            return one(m._address, d._address, i)

    else:
        hill = act_dyn
    if isinstance(previous, ctypes._CFuncPtr):  # a compiled callback takes raw pointers

        def chained(m, d, i, _prev=previous):
            return 0.0 if hill(m, d, i) else _prev(m._address, d._address, i)

    else:

        def chained(m, d, i, _prev=previous):
            return 0.0 if hill(m, d, i) else _prev(m, d, i)

    return chained


def install(engine: str | None = None, *, on_fault: str = "warn") -> None:
    """Make MuJoCo call the Hill update from ``mjcb_act_dyn``, keeping any callback already there.

    ``engine`` (default :data:`DEFAULT_ENGINE`): "compiled" installs the C kernel itself as the
    callback (nearly free, and what ``mujoco.rollout`` threads need); a compiled callback that was
    there is called from C for the actuators that are not Hill muscles. A Python callback that was
    there is called from a small Python dispatcher instead. "python" uses :func:`act_dyn`.

    Installing again while installed is a no-op apart from counting, so that nested
    :func:`installed` blocks work; each :func:`install` needs one :func:`uninstall`.

    ``on_fault``: what a step does when a Hill muscle's health check fails, "warn", "raise" or
    "ignore" (:func:`hill_mj.plugin.set_on_fault`).
    """
    plugin.set_on_fault(on_fault)
    current = mujoco.get_mjcb_act_dyn()
    if _installed and current is _installed[-1][0]:
        _installed.append(_installed[-1])
        return
    lib = _resolve(DEFAULT_ENGINE if engine is None else engine)
    if lib is None:
        ours = act_dyn if current is None else _chain(current, None)
    elif current is None or isinstance(current, ctypes._CFuncPtr):
        lib.hill_mj_set_previous(None if current is None else ctypes.cast(current, ctypes.c_void_p))
        ours = lib.hill_mj_act_dyn
    else:
        ours = _chain(current, lib)
    mujoco.set_mjcb_act_dyn(ours)
    plugin.set_update_installed(plugin.act_dyn_address())
    _installed.append((ours, current, lib))


def uninstall() -> None:
    """Undo one :func:`install`; the last one restores the callback that was there before."""
    if not _installed:
        raise RuntimeError("hill_mj.uninstall(): the hill_mj callback is not installed")
    ours, previous, lib = _installed[-1]
    if mujoco.get_mjcb_act_dyn() is not ours:
        raise RuntimeError(
            "hill_mj.uninstall(): mjcb_act_dyn was replaced after hill_mj installed its callback; "
            "restore that callback first (hill_mj will not overwrite it)"
        )
    _installed.pop()
    if not _installed or _installed[-1][0] is not ours:
        mujoco.set_mjcb_act_dyn(previous)
        plugin.set_update_installed(plugin.act_dyn_address() if _installed else None)
        if lib is not None:
            lib.hill_mj_set_previous(None)


def is_installed() -> bool:
    """Whether MuJoCo's ``mjcb_act_dyn`` currently runs hill_mj's update."""
    return bool(_installed) and mujoco.get_mjcb_act_dyn() is _installed[-1][0]


def engine() -> str | None:
    """The update the installed callback runs ("compiled" or "python"), None if not installed."""
    if not is_installed():
        return None
    return "python" if _installed[-1][2] is None else "compiled"


@contextlib.contextmanager
def installed(engine: str | None = None, *, on_fault: str = "warn") -> Iterator[None]:
    """``with hill_mj.installed(): ...`` installs the callback and always uninstalls it."""
    install(engine, on_fault=on_fault)
    try:
        yield
    finally:
        uninstall()
