"""Three MyoSuite-like models with MuJoCo's own muscles, for testing conversions (``tests/test_real_models.py``).

Each is generated here as MJCF (spatial tendons through sites, some wrapping over cylinders, joint
limits, gravity, a 1-2 ms step) and written beside this file (``python -m hill_mj.models.realistic``
rewrites the XML). Every muscle's ``lengthrange`` is measured here by sweeping the joints over their
ranges (so compiling needs no lengthrange simulation), and its ``range`` is chosen to give the muscle
a stated tendon fraction f (slack = f x its MTU length at the initial pose) and normalised fibre
length x0 at the initial pose: L_opt = (1 - f) X / x0, r0 = (Lmin - f X) / L_opt,
r1 = r0 + (Lmax - Lmin) / L_opt (MuJoCo's definitions, read back by :func:`hill_mj.limbs.convert.mujoco_muscles`).

* ``hand.xml`` (:data:`HAND`): a fixed palm, four fingers of three hinges and a thumb of two, 24
  muscles (flexors wrapping over the finger joints, extensors, lumbricals) with short, stiff tendons
  (f = 0.06), Euler at a 2 ms step: fibre-tendon loops faster than the step.
* ``spine.xml`` (:data:`SPINE`): a pelvis and eight vertebra-like segments with flexion, lateral bending
  and axial rotation each (24 hinges, +-8 deg), 60 small muscles between neighbouring and next-but-one
  segments, very short tendons (f = 0.05), 2 ms step, Euler and joint armature 0.01 (as MyoSuite's torso).
* ``arms.xml`` (:data:`ARMS`): two arms on a fixed trunk (shoulder flexion and abduction, elbow, wrist),
  28 muscles, most of them stretched beyond their optimal length at the initial pose (x0 1.25-1.4,
  MuJoCo's fpmax 0.3-1), so MuJoCo's passive force moves the arms at zero excitation; 2 ms step.

The planar walker ``leg.xml`` (:mod:`hill_mj.models.leg`) is the fourth: muscles beside servos and a motor.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

__all__ = ["HAND", "SPINE", "ARMS", "MODELS", "path", "build", "write_all"]

HERE = Path(__file__).parent
HAND, SPINE, ARMS = "hand", "spine", "arms"
MODELS = (HAND, SPINE, ARMS)


def path(name: str) -> Path:
    """The XML file of one of :data:`MODELS`."""
    if name not in MODELS:
        raise ValueError(f"model {name!r} is not one of {', '.join(MODELS)}")
    return HERE / f"{name}.xml"


_HEADER = """<mujoco model="{name}">
  <compiler angle="degree"/>
  <option timestep="{dt}" integrator="{integrator}" gravity="0 0 -9.81"/>
  <default>
    <joint damping="{damping}" armature="{armature}" limited="true"/>
    <geom contype="0" conaffinity="0" rgba="0.85 0.8 0.7 1"/>
    <site size="0.003" rgba="0.9 0.2 0.2 1"/>
    <tendon width="0.002" rgba="0.8 0.2 0.2 1"/>
    <muscle ctrllimited="true" ctrlrange="0 1"/>
    <default class="wrap"><geom type="cylinder" rgba="0.5 0.5 0.9 0.3" mass="0"/></default>
  </default>
  <worldbody>
    <light pos="0 -1 2" dir="0 1 -2"/>
"""


def _hand() -> tuple[str, list[tuple], float]:
    """Bodies, muscles (name, sites/wraps, F0, f, x0, fpmax) and dt."""
    body, muscles = [], []
    body.append('    <body name="palm" pos="0 0 0.3"><geom type="box" size="0.04 0.012 0.045" mass="0.3"/>')
    for k, y in enumerate((-0.03, -0.01, 0.01, 0.03)):
        f = f"f{k}"
        lengths = (0.045, 0.028, 0.02)
        body.append(f'      <site name="{f}_flex_o" pos="{y} -0.012 -0.03"/><site name="{f}_ext_o" pos="{y} 0.012 -0.03"/>')
        body.append(f'      <site name="{f}_lum_o" pos="{y + 0.006} -0.01 0.02"/>')
        z = 0.045
        for j, L in enumerate(lengths):
            seg = f"{f}_{j}"
            body.append(f'      <body name="{seg}" pos="{y if j == 0 else 0} 0 {z}">')
            body.append(f'        <joint name="{seg}_flex" axis="1 0 0" range="-10 90"/>')
            body.append(f'        <geom type="capsule" fromto="0 0 0 0 0 {L}" size="0.007" mass="{0.02 / (j + 1):.4f}"/>')
            body.append(f'        <geom name="{seg}_wrap" class="wrap" size="0.006 0.01" euler="0 90 0"/>')
            body.append(f'        <site name="{seg}_fside" pos="0 -0.02 0"/>')
            body.append(f'        <site name="{seg}_flex_i" pos="0 -0.007 {0.4 * L:.4f}"/>'
                        f'<site name="{seg}_ext_i" pos="0 0.007 {0.4 * L:.4f}"/>')
            y, z = 0.0, L
        body.append("      " + "</body>" * 3)
        fd = [f"{f}_flex_o", f"wrap:{f}_0_wrap:{f}_0_fside", f"{f}_0_flex_i", f"wrap:{f}_1_wrap:{f}_1_fside",
              f"{f}_1_flex_i", f"wrap:{f}_2_wrap:{f}_2_fside", f"{f}_2_flex_i"]
        muscles += [
            (f"{f}_fdp", fd, 40.0, 0.06, 1.0, 1.3),
            (f"{f}_fds", fd[:5], 45.0, 0.06, 1.0, 1.3),
            (f"{f}_ext", [f"{f}_ext_o", f"{f}_0_ext_i", f"{f}_1_ext_i", f"{f}_2_ext_i"], 25.0, 0.06, 1.0, 1.3),
            (f"{f}_ext_mcp", [f"{f}_ext_o", f"{f}_0_ext_i"], 20.0, 0.06, 1.0, 1.3),
            (f"{f}_lum", [f"{f}_lum_o", f"{f}_0_flex_i"], 10.0, 0.06, 1.0, 1.3),
        ]
    body.append('      <site name="th_flex_o" pos="-0.035 -0.012 -0.02"/><site name="th_ext_o" pos="-0.035 0.012 -0.02"/>')
    body.append('      <body name="th_0" pos="-0.045 0 -0.01" euler="0 -40 0"><joint name="th_0_flex" axis="1 0 0" range="-20 60"/>'
                '<geom type="capsule" fromto="0 0 0 0 0 0.035" size="0.009" mass="0.03"/>'
                '<site name="th_0_flex_i" pos="0 -0.009 0.015"/><site name="th_0_ext_i" pos="0 0.009 0.015"/>'
                '<body name="th_1" pos="0 0 0.035"><joint name="th_1_flex" axis="1 0 0" range="-10 80"/>'
                '<geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.008" mass="0.02"/>'
                '<site name="th_1_flex_i" pos="0 -0.008 0.015"/><site name="th_1_ext_i" pos="0 0.008 0.015"/></body></body>')
    body.append("    </body>")
    muscles += [
        ("th_fpl", ["th_flex_o", "th_0_flex_i", "th_1_flex_i"], 40.0, 0.06, 1.0, 1.3),
        ("th_fpb", ["th_flex_o", "th_0_flex_i"], 30.0, 0.06, 1.0, 1.3),
        ("th_epl", ["th_ext_o", "th_0_ext_i", "th_1_ext_i"], 25.0, 0.06, 1.0, 1.3),
        ("th_apl", ["th_ext_o", "th_0_ext_i"], 25.0, 0.06, 1.0, 1.3),
    ]
    return "\n".join(body), muscles, 0.002


def _spine() -> tuple[str, list[tuple], float]:
    body, muscles = [], []
    body.append('    <body name="pelvis" pos="0 0 0.8"><geom type="box" size="0.1 0.06 0.04" mass="5"/>')
    h = 0.05
    for s in ("l", "r"):
        sy = 0.035 if s == "l" else -0.035
        for side, sx in (("b", -0.035), ("f", 0.035)):
            body.append(f'      <site name="v0_{side}{s}" pos="{sx} {sy} 0.02"/>')
    depth = 1
    for v in range(1, 9):
        body.append("  " * depth + f'      <body name="v{v}" pos="0 0 {h if v > 1 else 0.06}">')
        for jn, axis in (("flex", "0 1 0"), ("bend", "1 0 0"), ("rot", "0 0 1")):
            body.append("  " * depth + f'        <joint name="v{v}_{jn}" axis="{axis}" range="-8 8"/>')
        body.append("  " * depth + f'        <geom type="cylinder" size="0.03 0.015" mass="{1.5 - 0.1 * v:.2f}"/>')
        body.append("  " * depth + '        <geom type="capsule" fromto="-0.04 0 0 0.0 0 0" size="0.008" mass="0.05"/>')
        for s in ("l", "r"):
            sy = 0.035 if s == "l" else -0.035
            for side, sx in (("b", -0.035), ("f", 0.035)):
                body.append("  " * depth + f'        <site name="v{v}_{side}{s}" pos="{sx} {sy} 0.01"/>')
        depth += 1
    body.append("  " * depth + '      <geom type="sphere" pos="0 0 0.12" size="0.08" mass="4"/>')
    body.append("      " + "</body>" * 8)
    body.append("    </body>")
    for v in range(1, 9):
        for s in ("l", "r"):
            for side in ("b", "f"):
                F0 = 120.0 if side == "b" else 80.0
                muscles.append((f"short_{side}{s}_{v}", [f"v{v - 1}_{side}{s}", f"v{v}_{side}{s}"], F0, 0.05, 1.0, 1.3))
                if v >= 2:
                    muscles.append((f"long_{side}{s}_{v}", [f"v{v - 2}_{side}{s}", f"v{v}_{side}{s}"], F0, 0.05,
                                    1.0, 1.3))
    muscles = muscles[:64]
    return "\n".join(body), muscles, 0.002


def _arms() -> tuple[str, list[tuple], float]:
    body, muscles = [], []
    body.append('    <body name="trunk" pos="0 0 1.2"><geom type="box" size="0.1 0.15 0.25" mass="30"/>')
    rng = np.random.default_rng(7)
    for s, sy in (("l", 0.19), ("r", -0.19)):
        sg = 1 if s == "l" else -1
        body.append(f'      <site name="{s}_pec_o" pos="0.08 {sg * 0.08} 0.15"/><site name="{s}_lat_o" pos="-0.08 {sg * 0.08} 0.0"/>'
                    f'<site name="{s}_delt_o" pos="0 {sg * 0.17} 0.28"/><site name="{s}_ant_o" pos="0.05 {sg * 0.17} 0.22"/>'
                    f'<site name="{s}_post_o" pos="-0.05 {sg * 0.17} 0.22"/>')
        body.append(f'      <body name="{s}_upper" pos="0 {sy} 0.2">')
        body.append(f'        <joint name="{s}_sh_flex" axis="0 1 0" range="-60 150"/>')
        body.append(f'        <joint name="{s}_sh_abd" axis="{sg} 0 0" range="-20 120"/>')
        body.append('        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.035" mass="2"/>')
        body.append(f'        <site name="{s}_pec_i" pos="0.03 0 -0.06"/><site name="{s}_lat_i" pos="-0.03 0 -0.06"/>'
                    f'<site name="{s}_delt_i" pos="0 {sg * 0.03} -0.12"/><site name="{s}_ant_i" pos="0.03 0 -0.1"/>'
                    f'<site name="{s}_post_i" pos="-0.03 0 -0.1"/><site name="{s}_bi_o" pos="0.035 0 -0.02"/>'
                    f'<site name="{s}_tri_o" pos="-0.035 0 -0.05"/><site name="{s}_brach_o" pos="0.03 0 -0.17"/>'
                    f'<site name="{s}_elbow_side" pos="-0.1 0 -0.3"/>')
        body.append(f'        <body name="{s}_fore" pos="0 0 -0.3">')
        body.append(f'          <joint name="{s}_elbow" axis="0 -1 0" range="0 140"/>')
        body.append('          <geom type="capsule" fromto="0 0 0 0 0 -0.26" size="0.03" mass="1.2"/>')
        body.append(f'          <geom name="{s}_elbow_wrap" class="wrap" size="0.025 0.03" euler="90 0 0"/>')
        body.append(f'          <site name="{s}_bi_i" pos="0.02 0 -0.04"/><site name="{s}_tri_i" pos="-0.03 0 0.02"/>'
                    f'<site name="{s}_brach_i" pos="0.02 0 -0.03"/><site name="{s}_wf_o" pos="0.02 0 -0.05"/>'
                    f'<site name="{s}_we_o" pos="-0.02 0 -0.05"/><site name="{s}_wr_o" pos="0 {sg * 0.02} -0.05"/>'
                    f'<site name="{s}_wu_o" pos="0 {-sg * 0.02} -0.05"/>')
        body.append(f'          <body name="{s}_hand" pos="0 0 -0.26">')
        body.append(f'            <joint name="{s}_wrist_flex" axis="0 -1 0" range="-70 70"/>')
        body.append(f'            <joint name="{s}_wrist_dev" axis="1 0 0" range="-25 35"/>')
        body.append('            <geom type="box" pos="0 0 -0.06" size="0.02 0.04 0.06" mass="0.5"/>')
        body.append(f'            <site name="{s}_wf_i" pos="0.02 0 -0.03"/><site name="{s}_we_i" pos="-0.02 0 -0.03"/>'
                    f'<site name="{s}_wr_i" pos="0 {sg * 0.03} -0.03"/><site name="{s}_wu_i" pos="0 {-sg * 0.03} -0.03"/>')
        body.append("          </body></body></body>")
        spec = [
            ("pec", [f"{s}_pec_o", f"{s}_pec_i"], 400), ("lat", [f"{s}_lat_o", f"{s}_lat_i"], 500),
            ("delt", [f"{s}_delt_o", f"{s}_delt_i"], 600), ("delt_ant", [f"{s}_ant_o", f"{s}_ant_i"], 300),
            ("delt_post", [f"{s}_post_o", f"{s}_post_i"], 300), ("biceps", [f"{s}_bi_o", f"{s}_bi_i"], 500),
            ("triceps", [f"{s}_tri_o", f"wrap:{s}_elbow_wrap:{s}_elbow_side", f"{s}_tri_i"], 700),
            ("brachialis", [f"{s}_brach_o", f"{s}_brach_i"], 400), ("wrist_flex", [f"{s}_wf_o", f"{s}_wf_i"], 150),
            ("wrist_ext", [f"{s}_we_o", f"{s}_we_i"], 120), ("wrist_rad", [f"{s}_wr_o", f"{s}_wr_i"], 80),
            ("wrist_uln", [f"{s}_wu_o", f"{s}_wu_i"], 80),
            ("biceps_long", [f"{s}_ant_o", f"{s}_bi_i"], 300), ("triceps_long", [f"{s}_post_o", f"{s}_tri_i"], 400),
        ]
        for n, sites, F0 in spec:
            x0 = float(rng.uniform(1.25, 1.4))  # stretched beyond optimal: MuJoCo's passive force pulls at rest
            muscles.append((f"{s}_{n}", sites, float(F0), 0.4, x0, float(rng.uniform(0.3, 1.0))))
    body.append("    </body>")
    return "\n".join(body), muscles, 0.002


def _tendon_xml(name: str, path: list[str]) -> str:
    items = []
    for p in path:
        if p.startswith("wrap:"):
            _, geom, side = p.split(":")
            items.append(f'<geom geom="{geom}" sidesite="{side}"/>')
        else:
            items.append(f'<site site="{p}"/>')
    return f'    <spatial name="{name}">{"".join(items)}</spatial>'


def _sweep(xml: str, samples: int = 600, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tendon lengths at qpos0, and their min and max over random poses within the joint ranges."""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    L0 = d.ten_length.copy()
    rng = np.random.default_rng(seed)
    lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
    lengths = [L0]
    for k in range(samples):
        q = rng.uniform(lo, hi) if k % 3 else np.where(rng.random(m.njnt) < 0.5, lo, hi)
        d.qpos[m.jnt_qposadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        lengths.append(d.ten_length.copy())
    lengths = np.array(lengths)
    return L0, lengths.min(axis=0), lengths.max(axis=0)


def build(name: str) -> str:
    """The MJCF text of one of :data:`MODELS`."""
    bodies, muscles, dt = {HAND: _hand, SPINE: _spine, ARMS: _arms}[name]()
    damping = {HAND: 0.02, SPINE: 2.0, ARMS: 0.5}[name]
    # The hand and spine as MyoSuite's models: Euler (MuJoCo's default; the spine with MyoSuite's joint
    # armature 0.01); the arms (and the walker) implicitfast. Under implicitfast MuJoCo damps its own
    # muscles' force-velocity implicitly, which it cannot do for hill_mj's: README, "What still differs".
    integrator, armature = {HAND: ("Euler", 0.001), SPINE: ("Euler", 0.01), ARMS: ("implicitfast", 0.001)}[name]
    head = _HEADER.format(name=name, dt=dt, damping=damping, integrator=integrator, armature=armature)
    tendons = "\n".join(_tendon_xml(n, p) for n, p, *_ in muscles)
    bare = f"{head}{bodies}\n  </worldbody>\n  <tendon>\n{tendons}\n  </tendon>\n</mujoco>\n"
    X, lmin, lmax = _sweep(bare)
    acts = []
    for i, (n, _, F0, f, x0, fpmax) in enumerate(muscles):
        L_opt = (1 - f) * X[i] / x0
        r0 = (lmin[i] - f * X[i]) / L_opt
        r1 = r0 + (lmax[i] - lmin[i]) / L_opt
        acts.append(f'    <muscle name="{n}" tendon="{n}" force="{F0:g}" lengthrange="{lmin[i]:.6f} {lmax[i]:.6f}" '
                    f'range="{r0:.6f} {r1:.6f}" fpmax="{fpmax:.3f}"/>')
    note = (f"<!-- Generated by models/realistic.py ({name}): see its docstring. Each muscle's lengthrange is a sweep "
            f"of the joints over their ranges; its range gives the stated tendon fraction and fibre length at the "
            f"initial pose. -->\n")
    return note + bare.replace("</mujoco>\n", "  <actuator>\n" + "\n".join(acts) + "\n  </actuator>\n</mujoco>\n")


def write_all() -> list[Path]:
    out = []
    for name in MODELS:
        p = path(name)
        p.write_text(build(name))
        out.append(p)
    return out


if __name__ == "__main__":
    for p in write_all():
        m = mujoco.MjModel.from_xml_path(str(p))
        print(f"wrote {p}: {m.nu} muscles, {m.njnt} joints, dt {m.opt.timestep * 1e3:g} ms")
