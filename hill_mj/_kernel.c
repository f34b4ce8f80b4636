/* The Hill muscle update compiled: the same arithmetic as hill_mj/actuator.py, for mjcb_act_dyn.
 *
 * MuJoCo calls mjcb_act_dyn(m, d, i) for each actuator i with dyntype "user". hill_mj_act_dyn
 * recognises a Hill actuator by the tag in its dynprm (see hill_mj/model.py), so it keeps no
 * state and needs no cache: it may run from any thread, as mujoco.rollout does. For a Hill muscle
 * with act = [(A,) H, s] it reads the MTU length L, s, A and the excitation u, and writes
 *
 *   act_dot[A] = (u - A) / tau(u, A)    MuJoCo's own muscle activation dynamics (if A is there)
 *   act_dot[H] = dH/dt >= 0             the muscle's heat model
 *   act_dot[s] = v_ce = b (q P0 - P) / (a + P),  P = max(alpha (L - L_ref + s), 0)
 *                (or the optional lengthening branch above q P0, with its floor, see hill_mj/model.py),
 *                q = A exp(-(Lce/Lopt - 1)^2 / shape)  (q = A without a force-length relation).
 *
 * Any other user-dyntype actuator goes to the callback that was installed before hill_mj's.
 *
 * The operations are in the order of the Python reference so that both give the same bits
 * (compiled with -ffp-contract=off: no fused multiply-adds). Only struct fields are read; no
 * MuJoCo function is called, so the library needs no linking against libmujoco. The MuJoCo
 * version it was compiled against is hill_mj_mujoco_version(); the loader refuses a mismatch.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <mujoco/mujoco.h>

#define TAG 1938.04
#define HEAT_LINEAR 0.0
#define HEAT_VELOCITY_DEPENDENT 1.0
#define HEAT_UMBERGER 2.0
#define MIN_TAU 1e-15 /* mjMINVAL, as in MuJoCo's muscle dynamics */

static mjfAct previous = NULL; /* a compiled callback installed before ours, for other actuators */

static mjtNum clip01(mjtNum x) { return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x); }

static mjtNum umberger(const mjtNum* hp, mjtNum v, mjtNum A, mjtNum lopt, mjtNum vmax) {
  const mjtNum r = hp[3], S = hp[4], to_model = hp[5];
  const mjtNum vmax_opt = vmax / lopt;
  const mjtNum alpha_st = 100.0 / (vmax_opt / 2.5), alpha_ft = 153.0 / vmax_opt;
  const mjtNum maintenance = S * (128.0 * (1.0 - r) + 25.0);
  const mjtNum vn = v / lopt;
  mjtNum rate;
  if (vn >= 0.0) {
    mjtNum slow = alpha_st * vn;
    rate = pow(A, 0.6) * maintenance + S * A * A * ((slow < 100.0 ? slow : 100.0) * r + alpha_ft * vn * (1.0 - r));
  } else {
    rate = pow(A, 0.6) * maintenance + S * A * 4.0 * alpha_st * -vn;
  }
  return (rate > 1.0 ? rate : 1.0) * to_model;
}

static int is_hill(const mjModel* m, int i) {
  const int n = m->actuator_actnum[i];
  return m->actuator_dynprm[i * mjNDYN] == TAG && m->actuator_dyntype[i] == mjDYN_USER && (n == 2 || n == 3);
}

static void hill(const mjModel* m, mjData* d, int i) {
  const mjtNum* k = m->actuator_dynprm + i * mjNDYN;  /* TAG P0 a b alpha l_ref lce_ref 1/X shape lopt */
  const mjtNum* g = m->actuator_gainprm + i * mjNGAIN; /* -alpha F, ecc, vcap, tau_act, tau_deact, tau_y */
  const mjtNum* hp = m->actuator_biasprm + i * mjNBIAS + 3; /* h c code x1 x2 x3 */
  const mjtNum P0 = k[1], a = k[2], b = k[3], alpha = k[4], l_ref = k[5], lce_ref = k[6], inv_x = k[7];
  const mjtNum shape = k[8], lopt = k[9], ecc = g[1], vcap = g[2];
  const int first = m->actuator_actadr[i], n = m->actuator_actnum[i];
  const mjtNum* act = d->act + first;
  mjtNum* dot = d->act_dot + first;
  const mjtNum s = act[n - 1];
  mjtNum A = 1.0;
  if (n == 3) {
    const mjtNum u = clip01(d->ctrl[i]), Ac = clip01(act[0]), du = u - act[0];
    const mjtNum tau = du > 0.0 ? g[3] * (0.5 + 1.5 * Ac) : g[4] / (0.5 + 1.5 * Ac);
    dot[0] = du / (tau > MIN_TAU ? tau : MIN_TAU);
    A = Ac;
  }
  mjtNum q = A;
  if (shape > 0.0) {
    const mjtNum x = (lce_ref - s) / lopt - 1.0;
    q = A * exp(-x * x / shape);
  }
  mjtNum P = alpha * (d->actuator_length[i] * inv_x - l_ref + s);
  if (P < 0.0) P = 0.0;
  const mjtNum qP0 = q * P0;
  mjtNum v;
  if (ecc > 0.0 && P > qP0) { /* lengthening branch, towards the eccentric plateau ecc q P0 */
    const mjtNum lengthening = d->actuator_velocity[i] * inv_x;
    const mjtNum floor = -(lengthening > 0.0 ? lengthening : 0.0) - (P - qP0) / (alpha * g[5]);
    const mjtNum den = ecc * qP0 - P;
    v = den > 0.0 ? b * (ecc - 1.0) * qP0 / (a + qP0) * (qP0 - P) / den : floor;
    if (v < floor) v = floor;
    if (v < -vcap) v = -vcap;
  } else {
    v = b * (qP0 - P) / (a + P);
  }
  dot[n - 1] = v;
  const mjtNum h = hp[0], c = hp[1], code = hp[2];
  mjtNum heat;
  if (code == HEAT_LINEAR) {
    heat = A * (h + c * v);
  } else if (code == HEAT_VELOCITY_DEPENDENT) {
    heat = A * (h + c * (1.0 + hp[3] * (v > 0.0 ? v : 0.0)) * v);
  } else {
    heat = umberger(hp, v, A, lopt, b * P0 / a);
  }
  dot[n - 2] = heat > 0.0 ? heat : 0.0; /* no heat is absorbed */
}

/* The mjcb_act_dyn hill_mj installs. For n > 1 MuJoCo reads act_dot, not the return value. */
mjtNum hill_mj_act_dyn(const mjModel* m, const mjData* d, int i) {
  if (is_hill(m, i)) {
    hill(m, (mjData*)d, i); /* MuJoCo's documented contract for actdim > 1: write d->act_dot */
    return 0.0;
  }
  return previous ? previous(m, d, i) : 0.0;
}

/* One actuator, for hill_mj's Python dispatcher (returns 0 if i is not a Hill muscle). */
int hill_mj_act_dyn_one(const mjModel* m, mjData* d, int i) {
  if (!is_hill(m, i)) return 0;
  hill(m, d, i);
  return 1;
}

/* Every Hill muscle of the model at once (for tests and comparisons). */
void hill_mj_update(const mjModel* m, mjData* d) {
  for (int i = 0; i < m->nu; i++) {
    if (is_hill(m, i)) hill(m, d, i);
  }
}

void hill_mj_set_previous(mjfAct f) { previous = f; }

int hill_mj_mujoco_version(void) { return mjVERSION_HEADER; }

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, "_kernel",
    "hill_mj's compiled Hill update; loaded with ctypes by hill_mj.fast.", -1, NULL,
};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&kernel_module); }
