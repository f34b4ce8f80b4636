/* hill_mj's marker plugin: refuses to step Hill muscles without hill_mj's update, and checks their health.
 *
 * What it does and why is in hill_mj/engine/plugin.py. It is built without linking against libmujoco:
 * mju_error, mjp_registerPlugin and the address of mjcb_act_dyn come from Python (ctypes).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <mujoco/mujoco.h>

/* plugin_state: [steps taken, then per actuator: last force, last change, alternations, warned] */
#define STRIDE 4
#define CHATTER_STEPS 5
#define CHATTER_FRACTION 0.05
#define BOUND_MARGIN 1.05
#define BOUND_SLACK 0.01
#define THELEN_SPEED_LIMIT 1000.0 /* hill_mj.physics.curves.THELEN_SPEED_LIMIT, in vmax */

enum { IGNORE = 0, WARN = 1, RAISE = 2 };

typedef int (*register_fn)(const mjpPlugin*);
typedef void (*error_fn)(const char*, ...);
typedef int (*report_fn)(const char* message); /* nonzero: fail the step instead */

static mjfAct* slot = NULL;     /* &mjcb_act_dyn in libmujoco */
static mjfAct expected = NULL;  /* what hill_mj installed there; NULL while not installed */
static error_fn error = NULL;   /* mju_error */
static report_fn report = NULL; /* Python: warns with the message */
static int mode = WARN;
static double tag = 0.0;
static char howto[512];
static char name[512];
static mjpPlugin plugin;

/* A nonlinear tendon (hill_mj.engine.model.TENDON_CURVES): no bias, act = [(A,) H, s, z], z the SE stress, gain -F. */
static int nonlinear_tendon(const mjModel* m, int i) { return m->actuator_biastype[i] == mjBIAS_NONE; }

static int is_hill(const mjModel* m, int i) {
  const int n = m->actuator_actnum[i] - nonlinear_tendon(m, i);
  return m->actuator_dynprm[i * mjNDYN] == tag && m->actuator_dyntype[i] == mjDYN_USER && (n == 2 || n == 3);
}

/* MuJoCo's passive muscle force curve (mju_muscleBias) at the normalised length x. */
static mjtNum passive_curve(mjtNum x, mjtNum lmax) {
  const mjtNum b = 0.5 * (1.0 + lmax);
  if (x <= 1.0) return 0.0;
  if (x <= b) {
    const mjtNum y = (x - 1.0) / (b - 1.0);
    return 0.5 * y * y;
  }
  return 0.5 + (x - b) / (b - 1.0);
}

/* The largest force, N, that the SE of Hill actuator i can carry at its present CE length; none
 * (infinity) without the lengthening branch, as Hill's hyperbola grows without bound as v_ce -> -b. */
static mjtNum bound_N(const mjModel* m, const mjtNum* act, int i, mjtNum F0) {
  const mjtNum* k = m->actuator_dynprm + i * mjNDYN;
  const mjtNum* g = m->actuator_gainprm + i * mjNGAIN;
  if (g[1] == 0.0) return INFINITY;
  const mjtNum plateau = g[1] > 1.0 ? g[1] : 1.0;
  const mjtNum lce = k[6] - act[m->actuator_actnum[i] - 1 - nonlinear_tendon(m, i)]; /* s, before any z */
  /* MuJoCo's curves (family 1 in gainprm[6]) read the fibre length plus the offset in dynprm[8], and
   * their fibre damping (1e-4 F0 per vmax, at up to 1000 vmax) adds at most 0.1 F0. */
  const int mujoco_curves = g[6] == 1.0;
  if (g[6] == 3.0) { /* Thelen's curves (hill_mj.physics.curves.thelen_velocity, thelen_passive): the active force at
                      * THELEN_SPEED_LIMIT at full activation and FL = 1, the largest at any activation
                      * (it scales with a / (0.25 + 0.75 a)); Af = a/P0 (dynprm[2:4]), Flen in
                      * gainprm[1], t in [5], FmaxMuscleStrain, KshapePassive in [7], [8]; the fibre's
                      * speed is at most THELEN_SPEED_LIMIT vmax with or without pennation (v_M = v_p cos) */
    const mjtNum af = k[2] / k[1], flen = g[1], edge = g[5] * g[1];
    const mjtNum kk = (2.0 + 2.0 / af) / (flen - 1.0), b0 = kk * (flen - edge);
    const mjtNum v_edge = (edge - 1.0) / b0, slope = 1.0 / b0 + (edge - 1.0) * kk / (b0 * b0);
    const mjtNum active = edge + (THELEN_SPEED_LIMIT - v_edge) / slope;
    mjtNum x = lce / k[9];
    if (g[2] != 0.0) { /* pennated (hill_mj.physics.pennation, the angle in gainprm[2]): as De Groote's below, the passive
                        * element reads the fibre length sqrt(lce^2 + h^2), the angle bounded at acos(0.1) */
      const mjtNum h = k[9] * sin(g[2]), shortest = h * 0.10050378152592121 /* hill_mj.physics.pennation.PENNATION_COT_MAX */;
      const mjtNum lp = lce > shortest ? lce : shortest;
      x = sqrt(lp * lp + h * h) / k[9];
    }
    const mjtNum passive = x > 1.0 ? expm1(g[8] * (x - 1.0) / g[7]) / expm1(g[8]) : 0.0;
    return F0 * (active + passive) * BOUND_MARGIN + BOUND_SLACK * F0;
  }
  if (g[6] == 4.0) { /* Millard's curves (hill_mj.physics.curves: FAMILY_CODES["millard2012"]): the active force at the speed
                      * limit, MILLARD_SPEED_LIMIT (1000) vmax: fmaxE (gainprm[1]) plus the damping beta (gainprm[8])
                      * times the limit, or, undamped, the inverse force-velocity curve's line beyond vmax (slope
                      * 1/(0.5 x 0.15)) there; the passive curve (e_P in gainprm[7]) is at most 1 up to 1 + e_P and its
                      * line of slope 2/e_P beyond (it is convex); pennation as De Groote's (the angle in dynprm[8]) */
    mjtNum x = lce / k[9];
    if (k[8] != 0.0) {
      const mjtNum h = k[9] * sin(k[8]), shortest = h * 0.10050378152592121 /* hill_mj.physics.pennation.PENNATION_COT_MAX */;
      const mjtNum lp = lce > shortest ? lce : shortest;
      x = sqrt(lp * lp + h * h) / k[9];
    }
    const mjtNum active = g[1] + (g[8] > 0.0 ? g[8] * 1000.0 : 0.5 * 0.15 * (1000.0 - 1.0));
    const mjtNum beyond = x - (1.0 + g[7]);
    const mjtNum passive = 1.0 + (beyond > 0.0 ? 2.0 / g[7] * beyond : 0.0);
    return F0 * (active + passive) * BOUND_MARGIN + BOUND_SLACK * F0;
  }
  if (g[6] == 2.0) { /* De Groote's curves (hill_mj.physics.curves.degroote_passive, e0 in gainprm[7]); their
                      * plateau already holds FV and the damping at the speed limit */
    mjtNum x = lce / k[9];
    if (k[8] != 0.0) { /* pennated (hill_mj.physics.pennation, the angle in dynprm[8]): the passive element reads the
                        * fibre length sqrt(lce^2 + h^2), the angle bounded at acos(0.1); the tendon carries
                        * cos(alpha) <= 1 of the fibre force, so the fibre's bound holds for it */
      const mjtNum h = k[9] * sin(k[8]), shortest = h * 0.10050378152592121 /* hill_mj.physics.pennation.PENNATION_COT_MAX */;
      const mjtNum lp = lce > shortest ? lce : shortest;
      x = sqrt(lp * lp + h * h) / k[9];
    }
    const mjtNum offset = exp(4.0 * (0.2 - 1.0) / g[7]);
    const mjtNum passive = (exp(4.0 * (x - 1.0) / g[7]) - offset) / (exp(4.0) - offset);
    return F0 * (plateau + (passive > 0.0 ? passive : 0.0)) * BOUND_MARGIN + BOUND_SLACK * F0;
  }
  const mjtNum x = lce / k[9] + (mujoco_curves ? k[8] : 0.0);
  const mjtNum passive = g[9] != 0.0 ? g[7] * passive_curve(x, g[9]) : 0.0;
  const mjtNum damping = mujoco_curves ? 0.1 : 0.0;
  return F0 * (plateau + passive + damping) * BOUND_MARGIN + BOUND_SLACK * F0;
}

static void fault(const mjModel* m, const mjData* d, mjtNum* warned, const char* message) {
  if (mode == RAISE) error("%s", message);
  if (mode == WARN && *warned == 0.0) {
    *warned = 1.0;
    if (report && report(message)) error("%s", message);
  }
}

/* The reports, out of line so that the per-step loop below stays small: each is called only when its test fails. */
#define RARE __attribute__((noinline, cold))

static RARE void dead(const mjModel* m, int i) {
  error("hill_mj: this model has Hill muscles ('%s', ...), and hill_mj's update is not installed, so they "
        "would be dead (no activation, no force): %s", m->names + m->name_actuatoradr[i], howto);
}

static RARE void not_finite(const mjModel* m, const mjData* d, int i, const mjtNum* act, int n, mjtNum* warned) {
  char message[1024];
  for (int j = 0; j < n; j++) {
    if (!isfinite(act[j])) {
      snprintf(message, sizeof message, "hill_mj: Hill muscle '%s' at t = %g s: its state is not finite "
               "(act[%d] = %g): the simulation diverged; use a shorter time step (see hill_mj.check_time_step)",
               m->names + m->name_actuatoradr[i], d->time, j, act[j]);
      fault(m, d, warned, message);
      break;
    }
  }
}

/* The force passed the bound without the passive element: the full bound decides. */
static RARE void beyond_quick_bound(const mjModel* m, const mjData* d, int i, const mjtNum* act, mjtNum force,
                                    mjtNum F0, mjtNum* warned) {
  const mjtNum bound = bound_N(m, act, i, F0);
  if (force > bound) {
    char message[1024];
    snprintf(message, sizeof message, "hill_mj: Hill muscle '%s' at t = %g s: its force %g N is beyond the "
             "%g N its fibres can carry: the integration is unstable; use a shorter time step (see "
             "hill_mj.check_time_step)", m->names + m->name_actuatoradr[i], d->time, force, bound);
    fault(m, d, warned, message);
  }
}

static RARE void chatter(const mjModel* m, const mjData* d, int i, mjtNum change, mjtNum limit, mjtNum* warned) {
  char message[1024];
  snprintf(message, sizeof message, "hill_mj: Hill muscle '%s' at t = %g s: its force chatters, swinging "
           "by %g N (more than %g N) in alternating directions for %d steps; use a shorter time step (see "
           "hill_mj.check_time_step)", m->names + m->name_actuatoradr[i], d->time, fabs(change), limit,
           CHATTER_STEPS);
  fault(m, d, warned, message);
}

/* Once per time step, after MuJoCo integrated it (mj_step, rollout; not mj_forward). */
static void advance(const mjModel* m, mjData* d, int instance) {
  mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  /* MuJoCo's compiler takes one test step with contacts disabled, before hill_mj can install its
   * update; this cannot tell it from a model's first step if the model disables contacts itself. */
  const int compiling = state[0] == 0.0 && (m->opt.disableflags & mjDSBL_CONTACT);
  state[0] += 1.0;
  if (compiling) return;
  const int live = *slot != NULL && *slot == expected;
  for (int i = 0; i < m->nu; i++) {
    if (!is_hill(m, i)) continue;
    if (!live) dead(m, i);
    if (mode == IGNORE) continue;
    mjtNum* s = state + 1 + STRIDE * i;
    const mjtNum* act = d->act + m->actuator_actadr[i];
    const int n = m->actuator_actnum[i];
    /* Cheap tests first, no division: the state's sum is finite unless some entry is not; force and
     * changes are compared with F0 = P0 (alpha F) / alpha multiplied out. */
    mjtNum sum = act[0] + act[1]; /* n is 2, 3 or 4 (is_hill) */
    if (n > 2) sum += act[2];
    if (n > 3) sum += act[3];
    /* a report only where it can still say something: raising, or this muscle not warned about yet (its
     * message is formatted only then; a native model that chatters would otherwise format one every step) */
    const int report_due = mode == RAISE || s[3] == 0.0;
    if (!isfinite(sum) && report_due) not_finite(m, d, i, act, n, s + 3);
    const mjtNum* k = m->actuator_dynprm + i * mjNDYN;
    const mjtNum* g = m->actuator_gainprm + i * mjNGAIN;
    /* F0 = P0_gain / alpha; a nonlinear tendon's gain is -F (its force -F z), so alpha is taken as 1 there */
    const mjtNum P0_gain = k[1] * -g[0], alpha = nonlinear_tendon(m, i) ? 1.0 : k[4];
    const mjtNum force = -d->actuator_force[i];
    const mjtNum plateau = g[1];
    const mjtNum quick = (plateau > 1.0 ? plateau : 1.0) * BOUND_MARGIN + BOUND_SLACK; /* the bound without passive */
    if (plateau != 0.0 && force * alpha > quick * P0_gain && report_due) beyond_quick_bound(m, d, i, act, force, P0_gain / alpha, s + 3);
    const mjtNum change = force - s[0];
    s[2] = (fabs(change) * alpha > CHATTER_FRACTION * P0_gain && change * s[1] < 0.0) ? s[2] + 1.0 : 0.0;
    s[0] = force;
    s[1] = change;
    if (s[2] >= CHATTER_STEPS && report_due) chatter(m, d, i, change, CHATTER_FRACTION * P0_gain / alpha, s + 3);
  }
}

static int nstate(const mjModel* m, int instance) { return 1 + STRIDE * m->nu; }

static int init(const mjModel* m, mjData* d, int instance) { return 0; }

static void reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  memset(state, 0, sizeof(mjtNum) * (1 + STRIDE * m->nu));
}

static void compute(const mjModel* m, mjData* d, int instance, int capability) {}

/* register(name, mjp_registerPlugin, mju_error, &mjcb_act_dyn, report, tag, howto) -> slot */
static PyObject* register_plugin(PyObject* self, PyObject* args) {
  const char *n, *h;
  unsigned long long reg, err, cb, rep;
  if (!PyArg_ParseTuple(args, "sKKKKds", &n, &reg, &err, &cb, &rep, &tag, &h)) return NULL;
  snprintf(name, sizeof name, "%s", n);
  snprintf(howto, sizeof howto, "%s", h);
  error = (error_fn)(uintptr_t)err;
  slot = (mjfAct*)(uintptr_t)cb;
  report = (report_fn)(uintptr_t)rep;
  memset(&plugin, 0, sizeof plugin);
  plugin.name = name;
  plugin.capabilityflags = mjPLUGIN_PASSIVE;
  plugin.nstate = nstate;
  plugin.init = init;
  plugin.reset = reset;
  plugin.compute = compute;
  plugin.advance = advance;
  return PyLong_FromLong(((register_fn)(uintptr_t)reg)(&plugin));
}

static PyObject* set_expected(PyObject* self, PyObject* args) {
  unsigned long long f;
  if (!PyArg_ParseTuple(args, "K", &f)) return NULL;
  expected = (mjfAct)(uintptr_t)f;
  Py_RETURN_NONE;
}

static PyObject* set_mode(PyObject* self, PyObject* args) {
  if (!PyArg_ParseTuple(args, "i", &mode)) return NULL;
  Py_RETURN_NONE;
}

static PyObject* mujoco_version(PyObject* self, PyObject* args) { return PyLong_FromLong(mjVERSION_HEADER); }

static PyMethodDef methods[] = {
    {"mujoco_version", mujoco_version, METH_NOARGS, "the MuJoCo version the plugin was compiled against"},
    {"register", register_plugin, METH_VARARGS, "register(name, mjp_registerPlugin, mju_error, &mjcb_act_dyn, report, tag, howto) -> slot"},
    {"set_expected", set_expected, METH_VARARGS, "set_expected(address of hill_mj's update in mjcb_act_dyn, or 0)"},
    {"set_mode", set_mode, METH_VARARGS, "set_mode(0: ignore, 1: warn, 2: raise)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_plugin", "hill_mj's marker plugin (see hill_mj.engine.plugin).", -1, methods};

PyMODINIT_FUNC PyInit__plugin(void) { return PyModule_Create(&module); }
