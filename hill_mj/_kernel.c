/* The Hill muscle update compiled: the same arithmetic as hill_mj/actuator.py, for mjcb_control.
 *
 * hill_mj_control(m, d) finds every Hill muscle of the model by itself, each call, from the tags
 * in its actuators' dynprm (see hill_mj/model.py), so it keeps no state and needs no cache: it
 * may run from any thread, as mujoco.rollout does. For each muscle it reads the MTU length (heat
 * actuator's length, in L0), the CE shortening s and the activation A, and writes
 *
 *   ctrl[se]   = v_ce = b (q P0 - P) / (a + P),  P = max(alpha (L - L_ref + s), 0),
 *                (or the optional lengthening branch above q P0, see hill_mj/model.py),
 *                q = A exp(-(Lce/Lopt - 1)^2 / shape)  (q = A without a force-length relation)
 *   ctrl[heat] = dH/dt of the muscle's heat model.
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

#define SE_TAG 1938.01
#define HEAT_TAG 1938.02
#define HEAT_LINEAR 0.0
#define HEAT_VELOCITY_DEPENDENT 1.0
#define HEAT_UMBERGER 2.0

static mjfGeneric previous = NULL;  /* a compiled callback installed before ours, called first */

static mjtNum umberger(const mjtNum* hp, mjtNum v, mjtNum A, mjtNum lopt, mjtNum vmax) {
  const mjtNum r = hp[4], S = hp[5], to_model = hp[6];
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

static void update(const mjModel* m, mjData* d) {
  for (int i = 0; i + 1 < m->nu; i++) {
    const mjtNum* se = m->actuator_dynprm + i * mjNDYN;
    if (se[0] != SE_TAG || m->actuator_dyntype[i] != mjDYN_INTEGRATOR) continue;
    const int ih = i + 1;
    const mjtNum* hp = m->actuator_dynprm + ih * mjNDYN;
    if (hp[0] != HEAT_TAG) continue;
    const mjtNum P0 = se[1], a = se[2], b = se[3], alpha = se[4], l_ref = se[5], lce_ref = se[6];
    const mjtNum shape = se[8], lopt = se[9];
    const mjtNum s = d->act[m->actuator_actadr[i]];
    const mjtNum A = (se[7] != 0.0 && i > 0) ? d->act[m->actuator_actadr[i - 1]] : 1.0;
    mjtNum q = A;
    if (shape > 0.0) {
      const mjtNum x = (lce_ref - s) / lopt - 1.0;
      q = A * exp(-x * x / shape);
    }
    mjtNum P = alpha * (d->actuator_length[ih] - l_ref + s);
    if (P < 0.0) P = 0.0;
    const mjtNum qP0 = q * P0, ecc = hp[7], vcap = hp[8];
    mjtNum v;
    if (ecc > 0.0 && P > qP0) {  /* lengthening branch, towards the eccentric plateau ecc q P0 */
      const mjtNum den = ecc * qP0 - P;
      v = den > 0.0 ? b * (ecc - 1.0) * qP0 / (a + qP0) * (qP0 - P) / den : -vcap;
      if (v < -vcap) v = -vcap;
    } else {
      v = b * (qP0 - P) / (a + P);
    }
    d->ctrl[i] = v;
    const mjtNum h = hp[1], c = hp[2], code = hp[3];
    if (code == HEAT_LINEAR) {
      d->ctrl[ih] = A * h + c * v;
    } else if (code == HEAT_VELOCITY_DEPENDENT) {
      d->ctrl[ih] = A * h + c * (1.0 + hp[4] * (v > 0.0 ? v : 0.0)) * v;
    } else {
      d->ctrl[ih] = umberger(hp, v, A, lopt, b * P0 / a);
    }
    i = ih;  /* the heat actuator is done */
  }
}

/* The mjcb_control hill_mj installs: the previous compiled callback (if any), then the update. */
void hill_mj_control(const mjModel* m, mjData* d) {
  if (previous) previous(m, d);
  update(m, d);
}

/* The update alone, for hill_mj's Python dispatcher (which calls the user's Python callback). */
void hill_mj_update(const mjModel* m, mjData* d) { update(m, d); }

void hill_mj_set_previous(mjfGeneric f) { previous = f; }

int hill_mj_mujoco_version(void) { return mjVERSION_HEADER; }

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, "_kernel",
    "hill_mj's compiled Hill update; loaded with ctypes by hill_mj.fast.", -1, NULL,
};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&kernel_module); }
