"""The compiled Hill update (``hill_mj/engine/_kernel.c``), loaded with ctypes, checked before it is trusted.

The extension is built by the package's own install against the MuJoCo headers of the build
environment. It reads MuJoCo structs directly, so it is only used when it was compiled against
the very MuJoCo version running now, and after it has given the same numbers as the
pure-Python reference (:func:`hill_mj.engine.actuator.act_dyn`) on a test model. Otherwise
:func:`kernel` returns None and hill_mj uses the Python callback.
"""

from __future__ import annotations

import ctypes
import functools
import warnings

import mujoco
import numpy as np

__all__ = ["kernel", "available", "update", "why_unavailable"]

_why: list[str] = []


@functools.lru_cache(maxsize=None)
def kernel() -> ctypes.CDLL | None:
    """The loaded, verified kernel library, or None (see :func:`why_unavailable`)."""
    try:
        from hill_mj.engine import _kernel
    except ImportError as exc:
        _why.append(f"the compiled kernel was not built ({exc})")
        return None
    lib = ctypes.CDLL(_kernel.__file__)
    lib.hill_mj_mujoco_version.restype = ctypes.c_int
    built, running = lib.hill_mj_mujoco_version(), mujoco.mj_version()
    if built != running:
        _why.append(f"the compiled kernel was built for MuJoCo {built}, but MuJoCo {running} is running; "
                    f"reinstall hill_mj to rebuild it")
        return None
    lib.hill_mj_update.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.hill_mj_update.restype = None
    lib.hill_mj_act_dyn_one.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
    lib.hill_mj_act_dyn_one.restype = ctypes.c_int
    lib.hill_mj_set_previous.argtypes = [ctypes.c_void_p]
    lib.hill_mj_set_previous.restype = None
    if not _agrees_with_python(lib):
        _why.append("the compiled kernel disagreed with the Python reference on a test model")
        warnings.warn("hill_mj: " + _why[-1] + "; using the Python callback", RuntimeWarning, stacklevel=2)
        return None
    return lib


def available() -> bool:
    """Whether the compiled kernel can be used."""
    return kernel() is not None


def why_unavailable() -> str:
    """Why :func:`available` is False ('' if it is True)."""
    return "" if kernel() is not None else (_why[-1] if _why else "unknown")


def update(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """Write every Hill muscle's act_dot with the compiled kernel (the twin of
    :func:`hill_mj.engine.actuator.update`, for tests)."""
    lib = kernel()
    if lib is None:
        raise RuntimeError(f"the compiled kernel is not available: {why_unavailable()}")
    lib.hill_mj_update(m._address, d._address)


def _agrees_with_python(lib: ctypes.CDLL) -> bool:
    """Both kernels on a model with every kind of muscle, in a few states: the same act_dot, bit for bit."""
    from hill_mj.physics import energetics
    from hill_mj.engine.actuator import update
    from hill_mj.physics.curves import MuJoCoCurves
    from hill_mj.engine.model import FORCE_LENGTH_SHAPE, add_muscle
    from hill_mj.physics.params import ACTIVATION_PRESETS, Activation, HillParams

    spec = mujoco.MjSpec()
    kinds = [
        {},
        {"activation": ACTIVATION_PRESETS["edl"], "force_length_shape": FORCE_LENGTH_SHAPE},
        {"heat_model": energetics.ShorteningHeat(20.0, 0.5), "activation": ACTIVATION_PRESETS["soleus"]},
        {"heat_model": energetics.Umberger2003(0.4), "eccentric_force_ratio": 1.8, "activation": ACTIVATION_PRESETS["edl"],
         "force_length_shape": FORCE_LENGTH_SHAPE, "optimal_length_L0": 0.6},
        {"activation": ACTIVATION_PRESETS["edl"], "eccentric_force_ratio": 1.5},
        {"activation": ACTIVATION_PRESETS["edl"], "eccentric_force_ratio": 1.8, "force_length_shape": FORCE_LENGTH_SHAPE,
         "mujoco_curves": MuJoCoCurves(), "implicit": True},
        {"activation": ACTIVATION_PRESETS["soleus"], "curves": "mujoco", "mujoco_curves": MuJoCoCurves(fvmax=1.4),
         "implicit": True, "heat_model": energetics.Umberger2003(0.5)},
        {"activation": ACTIVATION_PRESETS["edl"], "curves": "mujoco", "implicit": True, "activation_update": "exact"},
        {"activation": Activation(0.01, 0.04, 0.3), "curves": "mujoco", "implicit": True},
        {"activation": "excitation", "force_length_shape": FORCE_LENGTH_SHAPE},  # A = u, no dynamics
        {"activation": "excitation", "curves": "mujoco", "implicit": True},
        {"activation": ACTIVATION_PRESETS["edl"], "curves": "degroote2016", "implicit": True, "activation_update": "exact",
         "heat_model": energetics.Umberger2003(0.5)},
        {"activation": ACTIVATION_PRESETS["edl"], "curves": "thelen2003", "implicit": True, "activation_update": "exact",
         "heat_model": energetics.Umberger2003(0.5)},
        {"activation": ACTIVATION_PRESETS["soleus"], "curves": "mujoco", "implicit": True,
         "heat_model": energetics.Bhargava2004(0.5, use_force_dependent_shortening_prop_constant=True)},
        {"activation": ACTIVATION_PRESETS["edl"], "curves": "thelen2003", "implicit": True,  # its angle in gainprm[2]
         "pennation_angle_rad": 0.4},
    ]
    for i, options in enumerate(kinds):
        body = spec.worldbody.add_body(pos=[1, i, 0])
        body.add_joint(name=f"j{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], ref=1.0)
        body.add_geom(size=[0.02, 0, 0], mass=1.0)
        spec.add_tendon(name=f"t{i}").wrap_joint(f"j{i}", 1.0)
        add_muscle(spec, HillParams.edl(), name=f"m{i}", tendon=f"t{i}", **options)
    spec.option.timestep = 0.002
    m = spec.compile()
    rng = np.random.default_rng(0)
    for _ in range(5):
        d_py, d_c = mujoco.MjData(m), mujoco.MjData(m)
        qpos, act, ctrl = 1.0 + rng.uniform(-0.2, 0.1, m.nq), rng.uniform(0.0, 0.1, m.na), rng.uniform(-0.1, 1.1, m.nu)
        for dd in (d_py, d_c):
            dd.qpos[:], dd.act[:], dd.ctrl[:] = qpos, act, ctrl
            mujoco.mj_forward(m, dd)
        update(m, d_py)
        lib.hill_mj_update(m._address, d_c._address)
        if not np.array_equal(d_py.act_dot, d_c.act_dot):
            return False
    return True
