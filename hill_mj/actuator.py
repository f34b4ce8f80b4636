"""The Hill control callback: one stateless function serving every model, chained with the user's.

Each time MuJoCo calls ``mjcb_control`` (once per Euler step, four times per RK4 step, and from
``mj_forward``), :func:`control` reads, for every Hill muscle of the model, the MTU length L, the
CE shortening s = Lce_ref - Lce and the activation A (1 without activation dynamics) from
``d.actuator_length`` and ``d.act``, and writes

    ctrl[SE]        = ds/dt = v_ce,   v_ce = b (q P0 - P) / (a + P),   P = max(alpha (L - L_ref + s), 0)
    ctrl[name/heat] = dH/dt = A h + c v_ce      (Hill 1938: h = k, c = a; or the muscle's heat model)

where q = A f_L(Lce) is the CE's force capacity (f_L = 1 without a force–length relation).

MuJoCo then integrates s and H in ``d.act`` and applies the SE force -P itself (see
:mod:`hill_mj.model`). Nothing about the muscle is kept in Python: the parameters come from the
model and the state from ``d``, so the callback may be called any number of times per step.

What *is* cached, per ``MjData``, is how to reach its arrays and the model's parameters as plain
floats, because building them costs more than the whole update. The cache entry is dropped when
the ``MjData`` is garbage collected; call :func:`forget` after editing a model's Hill numerics.

The formulas are those of :func:`hill_mj.hill.ce_velocity` and :mod:`hill_mj.energetics`, written
out inline because a function call costs as much as the arithmetic; the tests check that they
agree, and that the compiled kernel (:mod:`hill_mj.fast`) gives the same numbers.

``mjcb_control`` is a single global slot. :func:`install` keeps whatever callback was there and
calls it first, on every call; :func:`uninstall` puts it back.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import weakref
from typing import Callable, Iterator

import mujoco
import numpy as np

from hill_mj.model import HEAT_LINEAR, HEAT_UMBERGER, HEAT_VELOCITY_DEPENDENT, muscles

__all__ = ["control", "install", "uninstall", "installed", "is_installed", "engine", "forget", "SCALAR_MAX_MUSCLES",
           "ENGINES", "DEFAULT_ENGINE"]

#: Models with at most this many Hill muscles use the scalar loop, more use numpy. The crossover
#: is measured by ``benchmarks/step_cost.py``.
SCALAR_MAX_MUSCLES = 32

# Cache: id(MjData) -> what the update needs, see _build. Models with exactly one plain Hill
# muscle (maximal activation, linear heat, no force-length relation: the rig, and the case
# whose per-step cost matters most) get their own flat entry.
_single: dict[int, tuple] = {}
_cache: dict[int, tuple] = {}


def _build(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """Cache for ``d``: views of its arrays and each muscle's constants, read from the SE and heat
    actuators' dynprm, where a compiled callback reads them too (see :mod:`hill_mj.model`)."""
    table = muscles(m)  # finds the muscles and checks their records agree
    key = id(d)
    # memoryviews index to plain Python floats, faster than numpy scalars.
    length, act, ctrl = memoryview(d.actuator_length), memoryview(d.act), memoryview(d.ctrl)
    plain, general = [], []
    for mu in table:
        _, P0, a, b, alpha, l_ref, lce_ref, has_act, shape, lopt = (float(x) for x in m.actuator_dynprm[mu.force_actuator])
        _, h, c, code, x1, x2, x3, ecc, vcap, _ = (float(x) for x in m.actuator_dynprm[mu.heat_actuator])
        plain.append((mu.force_actuator, mu.heat_actuator, mu.ce_adr, alpha, l_ref, P0, a, b, h, c))
        heat = None if code == HEAT_LINEAR else _nonlinear_heat(code, h, c, x1, x2, x3, lopt, b * P0 / a)
        general.append((mu.force_actuator, mu.heat_actuator, mu.ce_adr, mu.activation_adr if has_act else -1,
                        alpha, l_ref, P0, a, b, h, c, lce_ref, shape, lopt, ecc, vcap, heat))
    simple = all(g[3] < 0 and g[12] == 0.0 and g[14] == 0.0 and g[16] is None for g in general)
    if len(table) == 1 and simple:
        _single[key] = (length, act, ctrl, *plain[0])
    elif simple and len(table) > SCALAR_MAX_MUSCLES:
        i_force, i_heat, j_ce, *constants = (np.array(col) for col in zip(*plain))
        work = np.empty((2, len(plain)))  # scratch for P and v_ce
        _cache[key] = (d.actuator_length, d.act, d.ctrl,
                       (_index(i_force), _index(i_heat), _index(j_ce), *constants, work))
    else:
        _cache[key] = (length, act, ctrl, tuple(general))
    # Dropped when d dies, before its id can be reused by another MjData.
    weakref.finalize(d, forget_id, key)


def _index(ids: np.ndarray) -> slice | np.ndarray:
    """A basic slice (a view, no copy) when the indices are evenly spaced, else the index array."""
    if len(ids) > 1:
        step = ids[1] - ids[0]
        if step > 0 and np.all(np.diff(ids) == step):
            return slice(int(ids[0]), int(ids[-1]) + 1, int(step))
    return ids


def forget_id(key: int) -> None:
    _single.pop(key, None)
    _cache.pop(key, None)


def control(m: mujoco.MjModel, d: mujoco.MjData, _single: dict = _single, _id: Callable = id) -> None:
    """Write the Hill muscles' ctrl (CE velocity and heat rate) for the state in ``d``.

    This is the whole muscle update; :func:`install` makes MuJoCo call it. Call it yourself from
    your own ``mjcb_control`` if you prefer to manage the slot.
    """
    try:
        length, act, ctrl, i_force, i_heat, j_ce, alpha, l_ref, P0, a, b, h, c = _single[_id(d)]
    except KeyError:
        _control_many(m, d)
        return
    # The general loop of _control_many with A = 1, unrolled for one plain muscle: this
    # function is the per-step cost of every single-muscle model (benchmarks/step_cost.py).
    P = alpha * (length[i_heat] - l_ref + act[j_ce])
    if P < 0.0:
        P = 0.0
    v = b * (P0 - P) / (a + P)
    ctrl[i_force] = v
    ctrl[i_heat] = h + c * v


def _control_many(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """:func:`control` for every other model: several muscles, activation, force–length, or a
    nonlinear heat model (or not yet cached)."""
    key = id(d)
    if key not in _cache:
        if key not in _single:
            _build(m, d)
        if key in _single:
            control(m, d)
            return
    length, act, ctrl, rows = _cache[key]
    if not rows or type(rows[0]) is tuple:
        for i_force, i_heat, j_ce, j_act, alpha, l_ref, P0, a, b, h, c, lce_ref, shape, lopt, ecc, vcap, heat in rows:
            s = act[j_ce]
            A = act[j_act] if j_act >= 0 else 1.0
            q = A  # force capacity: activation times the force-length factor
            if shape > 0.0:
                x = (lce_ref - s) / lopt - 1.0
                q = A * math.exp(-x * x / shape)
            P = alpha * (length[i_heat] - l_ref + s)
            if P < 0.0:
                P = 0.0
            qP0 = q * P0
            if ecc > 0.0 and P > qP0:  # lengthening branch, towards the eccentric plateau ecc q P0
                den = ecc * qP0 - P
                v = b * (ecc - 1.0) * qP0 / (a + qP0) * (qP0 - P) / den if den > 0.0 else -vcap
                if v < -vcap:
                    v = -vcap
            else:
                v = b * (qP0 - P) / (a + P)
            ctrl[i_force] = v
            ctrl[i_heat] = A * h + c * v if heat is None else heat(v, A)
    else:  # the same arithmetic, vectorised, in preallocated scratch arrays
        i_force, i_heat, j_ce, alpha, l_ref, P0, a, b, h, c, (P, v) = rows
        np.subtract(length[i_heat], l_ref, out=P)
        P += act[j_ce]
        P *= alpha
        np.maximum(P, 0.0, out=P)
        np.subtract(P0, P, out=v)
        v *= b
        v /= np.add(a, P)
        ctrl[i_force] = v
        ctrl[i_heat] = h + c * v


def _nonlinear_heat(code: float, h: float, c: float, x1: float, x2: float, x3: float, lopt: float,
                    vmax: float) -> Callable[[float, float], float]:
    """dH/dt(v_ce, A) of a nonlinear heat model from its kernel constants, in the order of
    operations the compiled kernel uses (the tests compare both with hill_mj.energetics)."""
    if code == HEAT_VELOCITY_DEPENDENT:  # h, c0 and c1/Vmax

        def heat(v: float, A: float) -> float:
            return A * h + c * (1.0 + x1 * (v if v > 0.0 else 0.0)) * v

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
    raise ValueError(f"unknown heat model code {code!r} in a Hill heat actuator")


def forget(d: mujoco.MjData | None = None) -> None:
    """Drop the cached parameters of ``d`` (all data if None), e.g. after editing Hill numerics."""
    if d is None:
        _single.clear()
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


def _chain(previous, lib) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
    """A Python callback calling ``previous`` (Python or ctypes) first, then the update."""
    if lib is not None:
        update_c = lib.hill_mj_update

        def chained(m, d, _prev=previous):
            _prev(m, d)
            update_c(m._address, d._address)

        return chained
    if isinstance(previous, ctypes._CFuncPtr):  # a compiled callback takes raw pointers

        def chained(m, d, _prev=previous):
            _prev(m._address, d._address)
            control(m, d)

    else:

        def chained(m, d, _prev=previous):
            _prev(m, d)
            control(m, d)

    return chained


def install(engine: str | None = None) -> None:
    """Make MuJoCo call the Hill update from ``mjcb_control``, after any callback already there.

    ``engine`` (default :data:`DEFAULT_ENGINE`): "compiled" installs the C kernel itself as the
    callback (nearly free, and what ``mujoco.rollout`` threads need); a compiled callback that was
    there is called first from C. A Python callback that was there is called first from a small
    Python dispatcher, which then runs the update. "python" uses :func:`control` throughout.

    Installing again while installed is a no-op apart from counting, so that nested
    :func:`installed` blocks work; each :func:`install` needs one :func:`uninstall`.
    """
    current = mujoco.get_mjcb_control()
    if _installed and current is _installed[-1][0]:
        _installed.append(_installed[-1])
        return
    lib = _resolve(DEFAULT_ENGINE if engine is None else engine)
    if lib is None:
        ours = control if current is None else _chain(current, None)
    elif current is None or isinstance(current, ctypes._CFuncPtr):
        lib.hill_mj_set_previous(None if current is None else ctypes.cast(current, ctypes.c_void_p))
        ours = lib.hill_mj_control
    else:
        ours = _chain(current, lib)
    mujoco.set_mjcb_control(ours)
    _installed.append((ours, current, lib))


def uninstall() -> None:
    """Undo one :func:`install`; the last one restores the callback that was there before."""
    if not _installed:
        raise RuntimeError("hill_mj.uninstall(): the hill_mj callback is not installed")
    ours, previous, lib = _installed[-1]
    if mujoco.get_mjcb_control() is not ours:
        raise RuntimeError(
            "hill_mj.uninstall(): mjcb_control was replaced after hill_mj installed its callback; "
            "restore that callback first (hill_mj will not overwrite it)"
        )
    _installed.pop()
    if not _installed or _installed[-1][0] is not ours:
        mujoco.set_mjcb_control(previous)
        if lib is not None:
            lib.hill_mj_set_previous(None)


def is_installed() -> bool:
    """Whether MuJoCo's ``mjcb_control`` currently calls hill_mj's update."""
    return bool(_installed) and mujoco.get_mjcb_control() is _installed[-1][0]


def engine() -> str | None:
    """The update the installed callback runs ("compiled" or "python"), None if not installed."""
    if not is_installed():
        return None
    return "python" if _installed[-1][2] is None else "compiled"


@contextlib.contextmanager
def installed(engine: str | None = None) -> Iterator[None]:
    """``with hill_mj.installed(): ...`` installs the callback and always uninstalls it."""
    install(engine)
    try:
        yield
    finally:
        uninstall()
