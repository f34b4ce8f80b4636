"""Every muscle of an OpenSim model against OpenSim itself, on a MuJoCo bench of one slider per muscle.

The muscle-level comparison needs no MuJoCo model of the body: :func:`bench_spec` builds one slide
joint and one fixed tendon (length = the joint's qpos, m) per OpenSim muscle, named as the muscle, so
that :func:`hill_mj.from_osim` puts every muscle of the ``.osim`` file on it. OpenSim (``pip install
opensim``, 4.x; imported only here) gives each muscle's MTU length at a pose (``Muscle.getLength``),
and each slider is driven to it.

* :func:`check_model`: equilibrium tendon forces at several poses (the model's default pose, then
  coordinates drawn uniformly inside their ranges, locked coordinates kept at their defaults, a
  constrained model assembled) and activations (1, 0.5, 0.2 and 0, rest): OpenSim's
  ``Model.equilibrateMuscles`` and ``Muscle.getTendonForce`` against :func:`hill_mj.equilibrate` and the
  force MuJoCo applies, |ΔF|/F0 per muscle. It also compares every parameter :func:`hill_mj.read_osim`
  read with the value OpenSim's own getter gives for the loaded model (``Thelen2003Muscle.get_Af``, ...),
  so a property misread from an old file shows by name.
* :func:`forward_check`: OpenSim's forward simulation (every free coordinate prescribed, every muscle
  at a constant excitation from ``equilibrateMuscles``; the Manager's RungeKuttaMerson at a stated
  accuracy) against hill_mj on the bench at MuJoCo steps of 1 and 0.1 ms, the sliders following the MTU
  lengths OpenSim's kinematics give at each step: isometric (the default pose) or moving (each free
  coordinate on q(t) = lo + (hi - lo)(1/2 - cos(2 pi t / T)/4), between a quarter and three quarters of
  its range, at rest at t = 0).

A comparison that failed on either side (OpenSim's equilibrium threw, hill_mj found no equilibrium,
OpenSim did not take the activation) is counted and named, never reported as a number.
"""

from __future__ import annotations

import dataclasses
import math
import os

import mujoco
import numpy as np

from hill_mj.engine.actuator import installed
from hill_mj.engine.equilibrium import equilibrate
from hill_mj.engine.model import ModelError, muscles as hill_muscles
from hill_mj.limbs.osim import OSIM_CLASSES, OsimMuscle, from_osim, read_osim

__all__ = ["ACTIVATIONS", "TARGET_F0", "MuscleCheck", "ModelCheck", "ForwardCheck", "bench_spec", "check_model",
           "forward_check", "format_check", "format_forward", "import_opensim"]

#: The activations of the equilibrium comparison: full, half, a fifth and rest.
ACTIVATIONS = (1.0, 0.5, 0.2, 0.0)
#: The issue's target for every mapped muscle, F0.
TARGET_F0 = 0.02
#: OpenSim's integrator accuracy in the forward comparison (RungeKuttaMerson, the Manager's default method).
FORWARD_ACCURACY = 1e-8
#: The forward comparison's record interval, s.
RECORD_S = 0.002


def import_opensim():
    """OpenSim's Python module, quiet (no opensim.log; errors only: a slack muscle's "minimum fiber length"
    warnings would swamp the tables, which count those states themselves); a ModelError saying how to get it."""
    try:
        import opensim
    except ImportError:
        raise ModelError("checking a model against OpenSim needs OpenSim's Python package: pip install opensim "
                         "(or pip install -e \".[opensim]\")") from None
    opensim.Logger.removeFileSink()
    opensim.Logger.setLevelString("error")
    return opensim


def bench_spec(muscles: list[OsimMuscle], *, timestep_s: float = 1e-3) -> mujoco.MjSpec:
    """One slider per muscle: body ``b_<name>``, slide joint ``q_<name>`` (armature 1e9 kg, no gravity) and a
    fixed tendon ``<name>`` of coefficient 1, so the tendon length is the joint's qpos, m. qpos0 (the
    joint's ref, where :func:`hill_mj.from_osim` sizes the muscle) is the muscle's nominal length, slack
    length + L_opt cos(pennation)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep_s
    spec.option.gravity = [0.0, 0.0, 0.0]
    for i, m in enumerate(muscles):
        body = spec.worldbody.add_body(name=f"b_{m.name}", pos=[0.0, 0.1 * i, 0.0])
        body.add_joint(name=f"q_{m.name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0], armature=1e9,
                       ref=m.tendon_slack_length_m + m.optimal_length_m * math.cos(m.pennation_rad))
        body.add_geom(size=[0.01, 0.0, 0.0], mass=0.001)
        tendon = spec.add_tendon(name=m.name)
        tendon.wrap_joint(f"q_{m.name}", 1.0)
    return spec


@dataclasses.dataclass(frozen=True)
class MuscleCheck:
    """One muscle's comparison: its OpenSim class, the hill_mj family it got (None: not mapped, ``why``),
    the largest |hill_mj - OpenSim| tendon force over the poses and activations, F0, where (pose index,
    activation), the OpenSim and hill_mj forces there, N, how many comparisons failed (and the first
    reason), the parameters read differently from OpenSim's getters (name: (read, OpenSim's)), and
    what hill_mj does not model of it (from_osim's notes). ``slack``: how many of the comparisons (in the
    largest gap too) had the MTU no longer than the tendon slack length, where hill_mj's equilibrium is
    the slack state (:mod:`hill_mj.engine.equilibrium`: force 0, the fibre at its shortest); ``slack_force_N``:
    OpenSim's largest tendon force there, ``slack_gap_F0`` the largest gap there (NaN: none)."""

    name: str
    osim_class: str
    family: str | None
    why: str | None = None
    max_gap_F0: float = math.nan
    worst: tuple = ()
    forces_N: tuple = ()
    failed: int = 0
    failure: str | None = None
    misread: dict = dataclasses.field(default_factory=dict)
    notes: tuple = ()
    slack: int = 0
    slack_force_N: float = 0.0
    fibre_Lopt: float = math.nan  # OpenSim's fibre length at the largest gap, L_opt
    slack_gap_F0: float = math.nan


@dataclasses.dataclass(frozen=True)
class ModelCheck:
    """The comparison of one .osim file: its muscles (every muscle of its model, mapped or not), the
    poses (coordinate name -> value, rad or m) and activations compared."""

    path: str
    muscles: list
    poses: list
    activations: tuple

    @property
    def mapped(self) -> list:
        return [m for m in self.muscles if m.family is not None]

    @property
    def gaps(self) -> np.ndarray:
        """Each mapped muscle's largest gap, F0 (NaN where every comparison failed)."""
        return np.array([m.max_gap_F0 for m in self.mapped], dtype=float)

    @property
    def worst(self) -> MuscleCheck | None:
        done = [m for m in self.mapped if math.isfinite(m.max_gap_F0)]
        return max(done, key=lambda m: m.max_gap_F0) if done else None


def _muscle_list(osim, model):
    """The model's muscles, (name, class, the muscle as its concrete class), wherever they sit (its
    ForceSet, its components: OpenSim's getMuscles lists only the former)."""
    out = []
    for component in model.getComponentsList():
        m = osim.Muscle.safeDownCast(component)
        if m is None:
            continue
        cls = m.getConcreteClassName()
        concrete = getattr(osim, cls).safeDownCast(m) if hasattr(osim, cls) else m
        out.append((m.getName(), cls, concrete))
    return out


def _opensim_value(muscle, prop: str):
    if "/" in prop:
        curve, leaf = prop.split("/")
        return getattr(getattr(muscle, f"get_{curve}")(), f"get_{leaf}")()
    return getattr(muscle, f"get_{prop}")()


def _misread(read: OsimMuscle, muscle) -> dict:
    """The properties ``read_osim`` read differently from OpenSim's getters (relative 1e-12)."""
    out = {}
    for prop, value in read.properties.items():
        if value is None:  # an optional curve property the file leaves empty: OpenSim fits it, nothing was read
            continue
        try:
            theirs = _opensim_value(muscle, prop)
        except AttributeError:
            continue
        if isinstance(value, bool) or isinstance(theirs, bool):
            if bool(value) != bool(theirs):
                out[prop] = (value, theirs)
        elif not math.isclose(value, theirs, rel_tol=1e-12, abs_tol=1e-15):
            out[prop] = (value, theirs)
    return out


def _poses(osim, model, state, n_random: int, seed: int) -> list[dict]:
    """The default pose, then ``n_random`` poses with every unlocked coordinate uniform in its range."""
    rng = np.random.default_rng(seed)
    coords = model.getCoordinateSet()
    default = {coords.get(i).getName(): coords.get(i).getValue(state) for i in range(coords.getSize())}
    poses = [default]
    for _ in range(n_random):
        pose = dict(default)
        for i in range(coords.getSize()):
            c = coords.get(i)
            if not c.getLocked(state) and not c.isDependent(state):
                pose[c.getName()] = float(rng.uniform(c.getRangeMin(), c.getRangeMax()))
        poses.append(pose)
    return poses


def _set_pose(model, state, pose: dict) -> None:
    coords = model.getCoordinateSet()
    for i in range(coords.getSize()):
        c = coords.get(i)
        c.setValue(state, pose[c.getName()], False)
        c.setSpeedValue(state, 0.0)
    if model.getConstraintSet().getSize() > 0:
        model.assemble(state)
    model.realizePosition(state)


def _opensim_equilibria(osim, model, state, muscles, activation: float):
    """Every muscle's equilibrium tendon force, N, at ``activation`` (NaN and why where it failed), and its
    normalised fibre length there (l_M / L_opt). Where the model's equilibrateMuscles throws (it stops at
    the first muscle whose equilibrium OpenSim cannot find), each muscle is equilibrated on its own
    (``computeInitialFiberEquilibrium``), so that one muscle's failure is that muscle's alone."""
    for _, _, m in muscles:
        m.setActivation(state, activation)
    failed = {}
    try:
        model.equilibrateMuscles(state)
    except Exception:  # OpenSim raises its own exception types through SWIG
        model.realizeVelocity(state)
        for name, _, m in muscles:
            try:
                m.computeInitialFiberEquilibrium(state)
            except Exception as exc:
                text = " ".join(str(exc).split())
                where = text.find("Solution error")
                failed[name] = ("OpenSim's computeInitialFiberEquilibrium failed: "
                                + (text[where:where + 110] if where >= 0 else text[:110]))
    model.realizeDynamics(state)
    forces, why, fibres = [], [], []
    for name, _, m in muscles:
        if name in failed:
            forces.append(math.nan)
            why.append(failed[name])
            fibres.append(math.nan)
            continue
        a = m.getActivation(state)
        if not math.isclose(a, activation, abs_tol=1e-9) and not (
                activation < 0.02 and hasattr(m, "get_minimum_activation") and a <= m.get_minimum_activation() + 1e-9):
            forces.append(math.nan)
            why.append(f"OpenSim's activation is {a:.6g}, not {activation:g}")
        else:
            forces.append(float(m.getTendonForce(state)))
            why.append(None)
        fibres.append(float(m.getNormalizedFiberLength(state)))
    return forces, why, fibres


def check_model(osim_path, *, n_poses: int = 5, seed: int = 0, activations=ACTIVATIONS,
                linear_tendon: bool = False) -> ModelCheck:
    """Compare every muscle of ``osim_path`` with OpenSim (module docstring): the default pose and
    ``n_poses`` random ones (numpy's default_rng(``seed``)) at each of ``activations``."""
    if isinstance(n_poses, bool) or not isinstance(n_poses, int) or n_poses < 0:
        raise ModelError(f"check_model: n_poses = {n_poses!r} is not allowed: it must be a whole number, 0 or more")
    activations = tuple(activations)
    bad = [a for a in activations if isinstance(a, bool) or not isinstance(a, (int, float)) or not 0.0 <= a <= 1.0]
    if bad or not activations:
        raise ModelError(f"check_model: activations = {activations!r} is not allowed: each must be in [0, 1], "
                         f"at least one")
    osim = import_opensim()
    read, others = read_osim(osim_path)
    try:
        model = osim.Model(os.fspath(osim_path))
        state = model.initSystem()
    except Exception as exc:
        raise ModelError(f"{os.fspath(osim_path)!r}: OpenSim cannot load the model: {str(exc).strip()[:200]}") from None
    muscles = _muscle_list(osim, model)
    by_name = {m.name: m for m in read}
    unread = [n for n, cls, _ in muscles if cls in OSIM_CLASSES and n not in by_name]
    spec = bench_spec([m for m in read if m.name in {n for n, _, _ in muscles}])
    result = from_osim(osim_path, spec, skip_unmatched=True, linear_tendon=linear_tendon)
    mj = spec.compile()
    d = mujoco.MjData(mj)
    table = {mu.name: mu for mu in hill_muscles(mj)}
    mapped = {mm.name: mm for mm in result.mapped}
    qadr = {name: int(mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, f"q_{name}")])
            for name in mapped}
    poses = _poses(osim, model, state, n_poses, seed)
    gaps = {name: [] for name in mapped}  # (|gap|, pose, activation, F_osim, F_hill)
    failures = {name: [] for name in mapped}
    slack = {name: [] for name in mapped}
    for p, pose in enumerate(poses):
        _set_pose(model, state, pose)
        lengths = {n: float(m.getLength(state)) for n, _, m in muscles}
        for name in mapped:
            d.qpos[qadr[name]] = lengths[name]
        for a in activations:
            f_os, why, fibres = _opensim_equilibria(osim, model, state, muscles, a)
            f_os = dict(zip([n for n, _, _ in muscles], f_os))
            why = dict(zip([n for n, _, _ in muscles], why))
            fibres = dict(zip([n for n, _, _ in muscles], fibres))
            for name in mapped:
                d.ctrl[table[name].actuator] = a
                try:
                    equilibrate(mj, d, [name], activation=a)
                except ModelError as exc:
                    why[name] = why[name] or f"hill_mj: {exc}"
            with installed():
                mujoco.mj_forward(mj, d)
            for name in mapped:
                if why[name] is not None:
                    failures[name].append(f"pose {p}, activation {a:g}: {why[name]}")
                    continue
                f_mj = table[name].force_N(d)
                gap = abs(f_mj - f_os[name]) / table[name].max_force_N
                gaps[name].append((gap, p, a, f_os[name], f_mj, fibres[name]))
                if lengths[name] <= by_name[name].tendon_slack_length_m:
                    slack[name].append((gap, f_os[name]))
    out = []
    for name, cls, m in muscles:
        if name in mapped:
            rows = gaps[name]
            best = max(rows, key=lambda r: r[0]) if rows else None
            out.append(MuscleCheck(name, cls, mapped[name].curves, None,
                                   best[0] if best else math.nan, (best[1], best[2]) if best else (),
                                   (best[3], best[4]) if best else (), len(failures[name]),
                                   failures[name][0] if failures[name] else None,
                                   _misread(by_name[name], m), mapped[name].notes, len(slack[name]),
                                   max((r[1] for r in slack[name]), default=0.0),
                                   best[5] if best else math.nan,
                                   max((r[0] for r in slack[name]), default=math.nan)))
        else:
            if name in result.skipped:
                why = result.skipped[name]
            elif name in unread:
                why = "hill_mj.read_osim did not find it in the file"
            else:
                why = f"OpenSim class {cls} is not one of {', '.join(OSIM_CLASSES)}"
            out.append(MuscleCheck(name, cls, None, why))
    return ModelCheck(os.fspath(osim_path), out, poses, tuple(activations))



@dataclasses.dataclass(frozen=True)
class ForwardCheck:
    """A forward comparison: the case (``moving`` or isometric), the excitation, its duration, s, OpenSim's
    integrator and accuracy, and per mapped muscle the largest |hill_mj - OpenSim| tendon force over the
    run, F0, at each MuJoCo step (``gaps[name][dt_s]``), with OpenSim's largest force in the run, N."""

    path: str
    moving: bool
    excitation: float
    duration_s: float
    integrator: str
    accuracy: float
    gaps: dict
    peak_force_N: dict
    coordinates: dict  # coordinate name -> (lo, hi) of its motion (equal: held), rad or m
    skipped: dict  # muscle name -> why it was not compared (a DeGroote muscle slack at the start)


def _trajectory(osim, model, state, duration_s: float, moving: bool, span: float = 0.5):
    """Each free coordinate's q(t) as an OpenSim Function (and (lo, hi) of its motion): a Constant at the
    default pose (isometric) or a cosine over the middle ``span`` of its range, at rest at t = 0 (moving;
    span 0.5: the module docstring's, from a quarter to three quarters of the range)."""
    coords, out, spans = model.getCoordinateSet(), {}, {}
    for i in range(coords.getSize()):
        c = coords.get(i)
        if c.getLocked(state) or c.isDependent(state):
            continue
        if moving:
            lo, hi = c.getRangeMin(), c.getRangeMax()
            mid, amp = (lo + hi) / 2.0, span * (hi - lo) / 2.0
            # q = mid - amp cos(w t): OpenSim's Sine is A sin(w t + phase) + offset
            out[c.getName()] = osim.Sine(-amp, 2.0 * math.pi / duration_s, math.pi / 2.0, mid)
            spans[c.getName()] = (mid - amp, mid + amp)
        else:
            v = c.getValue(state)
            out[c.getName()] = osim.Constant(v)
            spans[c.getName()] = (v, v)
    return out, spans


def _sample_lengths(osim, model, state, functions, names, times):
    """The MTU length of each muscle in ``names`` (OpenSim's getLength), m, with every coordinate in
    ``functions`` at its value at each of ``times`` (the others at the state's), the model assembled
    where it has constraints: an array (times, muscles)."""
    muscles = {n: m for n, _, m in _muscle_list(osim, model)}
    coords = model.getCoordinateSet()
    out = np.empty((len(times), len(names)))
    kin = osim.State(state)  # a copy: the model's working state stays as it was
    for k, t in enumerate(times):
        for name, f in functions.items():
            coords.get(name).setValue(kin, f.calcValue(osim.Vector(1, float(t))), False)
        if model.getConstraintSet().getSize() > 0:
            model.assemble(kin)
        model.realizePosition(kin)
        out[k] = [muscles[n].getLength(kin) for n in names]
    return out


#: The knot spacing of the MTU length splines of the moving forward comparison, s.
KNOT_S = 0.001


def forward_check(osim_path, *, moving: bool = True, excitation: float = 0.5, duration_s: float = 1.0,
                  dts_s=(1e-3, 1e-4), accuracy: float = FORWARD_ACCURACY, linear_tendon: bool = False,
                  muscles=None, span: float = 0.5) -> ForwardCheck:
    """OpenSim's forward simulation of the model's muscles against hill_mj's on the bench.

    The MTU length of each mapped muscle (``muscles``: those named; default every one) is OpenSim's
    getLength along the pose trajectory (:func:`_trajectory`: the default pose held, or each free
    coordinate on a cosine over the middle ``span`` of its range, period ``duration_s``): a Constant, or
    OpenSim's SimmSpline (cubic) through its values every KNOT_S s. OpenSim's side is the bench itself,
    as OpenSim builds it: each muscle (a clone of the loaded model's, every property as OpenSim read it,
    its path replaced by two points) between the ground and a body on a SliderJoint whose coordinate is
    prescribed to that length function, excited at ``excitation`` by a PrescribedController, started at that
    activation from equilibrateMuscles and run by the Manager (RungeKuttaMerson at ``accuracy``), tendon
    forces read every RECORD_S s. So the body's own dynamics (and its integrator) stay out of the
    comparison, as on hill_mj's side. hill_mj: the muscles read with :func:`hill_mj.from_osim` onto
    :func:`bench_spec`, each slider at the same function's value and derivative at each step's start and
    its value at the end, ctrl = ``excitation``, started with :func:`hill_mj.equilibrate` at that
    activation, stepped at each of ``dts_s``; its force at a record time is that of the step's end state
    (the force slot of a nonlinear tendon, the linear SE's stress otherwise). A muscle whose MTU goes
    slack is compared there too (hill_mj's slack state, :mod:`hill_mj.engine.equilibrium`), except a
    DeGrooteFregly2016Muscle slack at the start (``skipped``: OpenSim finds no equilibrium there)."""
    if isinstance(excitation, bool) or not isinstance(excitation, (int, float)) or not 0.0 <= excitation <= 1.0:
        raise ModelError(f"forward_check: excitation = {excitation!r} is not allowed: it must be in [0, 1]")
    if isinstance(span, bool) or not isinstance(span, (int, float)) or not 0.0 < span <= 1.0:
        raise ModelError(f"forward_check: span = {span!r} is not allowed: it must be in (0, 1]")
    if (isinstance(duration_s, bool) or not isinstance(duration_s, (int, float)) or not math.isfinite(duration_s)
            or duration_s <= 0.0 or not math.isclose(duration_s / RECORD_S, round(duration_s / RECORD_S), rel_tol=1e-9)):
        raise ModelError(f"forward_check: duration_s = {duration_s!r} is not allowed: it must be a positive multiple "
                         f"of RECORD_S = {RECORD_S} s")
    for dt in dts_s:
        if not (dt > 0.0 and math.isclose(RECORD_S / dt, round(RECORD_S / dt), rel_tol=1e-9)):
            raise ModelError(f"forward_check: dts_s holds {dt!r}, not allowed: each step must divide RECORD_S = "
                             f"{RECORD_S} s")
    osim = import_opensim()
    read, _ = read_osim(osim_path)
    source = osim.Model(os.fspath(osim_path))
    state = source.initSystem()
    functions, spans = _trajectory(osim, source, state, duration_s, moving, span)
    listed = _muscle_list(osim, source)
    spec = bench_spec([m for m in read if m.name in {n for n, _, _ in listed}])
    result = from_osim(osim_path, spec, skip_unmatched=True, linear_tendon=linear_tendon)
    names = [mm.name for mm in result.mapped if muscles is None or mm.name in muscles]
    knots = np.linspace(0.0, duration_s, round(duration_s / KNOT_S) + 1) if moving else np.array([0.0])
    sampled = _sample_lengths(osim, source, state, functions, names, knots)
    slack_m = {m.name: m.tendon_slack_length_m for m in read}
    degroote = {m.name for m in read if m.osim_class == "DeGrooteFregly2016Muscle"}
    skipped = {n: (f"its MTU starts at {sampled[0, j]:.6g} m, no longer than its tendon slack length "
                   f"{slack_m[n]:.6g} m: OpenSim's DeGrooteFregly2016Muscle has no equilibrium to start from there")
               for j, n in enumerate(names) if n in degroote and not sampled[0, j] > slack_m[n]}
    keep = [j for j, n in enumerate(names) if n not in skipped]
    names, sampled = [names[j] for j in keep], sampled[:, keep]
    length_functions = []
    for j in range(len(names)):
        if moving:
            f = osim.SimmSpline()
            for t, L in zip(knots, sampled[:, j]):
                f.addPoint(float(t), float(L))
        else:
            f = osim.Constant(float(sampled[0, j]))
        length_functions.append(f)

    # OpenSim's bench: one slider per muscle, its coordinate prescribed to the MTU length
    bench = osim.Model()
    controller = osim.PrescribedController()
    controller.setName("excitation")
    by_name = {n: m for n, _, m in listed}
    for j, (name, f) in enumerate(zip(names, length_functions)):
        body = osim.Body(f"b_{name}", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
        bench.addBody(body)
        joint = osim.SliderJoint(f"q_{name}", bench.getGround(), osim.Vec3(0, 0.1 * j, 0), osim.Vec3(0), body,
                                 osim.Vec3(0), osim.Vec3(0))
        coordinate = joint.updCoordinate()
        coordinate.set_default_value(f.calcValue(osim.Vector(1, 0.0)))
        coordinate.setPrescribedFunction(f)
        coordinate.set_prescribed(True)
        bench.addJoint(joint)
        muscle = by_name[name].clone()  # the concrete class: every property as OpenSim read the file
        muscle.set_path(osim.GeometryPath())
        muscle.addNewPathPoint("origin", bench.getGround(), osim.Vec3(0, 0.1 * j, 0))
        muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
        bench.addForce(muscle)
        controller.addActuator(muscle)
        controller.prescribeControlForActuator(name, osim.Constant(float(excitation)))
    bench.addController(controller)
    bench.finalizeConnections()
    run = bench.initSystem()
    ran = {n: m for n, _, m in _muscle_list(osim, bench)}
    ran = [(n, None, ran[n]) for n in names]
    for _, _, m in ran:
        m.setActivation(run, float(excitation))
    bench.equilibrateMuscles(run)
    manager = osim.Manager(bench)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(accuracy)
    manager.initialize(run)
    n_rec = round(duration_s / RECORD_S)
    f_os = np.empty((n_rec + 1, len(names)))
    for r in range(n_rec + 1):
        if r > 0:
            run = manager.integrate(r * RECORD_S)
        bench.realizeDynamics(run)
        f_os[r] = [m.getTendonForce(run) for _, _, m in ran]
    bad = ~np.isfinite(f_os).all(axis=1)
    if bad.any():
        raise ModelError(f"forward_check: OpenSim's own run of the muscles of {os.fspath(osim_path)!r} gives "
                         f"non-finite tendon forces from t = {np.argmax(bad) * RECORD_S:.4g} s on (no comparison made)")

    gaps, peak = {n: {} for n in names}, {n: float(np.max(np.abs(f_os[:, j]))) for j, n in enumerate(names)}
    mj_muscles = {mu.name: mu for mu in hill_muscles(spec.compile())}
    for dt in dts_s:
        grid = np.arange(round(duration_s / dt) + 1) * dt
        L = np.array([[f.calcValue(osim.Vector(1, float(t))) for f in length_functions] for t in grid])
        if moving:
            v = np.array([[f.calcDerivative(osim.StdVectorInt([0]), osim.Vector(1, float(t))) for f in length_functions]
                          for t in grid])
        else:
            v = np.zeros_like(L)
        f_mj = _hill_run(spec, names, L, v, dt, excitation, round(RECORD_S / dt))
        for j, n in enumerate(names):
            gaps[n][dt] = float(np.max(np.abs(f_mj[:, j] - f_os[:, j]))) / mj_muscles[n].max_force_N
    return ForwardCheck(os.fspath(osim_path), moving, float(excitation), float(duration_s), "RungeKuttaMerson",
                        accuracy, gaps, peak, spans, skipped)


def _state_force_N(mu, d) -> float:
    """The tendon force of ``d``'s present state, N: the force slot z of a nonlinear tendon, else the
    linear SE's stress at the SE length (after mj_fwdPosition)."""
    if mu.force_adr >= 0:
        return float(d.act[mu.force_adr]) * mu.force_scale_N
    return mu.tendon_stress(mu.se_length(d) - mu.params.Lse0_L0) * mu.force_scale_N


def _hill_run(spec, names, lengths, speeds, dt: float, excitation: float, every: int) -> np.ndarray:
    """hill_mj on the bench: slider j at lengths[k, j] (speed speeds[k, j]) at step k's start, moved to
    lengths[k + 1, j] at its end; the tendon forces every ``every`` steps, N."""
    spec = spec.copy() if hasattr(spec, "copy") else spec
    spec.option.timestep = dt
    mj = spec.compile()
    d = mujoco.MjData(mj)
    table = {mu.name: mu for mu in hill_muscles(mj)}
    mus = [table[n] for n in names]
    qadr = np.array([mj.jnt_qposadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, f"q_{n}")] for n in names])
    vadr = np.array([mj.jnt_dofadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, f"q_{n}")] for n in names])
    for mu in mus:
        d.ctrl[mu.actuator] = excitation
    qadr, vadr = qadr.astype(int), vadr.astype(int)
    d.qpos[qadr], d.qvel[vadr] = lengths[0], speeds[0]
    equilibrate(mj, d, names, activation=excitation)
    n = len(lengths) - 1
    rows = []
    with installed():
        for k in range(n + 1):
            if k % every == 0:
                mujoco.mj_fwdPosition(mj, d)
                rows.append([_state_force_N(mu, d) for mu in mus])
            if k == n:
                break
            d.qpos[qadr], d.qvel[vadr] = lengths[k], speeds[k]
            mujoco.mj_step(mj, d)
            d.qpos[qadr] = lengths[k + 1]
    return np.array(rows)


def _g(x: float) -> str:
    return "failed" if not math.isfinite(x) else f"{x:.2g}" if x >= 1e-3 else f"{x:.1e}"


def format_check(check: ModelCheck) -> str:
    """The equilibrium comparison as text: one line per muscle (its OpenSim class, the hill_mj family it
    got, the largest |ΔF|/F0 over the poses and activations and where, the two forces there, N), what it
    could not compare, then a summary line."""
    acts = ", ".join(f"{a:g}" for a in check.activations)
    lines = [f"{check.path}: {len(check.muscles)} muscle(s); {len(check.poses)} poses (the default and "
             f"{len(check.poses) - 1} random inside the coordinates' ranges) x activations {acts}; "
             f"equilibrium tendon force, hill_mj against OpenSim",
             f"  {'muscle':<16} {'OpenSim class':<30} {'family':<14} {'max|dF|/F0':>10}  {'pose, act':<10} "
             f"{'OpenSim N':>10} {'hill_mj N':>10}"]
    for m in check.muscles:
        if m.family is None:
            lines.append(f"  {m.name:<16} {m.osim_class:<30} {'not mapped':<14} {'':>10}  {m.why}")
            continue
        where = f"{m.worst[0]}, {m.worst[1]:g}" if m.worst else "-"
        forces = f"{m.forces_N[0]:>10.2f} {m.forces_N[1]:>10.2f}" if m.forces_N else f"{'-':>10} {'-':>10}"
        extra = []
        if m.max_gap_F0 > TARGET_F0:
            extra.append(f"OpenSim's fibre there {m.fibre_Lopt:.3g} L_opt" + (f"; {m.notes[0]}" if m.notes else ""))
        if m.misread:
            extra.append("read differently from OpenSim: " + ", ".join(
                f"{k} {v[0]!r} (OpenSim {v[1]!r})" for k, v in m.misread.items()))
        if m.slack:
            extra.append(f"{m.slack} comparison(s) with the MTU no longer than the tendon slack length, max "
                         f"|dF|/F0 {_g(m.slack_gap_F0)} there (OpenSim up to {m.slack_force_N:.3g} N)")
        if m.failed:
            extra.append(f"{m.failed} comparison(s) failed, first: {m.failure}")
        lines.append(f"  {m.name:<16} {m.osim_class:<30} {m.family:<14} {_g(m.max_gap_F0):>10}  {where:<10} {forces}"
                     + ("  | " + "; ".join(extra) if extra else ""))
    gaps = check.gaps
    done = gaps[np.isfinite(gaps)]
    worst = check.worst
    within = int(np.sum(done <= TARGET_F0))
    summary = (f"summary: {len(check.mapped)} of {len(check.muscles)} muscles mapped"
               + (f"; max |dF|/F0 {_g(float(done.max()))} ({worst.name}), median {_g(float(np.median(done)))}; "
                  f"{within} of {len(done)} within {TARGET_F0:.0%} F0" if len(done) else "; nothing compared")
               + f"; {sum(m.failed for m in check.mapped)} comparison(s) failed, "
               f"{sum(m.slack for m in check.mapped)} at slack poses; "
               f"{sum(bool(m.misread) for m in check.mapped)} muscle(s) with parameters read differently from OpenSim")
    return "\n".join(lines + [summary])


def format_forward(check: ForwardCheck) -> str:
    """The forward comparison as text: one line per muscle, its largest |ΔF|/F0 at each MuJoCo step."""
    dts = sorted({dt for g in check.gaps.values() for dt in g}, reverse=True)
    case = "moving (" + ", ".join(f"{n} {lo:.3g}..{hi:.3g}" for n, (lo, hi) in check.coordinates.items()) + ")" \
        if check.moving else "isometric (the default pose)"
    lines = [f"{check.path}: forward, {case}, excitation {check.excitation:g}, {check.duration_s:g} s; OpenSim "
             f"{check.integrator} accuracy {check.accuracy:g} against hill_mj at "
             + ", ".join(f"{dt * 1e3:g} ms" for dt in dts),
             f"  {'muscle':<16} " + " ".join(f"{'|dF|/F0 ' + format(dt * 1e3, 'g') + ' ms':>16}" for dt in dts)
             + f" {'OpenSim peak N':>15}"]
    for n, g in check.gaps.items():
        lines.append(f"  {n:<16} " + " ".join(f"{_g(g[dt]):>16}" for dt in dts) + f" {check.peak_force_N[n]:>15.1f}")
    for n, why in check.skipped.items():
        lines.append(f"  {n:<16} not compared: {why}")
    if not check.gaps:
        lines.append("summary: no muscle compared")
    else:
        lines.append("summary: max |dF|/F0 " + ", ".join(
            f"{_g(max(g[dt] for g in check.gaps.values()))} at {dt * 1e3:g} ms" for dt in dts))
    return "\n".join(lines)
