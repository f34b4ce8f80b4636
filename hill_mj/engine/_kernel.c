/* The Hill muscle update compiled: the same arithmetic as hill_mj/engine/actuator.py, for mjcb_act_dyn.
 *
 * MuJoCo calls mjcb_act_dyn(m, d, i) for each actuator i with dyntype "user". hill_mj_act_dyn
 * recognises a Hill actuator by the tag in its dynprm (see hill_mj/engine/model.py), so it keeps no
 * state and needs no cache: it may run from any thread, as mujoco.rollout does. For a Hill muscle
 * with act = [(A,) H, s] (a nonlinear tendon: [(A,) H, s, z], no bias) it reads the MTU length L, s, A and
 * the excitation u, and writes
 *
 *   act_dot[A] = (u - A) / tau(u, A)    MuJoCo's own muscle activation dynamics, or De Groote's (if A is there)
 *   act_dot[H] = dH/dt >= 0             the muscle's heat model
 *   act_dot[s] = v_ce  the velocity law of the muscle's curve family (hill_mj/physics/curves.py) at the
 *                current state (explicit), or (x - s)/dt with x the backward-Euler solution of the
 *                fibre-tendon loop over the step when the actuator has actearly (hill_mj/engine/actuator.py).
 *   act_dot[z] = (P_T(e + x) - z)/dt    a nonlinear tendon's force slot (hill_mj.engine.model.TENDON_CURVES)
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

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* OUT_OF_LINE: the code of the other curve families' solve, of heat models and of activation laws, so that the update
 * of the common muscle (MuJoCo's curves, the backward-Euler update) stays compact (a quarter of its former size); RARE:
 * that update's own fallback, also in a cold section. Only the layout changes: the arithmetic, and so every bit of the
 * results, is the same. */
#define OUT_OF_LINE __attribute__((noinline))
#define RARE __attribute__((noinline, cold))
#define TAG 1938.05
#define HEAT_LINEAR 0.0
#define HEAT_VELOCITY_DEPENDENT 1.0
#define HEAT_UMBERGER 2.0
#define HEAT_BHARGAVA 3.0
#define FAMILY_HILL 0.0
#define FAMILY_MUJOCO 1.0
#define FAMILY_DEGROOTE 2.0 /* hill_mj.physics.curves.FAMILY_CODES["degroote2016"] */
#define FAMILY_THELEN 3.0   /* hill_mj.physics.curves.FAMILY_CODES["thelen2003"] */
#define FAMILY_MILLARD 4.0  /* hill_mj.physics.curves.FAMILY_CODES["millard2012"] */
#define TENDON_MILLARD 3.0  /* hill_mj.engine.model.TENDON_MILLARD: biasprm[0:3] = (3, Lse0, e_T) */
/* hill_mj.physics.curves.MILLARD_*: OpenSim 4.6's fixed Millard curve properties, and hill_mj.physics.bezier's constants */
#define MI_FL_MIN_ACTIVE 0.4441
#define MI_FL_MAX_ACTIVE 1.8123
#define MI_FL_SHALLOW_SLOPE 0.8616
#define MI_FV_NEAR_C 0.25
#define MI_FV_ISO 5.0
#define MI_FV_NEAR_E 0.15
#define MI_FP_STRAIN_AT_ZERO 0.0
#define MI_FP_LOW_STIFFNESS 0.2
#define MI_FT_TOE_FORCE (2.0 / 3.0)
#define MI_FT_STIFFNESS_STRAIN 1.375
#define MI_C_FL (0.1 + 0.8 * 1.0)  /* hill_mj.physics.curves.millard_curviness of each curve's curviness */
#define MI_C_FV_C (0.1 + 0.8 * 0.6)
#define MI_C_FV_E (0.1 + 0.8 * 0.9)
#define MI_C_FP (0.1 + 0.8 * 0.75)
#define MI_C_FT (0.1 + 0.8 * 0.5)
#define BZ_ROOT_EPS 1.4901161193847656e-08 /* hill_mj.physics.bezier.ROOT_EPS */
#define BZ_U_TOL 1e-15                     /* hill_mj.physics.bezier.U_TOL */
#define BZ_NEWTON_U_TOL 1e-9               /* hill_mj.physics.bezier.NEWTON_U_TOL */
#define BZ_MAX_STEPS 60                    /* hill_mj.physics.bezier.MAX_STEPS */
#define THELEN_SPEED_LIMIT 1000.0 /* hill_mj.physics.curves.THELEN_SPEED_LIMIT, in vmax: the thelen2003 family's v_cap */
/* hill_mj.physics.curves.DEGROOTE_*: De Groote et al. 2016 as OpenSim's DeGrooteFregly2016Muscle has them */
#define DG_B11 0.8150671134243542
#define DG_B21 1.055033428970575
#define DG_B31 0.162384573599574
#define DG_B41 0.063303448465465
#define DG_B12 0.433004984392647
#define DG_B22 0.716775413397760
#define DG_B32 -0.029947116970696
#define DG_B42 0.200356847296188
#define DG_B13 0.1
#define DG_B23 1.0
#define DG_B33 0.353553390593274
#define DG_B43 0.0
#define DG_D1 -0.3211346127989808
#define DG_D2 -8.149
#define DG_D3 -0.374
#define DG_D4 0.8825327733249912
#define DG_KPE 4.0
#define DG_C1 0.2 /* hill_mj.physics.curves.DEGROOTE_C1, C2, C3: the tendon curve */
#define DG_C2 1.0
#define DG_C3 0.2
#define TENDON_EXPONENT_MAX 700.0 /* hill_mj.engine.actuator.TENDON_EXPONENT_MAX */
#define TENDON_THELEN 2.0 /* hill_mj.engine.model.TENDON_THELEN: biasprm[0:3] = (2, Lse0, e_T) */
#define TENDON_RIGID 4.0  /* hill_mj.engine.model.TENDON_RIGID: biasprm[0:3] = (4, Lse0, e_T), the tendon never stretches */
#define THELEN_E3 20.085536923187668 /* hill_mj.engine.actuator.THELEN_E3 = exp(3) */
#define DG_MIN_FIBER_LENGTH 0.2
#define DG_NEWTON_STEPS 60 /* hill_mj.physics.curves.DEGROOTE_NEWTON_STEPS */
#define DG_W_MAX 20.0      /* hill_mj.physics.curves.DEGROOTE_W_MAX */
#define ACTIVATION_EXACT 1.0  /* biasprm[9], hill_mj.engine.model.ACTIVATION_EXACT */
#define ACTIVATION_EXCITATION 2.0  /* biasprm[9], hill_mj.engine.model.ACTIVATION_EXCITATION: actdim 2, A = u */
#define MUJOCO_FIBER_DAMPING 0.0001 /* hill_mj.physics.curves.MUJOCO_FIBER_DAMPING */
#define SECANT_TRUST 0.02         /* hill_mj.engine.actuator.SECANT_TRUST */
#define FROZEN_FORCE_TOL 1e-4     /* hill_mj.engine.actuator.FROZEN_FORCE_TOL */
#define SECANT_TRUST_L0 1e-6      /* hill_mj.engine.actuator.SECANT_TRUST_L0 */
#define SECANT_STEPS 6            /* hill_mj.engine.actuator.SECANT_STEPS */
#define X_TOL 1e-11               /* hill_mj.engine.actuator.X_TOL_L0 */
#define MAX_ITERATIONS 60         /* hill_mj.engine.actuator.MAX_ITERATIONS */
#define MIN_TAU 1e-15 /* mjMINVAL, as in MuJoCo's muscle dynamics */
#define PENNATION_COT_MAX 0.10050378152592121 /* hill_mj.physics.pennation.PENNATION_COT_MAX: cot(acos(0.1)) */

static mjfAct previous = NULL; /* a compiled callback installed before ours, for other actuators */

static mjtNum clip01(mjtNum x) { return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x); }

/* hill_mj.engine.actuator.excitation: actuator i's excitation as MuJoCo's own muscle sees it, its ctrl (at its
 * ctrl address) clamped to its ctrlrange where it is ctrllimited (unless clamping is disabled), then to [0, 1]. */
static mjtNum excitation(const mjModel* m, const mjData* d, int i) {
#if mjVERSION_HEADER >= 4001000
  mjtNum u = d->ctrl[m->actuator_ctrladr[i]];
#else
  mjtNum u = d->ctrl[i];
#endif
  if (m->actuator_ctrllimited[i] && !(m->opt.disableflags & mjDSBL_CLAMPCTRL)) {
    const mjtNum lo = m->actuator_ctrlrange[2 * i], hi = m->actuator_ctrlrange[2 * i + 1];
    u = u < lo ? lo : (u > hi ? hi : u);
  }
  return clip01(u);
}

/* The constants of one muscle's velocity law (hill_mj.engine.actuator._build's `law`): the slots, then
 * hill_mj.engine.actuator.curve_constants. */
typedef struct {
  mjtNum family, P0, a, b, alpha, lce_ref, lopt, shape, ecc, vcap, tau_y, fpmax, lmin, lmax;
  mjtNum vmax, inv_lopt, inv_P0, fa, fc, i1, i3, y, inv_y;
  mjtNum width; /* the pennated fibre's thickness h = Lopt sin(alpha_opt), L0; 0: no pennation */
  mjtNum tendon, lse, kT; /* a nonlinear tendon (biasprm[0:3], hill_mj.engine.model.tendon_slots): code, Lse0, kT (Thelen's:
                           * e_T); 0: linear */
  /* the millard2012 family and Millard's tendon (hill_mj.engine.actuator.millard_constants): the damped model or not, the
   * knots (x, y, dy/dx) of the active force-length, force-velocity (or its inverse's), passive and tendon curves, and
   * the shortest fibre OpenSim lets shorten, Lopt; filled only for such a muscle */
  int damped;
  mjtNum fl[6][3], fv[5][3], fp[3][3], ft[3][3], shortest;
} Law;

/* ---- hill_mj.physics.bezier: quintic Bezier corner segments ---- */
static void bz_corner(const mjtNum* a, const mjtNum* b, mjtNum c, mjtNum seg[8]) {
  const mjtNum x0 = a[0], y0 = a[1], k0 = a[2], x1 = b[0], y1 = b[1], k1 = b[2];
  mjtNum xc;
  if ((k0 - k1 > 0.0 ? k0 - k1 : -(k0 - k1)) > BZ_ROOT_EPS) xc = (y1 - y0 - x1 * k1 + x0 * k0) / (k0 - k1);
  else xc = (x1 + x0) / 2.0;
  const mjtNum yc = (xc - x1) * k1 + y1;
  seg[0] = x0; seg[1] = x0 + c * (xc - x0); seg[2] = x1 + c * (xc - x1); seg[3] = x1;
  seg[4] = y0; seg[5] = y0 + c * (yc - y0); seg[6] = y1 + c * (yc - y1); seg[7] = y1;
}

static mjtNum bz_value(const mjtNum* p, mjtNum u) {
  const mjtNum w = 1.0 - u, u2 = u * u, w2 = w * w;
  return (p[0] * (w2 * w2 * w) + p[1] * (5.0 * w2 * w2 * u + 10.0 * w2 * w * u2) +
          p[2] * (10.0 * w2 * u2 * u + 5.0 * w * u2 * u2) + p[3] * (u2 * u2 * u));
}

static mjtNum bz_slope(const mjtNum* p, mjtNum u) {
  const mjtNum w = 1.0 - u, u2 = u * u, w2 = w * w;
  return 5.0 * (p[1] - p[0]) * (w2 * w2) + 30.0 * (p[2] - p[1]) * (w2 * u2) + 5.0 * (p[3] - p[2]) * (u2 * u2);
}

/* hill_mj.physics.bezier.root: the u in [0, 1] with a x(u) + b y(u) = c on seg. */
static mjtNum bz_root(const mjtNum seg[8], mjtNum a, mjtNum b, mjtNum c) {
  const mjtNum h0 = a * seg[0] + b * seg[4] - c;
  const mjtNum h1 = a * seg[3] + b * seg[7] - c;
  if (h0 >= 0.0) return 0.0;
  if (h1 <= 0.0) return 1.0;
  mjtNum lo = 0.0, hi = 1.0, u = h0 / (h0 - h1);
  for (int it = 0; it < BZ_MAX_STEPS; it++) { /* (a coordinate with a zero weight is not evaluated) */
    const mjtNum h = (a != 0.0 ? a * bz_value(seg, u) : 0.0) + (b != 0.0 ? b * bz_value(seg + 4, u) : 0.0) - c;
    if (h == 0.0) return u;
    if (h < 0.0) lo = u;
    else hi = u;
    const mjtNum dh = (a != 0.0 ? a * bz_slope(seg, u) : 0.0) + (b != 0.0 ? b * bz_slope(seg + 4, u) : 0.0);
    const mjtNum step = dh > 0.0 ? h / dh : 2.0;
    mjtNum nu = u - step;
    const int newton = lo < nu && nu < hi;
    if (!newton) nu = 0.5 * (lo + hi);
    mjtNum du = nu - u;
    u = nu;
    du = du > 0.0 ? du : -du;
    if (du <= BZ_U_TOL || (newton && du <= BZ_NEWTON_U_TOL)) break;
  }
  return u;
}

/* hill_mj.engine.actuator._millard_value: a Millard curve of n + 1 knots, every segment at curviness c, at x. */
static mjtNum millard_value(const mjtNum (*kn)[3], int n, mjtNum c, mjtNum x) {
  if (x < kn[0][0]) return kn[0][1] + kn[0][2] * (x - kn[0][0]);
  int i = 0;
  while (i < n && !(x < kn[i + 1][0])) i++;
  if (i == n && !(x == kn[n][0])) return kn[n][1] + kn[n][2] * (x - kn[n][0]);
  if (i == n) i = n - 1;
  mjtNum seg[8];
  bz_corner(kn[i], kn[i + 1], c, seg);
  return bz_value(seg + 4, bz_root(seg, 1.0, 0.0, x));
}

/* hill_mj.engine.actuator._millard_velocity: the damped model's V with q FV(V) + beta V = f. */
static mjtNum millard_velocity(mjtNum f, mjtNum q, mjtNum beta, const mjtNum (*fv)[3]) {
  if (q * fv[0][1] + beta * fv[0][0] - f >= 0.0) return (f - q * fv[0][1]) / beta;
  if (q * fv[4][1] + beta * fv[4][0] - f <= 0.0) return (f - q * fv[4][1]) / beta;
  int i = 0;
  while (i < 3 && q * fv[i + 1][1] + beta * fv[i + 1][0] - f < 0.0) i++;
  mjtNum seg[8];
  bz_corner(fv[i], fv[i + 1], i < 2 ? MI_C_FV_C : MI_C_FV_E, seg);
  return bz_value(seg, bz_root(seg, beta, q, f));
}

/* hill_mj.engine.actuator._millard_inverse_velocity: the undamped model's V = ForceVelocityInverseCurve(fv). */
static mjtNum millard_inverse_velocity(mjtNum value, const mjtNum (*fv)[3]) {
  if (value < fv[0][1]) return fv[0][0] + (value - fv[0][1]) / fv[0][2];
  if (!(value < fv[4][1])) return fv[4][0] + (value - fv[4][1]) / fv[4][2];
  int i = 0;
  while (i < 3 && !(value < fv[i + 1][1])) i++;
  mjtNum seg[8];
  bz_corner(fv[i], fv[i + 1], i < 2 ? MI_C_FV_C : MI_C_FV_E, seg);
  return bz_value(seg, bz_root(seg, 0.0, 1.0, value));
}

static void set3(mjtNum* k, mjtNum x, mjtNum y, mjtNum d) { k[0] = x; k[1] = y; k[2] = d; }

/* hill_mj.physics.curves.millard_tendon_knots */
static void millard_tendon_knots(mjtNum strain, mjtNum (*kn)[3]) {
  const mjtNum k_iso = MI_FT_STIFFNESS_STRAIN / strain, y_toe = MI_FT_TOE_FORCE;
  const mjtNum x_iso = 1.0 + strain;
  const mjtNum x_toe = (y_toe - 1.0) / k_iso + x_iso;
  const mjtNum x_foot = 1.0 + (x_toe - 1.0) / 10.0;
  const mjtNum y_mid = y_toe * 0.5;
  const mjtNum x_mid = (y_mid - 1.0) / k_iso + x_iso;
  const mjtNum k_mid = (y_mid - 0.0) / (x_mid - x_foot);
  const mjtNum x_ctrl = x_foot + 0.5 * (x_mid - x_foot);
  set3(kn[0], 1.0, 0.0, 0.0);
  set3(kn[1], x_ctrl, 0.0 + k_mid * (x_ctrl - x_foot), k_mid);
  set3(kn[2], x_toe, y_toe, k_iso);
}

/* hill_mj.engine.actuator.tendon_stress: the SE stress at SE stretch e + x, before the tension-only clip. */
static mjtNum tendon_stress(const Law* k, mjtNum stretch) {
  if (k->tendon == TENDON_MILLARD) return k->P0 * millard_value(k->ft, 2, MI_C_FT, 1.0 + stretch / k->lse);
  if (k->tendon == TENDON_THELEN) { /* Thelen's toe and line; kT holds e_T */
    const mjtNum strain = stretch / k->lse, e_T = k->kT;
    const mjtNum e_toe = 99.0 * e_T * THELEN_E3 / (166.0 * THELEN_E3 - 67.0);
    if (strain > e_toe) return k->P0 * (0.67 / (e_T - e_toe) * (strain - e_toe) + 0.33);
    if (strain > 0.0) return k->P0 * (0.33 / (THELEN_E3 - 1.0) * expm1(3.0 * strain / e_toe));
    return 0.0;
  }
  if (k->tendon != 0.0) {
    const mjtNum z = k->kT * ((1.0 + stretch / k->lse) - DG_C2);
    return z < TENDON_EXPONENT_MAX ? k->P0 * (DG_C1 * exp(z) - DG_C3) : INFINITY;
  }
  return k->alpha * stretch;
}

/* hill_mj.physics.pennation.fibre_geometry: the fibre length l_M of a fibre of thickness width > 0 whose length
 * along the tendon is projected, and cos(alpha) in *cos_out, the angle bounded at acos(0.1). */
static mjtNum fibre_geometry(mjtNum projected, mjtNum width, mjtNum* cos_out) {
  const mjtNum shortest = width * PENNATION_COT_MAX;
  const mjtNum lp = projected > shortest ? projected : shortest;
  const mjtNum lm = sqrt(lp * lp + width * width);
  *cos_out = lp / lm;
  return lm;
}

/* hill_mj.engine.actuator._fibre_length: l = l_M / Lopt of the fibre whose projection on the tendon is
 * projected, and cos(alpha) in *cos_out: pennated (width > 0) the fibre's own (fibre_geometry), else the
 * projection and cos = 1, by which the callers' P / cos and v / cos leave the unpennated values exact. */
static mjtNum fibre_length(const Law* k, mjtNum projected, mjtNum* cos_out) {
  if (k->width > 0.0) return fibre_geometry(projected, k->width, cos_out) * k->inv_lopt;
  *cos_out = 1.0;
  return projected * k->inv_lopt;
}

/* hill_mj.engine.actuator._mujoco_force_length, _mujoco_passive and _mujoco_velocity: MuJoCo's active and
 * passive force-length curves and the inverse of q FV(V) + beta V = f, in the same operation order. */
static mjtNum mujoco_force_length(mjtNum x, const Law* k) {
  if (x < k->lmin || x > k->lmax) return 0.0;
  mjtNum t;
  if (x <= k->fa) { t = (x - k->lmin) * k->i1; return 0.5 * t * t; }
  if (x <= 1.0) { t = (1.0 - x) * k->i1; return 1.0 - 0.5 * t * t; }
  if (x <= k->fc) { t = (x - 1.0) * k->i3; return 1.0 - 0.5 * t * t; }
  t = (k->lmax - x) * k->i3;
  return 0.5 * t * t;
}

static mjtNum mujoco_passive_slope(mjtNum x, const Law* k) {
  if (x <= 1.0) return 0.0;
  if (x <= k->fc) return (x - 1.0) * k->i3 * k->i3;
  return k->i3;
}

static mjtNum mujoco_passive(mjtNum x, const Law* k) {
  if (x <= 1.0) return 0.0;
  if (x <= k->fc) { const mjtNum t = (x - 1.0) * k->i3; return 0.5 * t * t; }
  return 0.5 + (x - k->fc) * k->i3;
}

static mjtNum mujoco_velocity(mjtNum f, mjtNum q, const Law* k, mjtNum beta) {
  const mjtNum fvmax = k->ecc, y = k->y;
  if (f <= -beta) return f / beta;
  if (f <= q) {
    if (q <= 0.0) return f / beta;
    const mjtNum rhs = f + beta;
    return 2.0 * rhs / (beta + sqrt(beta * beta + 4.0 * q * rhs)) - 1.0;
  }
  const mjtNum top = q * fvmax + beta * y;
  if (f <= top) {
    const mjtNum rhs = top - f;
    return y - 2.0 * rhs / (beta + sqrt(beta * beta + 4.0 * (q * k->inv_y) * rhs));
  }
  return (f - q * fvmax) / beta;
}

/* hill_mj.engine.actuator._mujoco_force_velocity: MuJoCo's force-velocity curve at V (mju_muscleGain's FV), y = fvmax - 1. */
static mjtNum mujoco_force_velocity(mjtNum V, mjtNum fvmax, mjtNum y) {
  if (V <= -1.0) return 0.0;
  if (V <= 0.0) return (V + 1.0) * (V + 1.0);
  if (V <= y) return fvmax - (y - V) * (y - V) / y;
  return fvmax;
}

/* hill_mj.engine.actuator._degroote_force_length: De Groote's active force-length curve, 1/width given. */
static mjtNum degroote_force_length(mjtNum x, mjtNum inv_width) {
  const mjtNum y = (x - 1.0) * inv_width + 1.0;
  const mjtNum t1 = (y - DG_B21) / (DG_B31 + DG_B41 * y);
  const mjtNum t2 = (y - DG_B22) / (DG_B32 + DG_B42 * y);
  const mjtNum t3 = (y - DG_B23) / (DG_B33 + DG_B43 * y);
  return DG_B11 * exp(-0.5 * t1 * t1) + DG_B12 * exp(-0.5 * t2 * t2) + DG_B13 * exp(-0.5 * t3 * t3);
}

/* hill_mj.engine.actuator._degroote_velocity: V with q FV(V) + beta V = f, c2 = beta / |d2|. */
static mjtNum degroote_velocity(mjtNum f, mjtNum q, mjtNum c2) {
  const mjtNum c1 = q * -DG_D1;
  const mjtNum R = f - q * DG_D4 - c2 * DG_D3;
  const mjtNum a = R > 0.0 ? R : -R;
  mjtNum w;
  if (c2 == 0.0) {
    if (c1 == 0.0) return f > 0.0 ? INFINITY : (f < 0.0 ? -INFINITY : 0.0);
    w = a / c1;
  } else if (c1 == 0.0) {
    w = asinh(a / c2);
  } else {
    w = a / c1;
    const mjtNum w2 = asinh(a / c2);
    if (w2 < w) w = w2;
    int newton = 1;
    if (w > DG_W_MAX) {
      newton = c1 * DG_W_MAX + c2 * sinh(DG_W_MAX) >= a;
      w = DG_W_MAX;
    }
    if (newton) {
      for (int it = 0; it < DG_NEWTON_STEPS; it++) {
        const mjtNum step = (c1 * w + c2 * sinh(w) - a) / (c1 + c2 * cosh(w));
        w = w - step;
        if (step <= 1e-15 * w) break;
      }
    }
  }
  if (w > DG_W_MAX) w = DG_W_MAX;
  if (R < 0.0) w = -w;
  return (sinh(w) + DG_D3) / -DG_D2;
}

/* hill_mj.physics.curves.thelen_velocity_scaled: OpenSim's calcdlceN, V at active force f with q = a FL,
 * c = 0.25 + 0.75 a, 1/Af, k = (2 + 2/Af)/(Flen - 1), Flen and top = t Flen. */
static mjtNum thelen_velocity(mjtNum f, mjtNum q, mjtNum c, mjtNum inv_af, mjtNum k, mjtNum flen, mjtNum top) {
  if (q <= 0.0) return f > 0.0 ? INFINITY : (f < 0.0 ? -INFINITY : 0.0);
  const mjtNum edge = top * q;
  if (0.0 < f && f < edge) {
    if (f <= q) return c * (f - q) / (q + f * inv_af);
    return c * (f - q) / (k * (q * flen - f));
  }
  if (f <= 0.0) return c * (1.0 + inv_af) / q * f - c;
  const mjtNum w = k * (flen - top); /* the tangent at t q Flen, q divided out last (hill_mj.physics.curves) */
  return c * (top - 1.0) / w + c * (1.0 + (top - 1.0) / (flen - top)) / w * (f - edge) / q;
}

/* ---- Umberger 2003 with OpenSim's options: hill_mj.engine.actuator.fibre_state and umberger_heat ---- */
#define UMBERGER_FIBER_LENGTH 1    /* hill_mj.physics.energetics.UMBERGER_OPTIONS, the bits of biasprm[3] */
#define UMBERGER_RECRUITMENT 2
#define UMBERGER_FORBID_NEGATIVE 4
#define UMBERGER_MINIMUM 8
#define UMBERGER_NEGATIVE_WORK 16

/* The fibre at CE shortening x: out[0] = l = Lce/Lopt, out[1] = F_iso(l), out[2] = the CE stress >= 0. */
static OUT_OF_LINE void fibre_state(const Law* k, mjtNum e, mjtNum x, mjtNum out[3], mjtNum stress, int given) {
  mjtNum P = given ? stress : tendon_stress(k, e + x); /* given: a rigid tendon's stress (rigid_stress) */
  if (P < 0.0) P = 0.0;
  mjtNum length, fl = 1.0;
  if (k->family == FAMILY_MILLARD) {
    mjtNum cosa; /* the fibre's length and stress, F_M = P / cos (hill_mj.physics.pennation) */
    length = fibre_length(k, k->lce_ref - x, &cosa);
    P = P / cosa;
    fl = millard_value(k->fl, 5, MI_C_FL, length);
    P = P - k->P0 * millard_value(k->fp, 2, MI_C_FP, length);
  } else if (k->family == FAMILY_MUJOCO) {
    length = (k->lce_ref - x) * k->inv_lopt + k->shape; /* shape: the curves' length_offset */
    fl = mujoco_force_length(length, k);
    P = P - k->P0 * k->fpmax * mujoco_passive(length, k);
  } else if (k->family == FAMILY_DEGROOTE) {
    mjtNum cosa; /* the fibre's length and stress, F_M = P / cos (hill_mj.physics.pennation) */
    length = fibre_length(k, k->lce_ref - x, &cosa);
    P = P / cosa;
    fl = degroote_force_length(length, k->i3);
    P = P - k->P0 * ((exp(k->fa * (length - 1.0)) - k->fc) * k->i1);
  } else if (k->family == FAMILY_THELEN) {
    mjtNum cosa; /* the fibre's length and stress, F_M = P / cos (hill_mj.physics.pennation) */
    length = fibre_length(k, k->lce_ref - x, &cosa);
    P = P / cosa;
    const mjtNum xx = length - 1.0;
    fl = exp(-xx * xx / k->shape);
    if (length > 1.0) P = P - k->P0 * ((exp(k->fa * xx) - 1.0) * k->fc);
  } else {
    length = (k->lce_ref - x) / k->lopt;
    if (k->shape > 0.0) {
      const mjtNum xx = length - 1.0;
      fl = exp(-xx * xx / k->shape);
    }
    if (k->fpmax > 0.0) P = P - k->P0 * k->fpmax * mujoco_passive((k->lce_ref - x) * k->inv_lopt, k);
  }
  out[0] = length;
  out[1] = fl;
  out[2] = P > 0.0 ? P : 0.0;
}

/* dH/dt of Umberger et al. 2003 with OpenSim's options (hill_mj.physics.energetics.umberger_heat_rate_W_kg):
 * hp = biasprm + 3 = (options, 0, code, r, S, density/1000), v the CE shortening velocity (L0/s),
 * a the activation, u the excitation, f = fibre_state, lopt and vmax (L0/s). */
static OUT_OF_LINE mjtNum umberger(const mjtNum* hp, mjtNum v, mjtNum a, mjtNum u, const mjtNum f[3], mjtNum lopt,
                                   mjtNum vmax) {
  const int options = (int)hp[0];
  const mjtNum S = hp[4], to_model = hp[5];
  mjtNum r = hp[3];
  const mjtNum vmax_opt = vmax / lopt;
  const mjtNum alpha_st = 100.0 / (vmax_opt / 2.5), alpha_ft = 153.0 / vmax_opt;
  const mjtNum A = u > a ? u : (u + a) * 0.5;
  if (options & UMBERGER_RECRUITMENT) { /* Bhargava et al. 2004: slow fibres recruited first */
    if (u == 0.0) {
      r = 1.0;
    } else {
      const mjtNum slow = r * sin(0.5 * M_PI * u);
      r = slow / (slow + (1.0 - r) * (1.0 - cos(0.5 * M_PI * u)));
    }
  }
  mjtNum am0 = 128.0 * (1.0 - r) + 25.0;
  const int stretched = (options & UMBERGER_FIBER_LENGTH) && f[0] > 1.0;
  if (stretched) am0 = am0 * (0.4 + 0.6 * f[1]);
  const mjtNum am = pow(A, 0.6) * (S * am0);
  const mjtNum vn = v / lopt;
  mjtNum sh;
  if (vn >= 0.0) {
    const mjtNum slow = alpha_st * vn;
    sh = S * A * A * ((slow < 100.0 ? slow : 100.0) * r + alpha_ft * vn * (1.0 - r));
  } else {
    sh = S * A * ((options & UMBERGER_NEGATIVE_WORK) ? 4.0 : 0.3) * alpha_st * -vn;
  }
  if (stretched) sh = sh * f[1];
  if (options & UMBERGER_FORBID_NEGATIVE) { /* heat + CE work >= 0 */
    const mjtNum w = (vn >= 0.0 || (options & UMBERGER_NEGATIVE_WORK)) ? f[2] * v / to_model : 0.0;
    const mjtNum total = am + sh + w;
    if (total < 0.0) sh = sh - total;
  }
  mjtNum rate = am + sh;
  if ((options & UMBERGER_MINIMUM) && rate < 1.0) rate = 1.0;
  return rate * to_model;
}

/* ---- Bhargava 2004 as OpenSim's probe: hill_mj.engine.actuator.passive_stress and bhargava_heat ---- */
#define BHARGAVA_ACTIVATION 1      /* hill_mj.physics.energetics.BHARGAVA_OPTIONS, the bits of biasprm[3] */
#define BHARGAVA_MAINTENANCE 2
#define BHARGAVA_SHORTENING 4
#define BHARGAVA_FORCE_DEPENDENT 8
#define BHARGAVA_NEGATIVE_WORK 16
#define BHARGAVA_FORBID_NEGATIVE 32
#define BHARGAVA_MINIMUM 64
#define BHARGAVA_RATES (BHARGAVA_ACTIVATION | BHARGAVA_MAINTENANCE | BHARGAVA_SHORTENING)

/* The passive element's stress at CE shortening x and fibre_state's l there: the term fibre_state
 * subtracts (0 without one), hill_mj.engine.actuator.passive_stress. */
static OUT_OF_LINE mjtNum passive_stress(const Law* k, mjtNum x, mjtNum length) {
  if (k->family == FAMILY_MILLARD) return k->P0 * millard_value(k->fp, 2, MI_C_FP, length);
  if (k->family == FAMILY_MUJOCO) return k->P0 * k->fpmax * mujoco_passive(length, k);
  if (k->family == FAMILY_DEGROOTE) return k->P0 * ((exp(k->fa * (length - 1.0)) - k->fc) * k->i1);
  if (k->family == FAMILY_THELEN) return length > 1.0 ? k->P0 * ((exp(k->fa * (length - 1.0)) - 1.0) * k->fc) : 0.0;
  if (k->family == FAMILY_HILL && k->fpmax > 0.0) return k->P0 * k->fpmax * mujoco_passive((k->lce_ref - x) * k->inv_lopt, k);
  return 0.0;
}

/* dH/dt of Bhargava et al. 2004 as OpenSim's probe (hill_mj.physics.energetics.bhargava_heat_rate_W_kg):
 * hp = biasprm + 3 = (options, r, code, effort factor, 0, density/1000), v the CE shortening velocity
 * (L0/s), a_in the activation, u_in the excitation, f = fibre_state, passive = passive_stress, P0. */
static OUT_OF_LINE mjtNum bhargava(const mjtNum* hp, mjtNum v, mjtNum a_in, mjtNum u_in, const mjtNum f[3],
                                   mjtNum passive, mjtNum P0) {
  const int options = (int)hp[0];
  const mjtNum r = hp[1], effort = hp[3], to_model = hp[5], length = f[0];
  const mjtNum u = effort * u_in, a = effort * a_in, stress = effort * f[2]; /* muscle_effort_scaling_factor */
  const mjtNum slow = r * sin(0.5 * M_PI * u);
  const mjtNum fast = (1.0 - r) * (1.0 - cos(0.5 * M_PI * u));
  const mjtNum adot = 40.0 * slow + 133.0 * fast;
  mjtNum g; /* OpenSim's default fibre-length dependence of the maintenance heat */
  if (length < 0.5) g = 0.5;
  else if (length < 1.0) g = 0.5 + (length - 0.5);
  else if (length < 1.5) g = 1.0 + -2.0 * (length - 1.0);
  else g = 0.0;
  const mjtNum mdot = g * (74.0 * slow + 111.0 * fast);
  const mjtNum total = stress + passive;
  mjtNum alpha;
  if (v >= 0.0) alpha = (options & BHARGAVA_FORCE_DEPENDENT) ? 0.16 * (a * f[1] * P0) + 0.18 * total : 0.25 * total;
  else alpha = (options & BHARGAVA_FORCE_DEPENDENT) ? 0.157 * total : 0.0;
  mjtNum sdot = alpha * v / to_model;
  if (options & BHARGAVA_FORBID_NEGATIVE) { /* heat + CE work >= 0 */
    const mjtNum w = (v >= 0.0 || (options & BHARGAVA_NEGATIVE_WORK)) ? stress * v / to_model : 0.0;
    const mjtNum energy = adot + mdot + sdot + w;
    if (energy < 0.0) sdot = sdot - energy;
  }
  mjtNum rate;
  if ((options & BHARGAVA_RATES) == BHARGAVA_RATES) {
    rate = adot + mdot + sdot;
    if ((options & BHARGAVA_MINIMUM) && rate < 1.0) rate = 1.0;
  } else {
    rate = 0.0;
    if (options & BHARGAVA_ACTIVATION) rate = rate + adot;
    if (options & BHARGAVA_MAINTENANCE) rate = rate + mdot;
    if (options & BHARGAVA_SHORTENING) rate = rate + sdot;
  }
  return rate * to_model;
}

/* hill_mj.engine.actuator.ce_velocity: the CE shortening velocity at CE shortening x. */
static mjtNum ce_velocity(const Law* k, mjtNum e, mjtNum lengthening, mjtNum x, mjtNum A) {
  mjtNum P = tendon_stress(k, e + x);
  if (P < 0.0) P = 0.0;
  mjtNum v;
  if (k->family == FAMILY_MILLARD) { /* tau_y, lmin: minimum activation, beta (hill_mj.engine.actuator.ce_velocity) */
    mjtNum cosa;
    const mjtNum xl = fibre_length(k, k->lce_ref - x, &cosa);
    const mjtNum Am = A > k->tau_y ? A : k->tau_y; /* OpenSim's clampActivation */
    const mjtNum q = Am * millard_value(k->fl, 5, MI_C_FL, xl);
    const mjtNum f = P / cosa * k->inv_P0 - millard_value(k->fp, 2, MI_C_FP, xl);
    mjtNum V = k->damped ? millard_velocity(f, q, k->lmin, k->fv) : millard_inverse_velocity(f / q, k->fv);
    if (xl <= k->shortest && V <= 0.0) V = 0.0; /* OpenSim's isFiberStateClamped */
    v = -V * k->vmax / cosa;
  } else if (k->family == FAMILY_MUJOCO) {
    const mjtNum xl = (k->lce_ref - x) * k->inv_lopt + k->shape; /* shape: the curves' length_offset */
    const mjtNum q = A * mujoco_force_length(xl, k);
    const mjtNum f = P * k->inv_P0 - k->fpmax * mujoco_passive(xl, k);
    v = -mujoco_velocity(f, q, k, MUJOCO_FIBER_DAMPING) * k->vmax;
  } else if (k->family == FAMILY_DEGROOTE) { /* fa, fc, i1, i3, y: kPE/e0, offset, 1/(e^kPE - offset), 1/w, beta/|d2| */
    mjtNum cosa; /* the fibre's law at l_M, F_M = P / cos, v = v_M / cos (hill_mj.physics.pennation) */
    const mjtNum xl = fibre_length(k, k->lce_ref - x, &cosa);
    const mjtNum q = A * degroote_force_length(xl, k->i3);
    const mjtNum f = P / cosa * k->inv_P0 - (exp(k->fa * (xl - 1.0)) - k->fc) * k->i1;
    v = -degroote_velocity(f, q, k->y) * k->vmax / cosa;
  } else if (k->family == FAMILY_THELEN) { /* ecc, tau_y, lmax: Flen, t, minimum activation; fa, fc, i1, i3, y: kPE/e0, 1/(e^kPE - 1), 1/Af, k, t Flen */
    const mjtNum Am = A > k->lmax ? A : k->lmax; /* OpenSim's activation floor */
    mjtNum cosa; /* the fibre's law at l_M, F_M = P / cos, v = v_M / cos (hill_mj.physics.pennation) */
    const mjtNum xl = fibre_length(k, k->lce_ref - x, &cosa);
    const mjtNum xx = xl - 1.0;
    const mjtNum q = Am * exp(-xx * xx / k->shape);
    const mjtNum f = P / cosa * k->inv_P0 - (xl > 1.0 ? (exp(k->fa * xx) - 1.0) * k->fc : 0.0);
    v = -thelen_velocity(f, q, 0.25 + 0.75 * Am, k->i1, k->i3, k->ecc, k->y) * k->vmax / cosa;
  } else {
    mjtNum q = A;
    if (k->shape > 0.0) {
      const mjtNum xx = (k->lce_ref - x) / k->lopt - 1.0;
      q = A * exp(-xx * xx / k->shape);
    }
    if (k->fpmax > 0.0) P = P - k->P0 * k->fpmax * mujoco_passive((k->lce_ref - x) * k->inv_lopt, k);
    const mjtNum qP0 = q * k->P0;
    if (k->ecc > 0.0 && P > qP0) { /* lengthening branch, towards the eccentric plateau ecc q P0 */
      const mjtNum floor = -(lengthening > 0.0 ? lengthening : 0.0) - (P - qP0) / (k->alpha * k->tau_y);
      const mjtNum den = k->ecc * qP0 - P;
      v = den > 0.0 ? k->b * (k->ecc - 1.0) * qP0 / (k->a + qP0) * (qP0 - P) / den : floor;
      if (v < floor) v = floor;
    } else if (P < 0.0) { /* the passive element pulls harder than the SE: the CE recoils */
      const mjtNum ceiling = (lengthening < 0.0 ? -lengthening : 0.0) - P / (k->alpha * k->tau_y);
      v = k->b * qP0 / k->a;
      if (v < ceiling) v = ceiling;
    } else {
      v = k->b * (qP0 - P) / (k->a + P);
    }
  }
  if (k->vcap > 0.0) {
    if (v < -k->vcap) v = -k->vcap;
    else if (v > k->vcap) v = k->vcap;
  }
  return v;
}

/* hill_mj.engine.actuator._illinois: the root of x - s - dt v(x) between lo and hi. */
static mjtNum illinois(const Law* k, mjtNum e, mjtNum lengthening, mjtNum s, mjtNum A, mjtNum dt, mjtNum lo,
                       mjtNum f_lo, mjtNum hi, mjtNum f_hi) {
  mjtNum x = hi;
  for (int it = 0; it < MAX_ITERATIONS; it++) {
    x = hi - f_hi * (hi - lo) / (f_hi - f_lo);
    const mjtNum f_x = x - s - dt * ce_velocity(k, e, lengthening, x, A);
    const mjtNum change = x - hi;
    if ((f_x > 0.0 ? f_x : -f_x) <= X_TOL || (change > 0.0 ? change : -change) <= X_TOL) break;
    if ((f_x > 0.0) != (f_hi > 0.0)) {
      lo = hi;
      f_lo = f_hi;
    } else {
      f_lo = 0.5 * f_lo;
    }
    hi = x;
    f_hi = f_x;
  }
  return x;
}

/* hill_mj.engine.actuator._mujoco_frozen_root: G(x_lengths), the backward-Euler root with FL held there and FP
 * on its tangent there; fz = (P_s/P0, k). */
static mjtNum mujoco_frozen_root(const Law* k, const mjtNum fz[2], mjtNum s, mjtNum x_lengths, mjtNum A, mjtNum dt,
                                 mjtNum* at) {
  const mjtNum xl = (k->lce_ref - x_lengths) * k->inv_lopt + k->shape;
  const mjtNum fl_unit = mujoco_force_length(xl, k), fp_unit = mujoco_passive(xl, k);
  const mjtNum fp_slope = mujoco_passive_slope(xl, k);
  if (at) { /* the length factors at x_lengths, for the caller's error estimate */
    at[0] = fl_unit;
    at[1] = fp_unit;
    at[2] = fp_slope;
  }
  const mjtNum q = A * fl_unit;
  const mjtNum fp = k->fpmax * fp_unit;
  const mjtNum slope = k->fpmax * fp_slope * k->inv_lopt;
  const mjtNum rest = fp + slope * (x_lengths - s);
  const mjtNum stiffness = slope * dt * k->vmax;
  mjtNum V = mujoco_velocity(fz[0] - rest, q, k, MUJOCO_FIBER_DAMPING + fz[1] + stiffness);
  if (fz[0] - fz[1] * V < 0.0) V = mujoco_velocity(-rest, q, k, MUJOCO_FIBER_DAMPING + stiffness);
  mjtNum v = -V * k->vmax;
  if (v < -k->vcap) v = -k->vcap;
  else if (v > k->vcap) v = k->vcap;
  return s + dt * v;
}

/* hill_mj.engine.actuator.stop_at_shortest: the step's end x, the fibre stopped at its shortest. */
static mjtNum stop_at_shortest(const Law* k, mjtNum s, mjtNum x) {
  mjtNum shortest;
  if (k->family == FAMILY_MILLARD) { /* Millard's own shortest fibre (millard_build) */
    const mjtNum lm = k->shortest * k->lopt;
    shortest = k->lce_ref - sqrt(lm * lm - k->width * k->width);
    return x > shortest ? shortest : x; /* a fibre set shorter is raised there (OpenSim's clampFiberLength) */
  }
  shortest = k->lce_ref - k->width * PENNATION_COT_MAX;
  if (x > shortest && x > s) return shortest > s ? shortest : s;
  return x;
}

/* hill_mj.engine.actuator.shortest_projection: the shortest fibre's length along the tendon, L0. */
static mjtNum shortest_projection(const Law* k) {
  if (k->family == FAMILY_MILLARD) {
    const mjtNum lm = k->shortest * k->lopt;
    return sqrt(lm * lm - k->width * k->width);
  }
  return k->width * PENNATION_COT_MAX;
}

/* hill_mj.engine.actuator._thelen_force_velocity: Thelen's FV at V, the inverse of thelen_velocity. */
static mjtNum thelen_force_velocity(mjtNum V, mjtNum c, mjtNum inv_af, mjtNum k, mjtNum flen, mjtNum top) {
  if (V < -c) return (V + c) / (c * (1.0 + inv_af));
  if (V <= 0.0) return (c + V) / (c - V * inv_af);
  const mjtNum w = k * (flen - top);
  const mjtNum V_t = c * (top - 1.0) / w;
  if (V <= V_t) return (c + k * flen * V) / (c + k * V);
  return top + (V - V_t) / (c / w + c * (top - 1.0) / (w * (flen - top)));
}

/* hill_mj.engine.actuator._millard_force_velocity: Millard's ForceVelocityCurve at V. */
static mjtNum millard_force_velocity(const mjtNum (*fv)[3], mjtNum V) {
  if (V < fv[0][0]) return fv[0][1] + fv[0][2] * (V - fv[0][0]);
  if (!(V < fv[4][0])) return fv[4][1] + fv[4][2] * (V - fv[4][0]);
  int i = 0;
  while (i < 3 && !(V < fv[i + 1][0])) i++;
  mjtNum seg[8];
  bz_corner(fv[i], fv[i + 1], i < 2 ? MI_C_FV_C : MI_C_FV_E, seg);
  return bz_value(seg + 4, bz_root(seg, 1.0, 0.0, V));
}

/* hill_mj.engine.actuator.rigid_stress: a rigid tendon's stress, the fibre's force along the tendon with its
 * projection lce_ref + e moving with the MTU (lengthening, L0/s); tension only, 0 where the tendon is slack (for MuJoCo's
 * curves, MuJoCo's own muscle on the fibre, without the compliant update's fibre damping). */
static OUT_OF_LINE mjtNum rigid_stress(const Law* k, mjtNum e, mjtNum lengthening, mjtNum A) {
  const mjtNum projected = k->lce_ref + e;
  if (projected <= shortest_projection(k)) return 0.0;
  mjtNum cosa;
  const mjtNum xl = fibre_length(k, projected, &cosa);
  const mjtNum vm = lengthening * cosa; /* capped as every velocity law is (the health check's bound) */
  const mjtNum V = (vm > k->vcap ? k->vcap : (vm < -k->vcap ? -k->vcap : vm)) / k->vmax;
  mjtNum f;
  if (k->family == FAMILY_MILLARD) {
    const mjtNum Am = A > k->tau_y ? A : k->tau_y;
    f = Am * millard_value(k->fl, 5, MI_C_FL, xl) * millard_force_velocity(k->fv, V) +
        millard_value(k->fp, 2, MI_C_FP, xl) + k->lmin * V;
  } else if (k->family == FAMILY_MUJOCO) { /* shape: the curves' length_offset; ecc: fvmax; MuJoCo's muscle, no damping */
    const mjtNum xm = xl + k->shape;
    f = A * mujoco_force_length(xm, k) * mujoco_force_velocity(V, k->ecc, k->y) + k->fpmax * mujoco_passive(xm, k);
  } else if (k->family == FAMILY_THELEN) {
    const mjtNum Am = A > k->lmax ? A : k->lmax;
    const mjtNum xx = xl - 1.0;
    f = Am * exp(-xx * xx / k->shape) * thelen_force_velocity(V, 0.25 + 0.75 * Am, k->i1, k->i3, k->ecc, k->y) +
        (xl > 1.0 ? (exp(k->fa * xx) - 1.0) * k->fc : 0.0);
  } else {
    f = A * degroote_force_length(xl, k->i3) * (DG_D1 * asinh(DG_D2 * V + DG_D3) + DG_D4) +
        (exp(k->fa * (xl - 1.0)) - k->fc) * k->i1 + k->lmax * V;
  }
  const mjtNum P = k->P0 * f * cosa;
  return P > 0.0 ? P : 0.0;
}

/* The bracketed search of hill_mj.engine.actuator.solve_backward_euler (Illinois): other families, and MuJoCo's curves
 * where G does not contract. */
static OUT_OF_LINE mjtNum solve_bracketed(const Law* k, mjtNum e, mjtNum lengthening, mjtNum s, mjtNum A, mjtNum dt) {
  const mjtNum v0 = ce_velocity(k, e, lengthening, s, A);
  if (v0 == 0.0) return s;
  mjtNum lo = s, f_lo = -dt * v0;
  mjtNum hi = s + dt * v0;
  mjtNum f_hi = hi - s - dt * ce_velocity(k, e, lengthening, hi, A);
  if (f_hi == 0.0) return hi;
  if ((f_hi > 0.0) == (f_lo > 0.0)) {
    const mjtNum span = dt * (k->vcap > 0.0 ? k->vcap : fabs(v0));
    lo = s - span;
    hi = s + span;
    f_lo = lo - s - dt * ce_velocity(k, e, lengthening, lo, A);
    f_hi = hi - s - dt * ce_velocity(k, e, lengthening, hi, A);
    if ((f_hi > 0.0) == (f_lo > 0.0)) return s + dt * v0;
  }
  return illinois(k, e, lengthening, s, A, dt, lo, f_lo, hi, f_hi);
}

/* The secant steps of hill_mj.engine.actuator.solve_backward_euler for MuJoCo's curves where G(xg) = x0 failed its check
 * (6 % of MyoTorso's muscle-steps); *found = 0: G does not contract, the bracketed search decides. */
static RARE mjtNum mujoco_secant(const Law* k, const mjtNum fz[2], mjtNum s, mjtNum A, mjtNum dt, mjtNum xg,
                                  mjtNum x0, int* found) {
  const mjtNum x1 = mujoco_frozen_root(k, fz, s, x0, A, dt, NULL);
  const mjtNum stiffness_P0 = k->alpha / k->P0;
  mjtNum xa = xg, ha = x0 - xg, xb = x0, hb = x1 - x0;
  *found = 1;
  for (int it = 0; it < SECANT_STEPS; it++) {
    const mjtNum a_a = ha > 0.0 ? ha : -ha, a_b = hb > 0.0 ? hb : -hb;
    if (a_b <= X_TOL) return xb + hb;
    if (!(2.0 * a_b < a_a)) break;
    if (10.0 * stiffness_P0 * a_b * a_b <= FROZEN_FORCE_TOL * (a_a - a_b)) return xb + hb; /* G(xb): close enough */
    const mjtNum xc = xb - hb * (xb - xa) / (hb - ha);
    if (a_b < SECANT_TRUST * a_a && a_b <= SECANT_TRUST_L0) return xc;
    const mjtNum hc = mujoco_frozen_root(k, fz, s, xc, A, dt, NULL) - xc;
    xa = xb;
    ha = hb;
    xb = xc;
    hb = hc;
  }
  *found = 0;
  return 0.0;
}

/* hill_mj.engine.actuator.solve_backward_euler: the root x of x - s - dt v(x). */
static mjtNum solve_backward_euler(const Law* k, mjtNum e, mjtNum lengthening, mjtNum s, mjtNum A, mjtNum dt) {
  if (k->family == FAMILY_MUJOCO) {
    const mjtNum fz[2] = {k->alpha * (e + s) * k->inv_P0, k->alpha * dt * k->vmax * k->inv_P0};
    mjtNum at[3];
    mjtNum shortening = -lengthening; /* the first guess: the fibre moving with the MTU, capped */
    if (k->vcap > 0.0) shortening = shortening < -k->vcap ? -k->vcap : (shortening > k->vcap ? k->vcap : shortening);
    const mjtNum xg = s + dt * shortening;
    const mjtNum x0 = mujoco_frozen_root(k, fz, s, xg, A, dt, at);
    { /* hill_mj.engine.actuator: the force error of holding FL, and FP on its tangent, at xg (FROZEN_FORCE_TOL) */
      const mjtNum xs = (k->lce_ref - xg) * k->inv_lopt + k->shape, x_0 = (k->lce_ref - x0) * k->inv_lopt + k->shape;
      const mjtNum dq = A * (mujoco_force_length(x_0, k) - at[0]);
      const mjtNum dfp = k->fpmax * (mujoco_passive(x_0, k) - at[1] - at[2] * (x_0 - xs));
      if ((dq > 0.0 ? dq : -dq) * k->ecc + (dfp > 0.0 ? dfp : -dfp) <= FROZEN_FORCE_TOL) return x0;
    }
    int found;
    const mjtNum x = mujoco_secant(k, fz, s, A, dt, xg, x0, &found);
    if (found) return x;
  }
  return solve_bracketed(k, e, lengthening, s, A, dt);
}

/* hill_mj.engine.actuator.activation_after: MuJoCo's activation ODE solved exactly over dt, u held. */
static OUT_OF_LINE mjtNum activation_after(mjtNum u, mjtNum a0, mjtNum tau_act, mjtNum tau_deact, mjtNum dt) {
  if (u > a0) {
    const mjtNum w = u - a0, c = 0.5 + 1.5 * u, T = dt / tau_act;
    mjtNum y = T / (0.5 + 1.5 * a0);
    for (int it = 0; it < MAX_ITERATIONS; it++) {
      const mjtNum ey = exp(-y);
      const mjtNum step = (c * y - 1.5 * w * (1.0 - ey) - T) / (c - 1.5 * w * ey);
      y = y - step;
      if (step <= 1e-15 * y) break;
    }
    return u - w * exp(-y);
  }
  if (u < a0) {
    const mjtNum R = exp((0.5 + 1.5 * u) * dt / tau_deact) * (0.5 + 1.5 * a0) / (a0 - u);
    return (0.5 + R * u) / (R - 1.5);
  }
  return a0;
}

/* hill_mj.engine.actuator.degroote_activation_rate: R in De Groote's dA/dt = R (u - A), A clipped in c. */
static mjtNum degroote_activation_rate(mjtNum u, mjtNum a, mjtNum tau_act, mjtNum tau_deact, mjtNum b) {
  const mjtNum c = 0.5 + 1.5 * clip01(a);
  const mjtNum f = 0.5 * tanh(b * (u - a));
  return (f + 0.5) / (tau_act * c) + c * (0.5 - f) / tau_deact;
}

/* hill_mj.engine.actuator.degroote_activation_after: De Groote's activation ODE over dt, u held, by RK4 on
 * w = ln((u - a0)/(u - A)). */
static OUT_OF_LINE mjtNum degroote_activation_after(mjtNum u, mjtNum a0, mjtNum tau_act, mjtNum tau_deact, mjtNum b,
                                                    mjtNum dt) {
  const mjtNum w0 = u - a0;
  if (w0 == 0.0) return a0;
  const mjtNum k1 = degroote_activation_rate(u, a0, tau_act, tau_deact, b);
  const mjtNum k2 = degroote_activation_rate(u, u - w0 * exp(-0.5 * dt * k1), tau_act, tau_deact, b);
  const mjtNum k3 = degroote_activation_rate(u, u - w0 * exp(-0.5 * dt * k2), tau_act, tau_deact, b);
  const mjtNum k4 = degroote_activation_rate(u, u - w0 * exp(-dt * k3), tau_act, tau_deact, b);
  return u - w0 * exp(-(dt * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0));
}

/* hill_mj.engine.actuator.millard_constants and hill_mj.physics.curves.millard_*_knots: the knots of a millard2012 muscle's curves
 * (gainprm[7:10] e_P, beta, transition in fpmax, lmin, lmax; gainprm[1] fmaxE in ecc) and of Millard's tendon. */
static void millard_build(Law* k) {
  if (k->tendon == TENDON_MILLARD) millard_tendon_knots(k->kT, k->ft);
  if (k->family != FAMILY_MILLARD) return;
  k->damped = k->lmin > 0.0;
  { /* the active force-length curve, minimum_value 0 (damped) or 0.1 */
    const mjtNum x0 = MI_FL_MIN_ACTIVE, x1 = k->lmax, x2 = 1.0, x3 = MI_FL_MAX_ACTIVE, sl = MI_FL_SHALLOW_SLOPE;
    const mjtNum ylow = k->damped || k->tendon == TENDON_RIGID ? 0.0 : 0.1; /* a rigid tendon's: 0 (OpenSim 4.6) */
    const mjtNum d = 0.05 * x2;
    const mjtNum xs = x2 - d;
    const mjtNum y1 = 1.0 - sl * (xs - x1);
    set3(k->fl[0], x0, ylow, 0.0);
    set3(k->fl[1], x0 + 0.5 * (x1 - x0), 0.0 + 0.5 * (y1 - 0.0), 1.25 * (y1 - 0.0) / (x1 - x0));
    set3(k->fl[2], x1 + 0.5 * (xs - x1), y1 + 0.5 * (1.0 - y1), sl);
    set3(k->fl[3], x2, 1.0, 0.0);
    set3(k->fl[4], (x2 + d) + 0.5 * (x3 - (x2 + d)), 1.0 + 0.5 * (0.0 - 1.0), (0.0 - 1.0) / ((x3 - d) - (x2 + d)));
    set3(k->fl[5], x3, ylow, 0.0);
  }
  { /* the force-velocity curve: slopes 0 at vmax (damped), or the inverse curve's 0.5 x the near slopes */
    const mjtNum near_c = MI_FV_NEAR_C, near_e = MI_FV_NEAR_E, fmax_e = k->ecc;
    const int forward = k->damped || k->tendon == TENDON_RIGID; /* a rigid tendon's: the forward curve */
    const mjtNum slope_c = forward ? 0.0 : 0.5 * MI_FV_NEAR_C, slope_e = forward ? 0.0 : 0.5 * MI_FV_NEAR_E;
    set3(k->fv[0], -1.0, 0.0, slope_c);
    set3(k->fv[1], -0.9, 0.0 + 0.5 * near_c * (-0.9 - -1.0) + 0.5 * slope_c * (-0.9 - -1.0), near_c);
    set3(k->fv[2], 0.0, 1.0, MI_FV_ISO);
    set3(k->fv[3], 0.9, fmax_e + 0.5 * near_e * (0.9 - 1.0) + 0.5 * slope_e * (0.9 - 1.0), near_e);
    set3(k->fv[4], 1.0, fmax_e, slope_e);
  }
  { /* the passive force-length curve */
    const mjtNum e0 = MI_FP_STRAIN_AT_ZERO, e1 = k->fpmax;
    const mjtNum k_iso = 2.0 / (e1 - e0), k_low = MI_FP_LOW_STIFFNESS;
    const mjtNum x_zero = 1.0 + e0, x_iso = 1.0 + e1;
    const mjtNum da = 0.1 * (1.0 / k_iso), db = 0.1 * (x_iso - x_zero);
    const mjtNum d = db < da ? db : da; /* Python's min(da, db) */
    const mjtNum x_low = x_zero + d;
    const mjtNum x_foot = x_zero + 0.5 * (x_low - x_zero);
    set3(k->fp[0], x_zero, 0.0, 0.0);
    set3(k->fp[1], x_low, 0.0 + k_low * (x_low - x_foot), k_low);
    set3(k->fp[2], x_iso, 1.0, k_iso);
  }
  k->shortest = MI_FL_MIN_ACTIVE;
  if (k->width > 0.0) { /* the fibre at the pennation angle's bound */
    mjtNum cosa;
    const mjtNum pennated = fibre_geometry(0.0, k->width, &cosa) / k->lopt;
    k->shortest = pennated > k->shortest ? pennated : k->shortest;
  }
}

/* A nonlinear tendon (hill_mj.engine.model.TENDON_CURVES) has no bias and a force slot z last: act = [(A,) H, s, z]. */
static int nonlinear_tendon(const mjModel* m, int i) { return m->actuator_biastype[i] == mjBIAS_NONE; }

static int is_hill(const mjModel* m, int i) {
  const int n = m->actuator_actnum[i] - nonlinear_tendon(m, i);
  return m->actuator_dynprm[i * mjNDYN] == TAG && m->actuator_dyntype[i] == mjDYN_USER && (n == 2 || n == 3);
}

/* hill_mj.engine.actuator.curve_constants of the thelen2003 and degroote2016 families: law's fields from vmax on. */
static OUT_OF_LINE void opensim_constants(Law* law, const mjtNum* k, const mjtNum* g) {
  if (law->family == FAMILY_MILLARD) { /* hill_mj.engine.actuator.curve_constants; the knots: millard_build */
    law->vmax = law->b * law->P0 / law->a;
    law->inv_lopt = 1.0 / law->lopt;
    law->inv_P0 = 1.0 / law->P0;
    law->width = k[8] != 0.0 ? law->lopt * sin(k[8]) : 0.0; /* hill_mj.engine.actuator.law_width: dynprm[8] the angle */
  } else if (law->family == FAMILY_THELEN) { /* hill_mj.engine.actuator.curve_constants, the thelen2003 family */
    law->vmax = law->b * law->P0 / law->a;
    law->inv_lopt = 1.0 / law->lopt;
    law->inv_P0 = 1.0 / law->P0;
    const mjtNum inv_af = law->P0 / law->a;
    law->fa = law->lmin / law->fpmax;
    law->fc = 1.0 / expm1(law->lmin);
    law->i1 = inv_af;
    law->i3 = (2.0 + 2.0 * inv_af) / (law->ecc - 1.0);
    law->y = law->tau_y * law->ecc;
    law->inv_y = 0.0;
    /* hill_mj.engine.actuator.velocity_law and law_width: gainprm[2] holds the angle, the cap is THELEN_SPEED_LIMIT vmax */
    law->width = g[2] != 0.0 ? law->lopt * sin(g[2]) : 0.0;
    law->vcap = THELEN_SPEED_LIMIT * law->vmax;
  } else if (law->family == FAMILY_DEGROOTE) { /* hill_mj.engine.actuator.curve_constants, the degroote2016 family */
    law->vmax = law->b * law->P0 / law->a;
    law->inv_lopt = 1.0 / law->lopt;
    law->inv_P0 = 1.0 / law->P0;
    const mjtNum offset = exp(DG_KPE * (DG_MIN_FIBER_LENGTH - 1.0) / law->fpmax);
    law->fa = DG_KPE / law->fpmax;
    law->fc = offset;
    law->i1 = 1.0 / (exp(DG_KPE) - offset);
    law->i3 = 1.0 / law->lmin;
    law->y = law->lmax / -DG_D2;
    law->inv_y = 0.0;
    law->width = k[8] != 0.0 ? law->lopt * sin(k[8]) : 0.0; /* hill_mj.engine.actuator.law_width: dynprm[8] the angle */
  }
}

static void hill(const mjModel* m, mjData* d, int i) {
  const mjtNum* k = m->actuator_dynprm + i * mjNDYN;  /* TAG P0 a b alpha l_ref lce_ref 1/X shape lopt */
  const mjtNum* g = m->actuator_gainprm + i * mjNGAIN; /* -alpha F, plateau, vcap, tau_act, tau_deact, tau_y, family, fpmax, lmin, lmax */
  const mjtNum* hp = m->actuator_biasprm + i * mjNBIAS + 3; /* h c code x1 x2 x3 */
  const int first = m->actuator_actadr[i], nonlinear = nonlinear_tendon(m, i);
  const int n = m->actuator_actnum[i] - nonlinear; /* [(A,) H, s], then z if nonlinear */
  if (n == 2 && !m->actuator_actearly[i] && g[6] == FAMILY_HILL && g[7] == 0.0 && k[8] == 0.0 && g[1] == 0.0 &&
      hp[2] == HEAT_LINEAR && hp[6] != ACTIVATION_EXCITATION) { /* the slider rig's plain muscle (hill_mj.engine.actuator.act_dyn's `plain`) */
    const mjtNum* act = d->act + first;
    mjtNum* dot = d->act_dot + first;
    mjtNum P = k[4] * (d->actuator_length[i] * k[7] - k[5] + act[1]);
    if (P < 0.0) P = 0.0;
    const mjtNum v = k[3] * (k[1] - P) / (k[2] + P);
    dot[1] = v;
    const mjtNum rate = hp[0] + hp[1] * v;
    dot[0] = rate > 0.0 ? rate : 0.0;
    return;
  }
  /* Member by member: an aggregate initialiser zero-fills the whole struct first (a rep stos, 8 % of this
   * function's time in MyoTorso's steps); here the branches below overwrite what they set. */
  Law law;
  law.family = g[6], law.P0 = k[1], law.a = k[2], law.b = k[3], law.alpha = k[4], law.lce_ref = k[6];
  law.lopt = k[9], law.shape = k[8], law.ecc = g[1], law.vcap = g[2], law.tau_y = g[5], law.fpmax = g[7];
  law.lmin = g[8], law.lmax = g[9];
  law.vmax = 0.0, law.inv_lopt = 0.0, law.inv_P0 = 0.0, law.fa = 0.0, law.fc = 0.0, law.i1 = 0.0, law.i3 = 0.0;
  law.y = 0.0, law.inv_y = 0.0, law.width = 0.0, law.tendon = 0.0, law.lse = 0.0, law.kT = 0.0;
  if (law.family == FAMILY_THELEN || law.family == FAMILY_DEGROOTE || law.family == FAMILY_MILLARD) {
    opensim_constants(&law, k, g);
  } else if (law.family == FAMILY_MUJOCO || law.fpmax > 0.0) { /* hill_mj.engine.actuator.curve_constants */
    law.vmax = law.b * law.P0 / law.a;
    law.inv_lopt = 1.0 / law.lopt;
    law.inv_P0 = 1.0 / law.P0;
    law.fa = 0.5 * (law.lmin + 1.0);
    law.fc = 0.5 * (1.0 + law.lmax);
    law.i1 = law.lmin < 1.0 ? 2.0 / (1.0 - law.lmin) : 0.0;
    law.i3 = law.lmax > 1.0 ? 2.0 / (law.lmax - 1.0) : 0.0;
    law.y = law.ecc - 1.0;
    law.inv_y = law.y > 0.0 ? 1.0 / law.y : 0.0;
  }
  if (nonlinear) { /* hill_mj.engine.model.tendon_slots: biasprm[0:3] */
    const mjtNum* tp = m->actuator_biasprm + i * mjNBIAS;
    law.tendon = tp[0];
    law.lse = tp[1];
    law.kT = tp[2];
  }
  if (law.family == FAMILY_MILLARD || law.tendon == TENDON_MILLARD) millard_build(&law);
  const mjtNum l_ref = k[5], inv_x = k[7];
  const int implicit = m->actuator_actearly[i];
  const mjtNum dt = m->opt.timestep;
  const mjtNum* act = d->act + first;
  mjtNum* dot = d->act_dot + first;
  const mjtNum s = act[n - 1];
  mjtNum A = 1.0, u = 1.0;
  if (n == 3) {
    u = excitation(m, d, i);
    const mjtNum Ac = clip01(act[0]), du = u - act[0];
    if (hp[6] < 0.0) { /* De Groote's law (biasprm[9] = -b), its log-RK4 step */
      dot[0] = (degroote_activation_after(u, act[0], g[3], g[4], -hp[6], dt) - act[0]) / dt;
    } else {
      mjtNum tau;
      if (g[6] == FAMILY_MUJOCO && g[5] > 0.0) { /* MuJoCo's smooth switch (mju_muscleDynamicsTimescale) */
        const mjtNum tau_d = g[4] / (0.5 + 1.5 * Ac);
        mjtNum z = du / g[5] + 0.5;
        z = z <= 0.0 ? 0.0 : (z >= 1.0 ? 1.0 : z * z * z * (3.0 * z * (2.0 * z - 5.0) + 10.0));
        tau = tau_d + (g[3] * (0.5 + 1.5 * Ac) - tau_d) * z;
      } else {
        tau = du > 0.0 ? g[3] * (0.5 + 1.5 * Ac) : g[4] / (0.5 + 1.5 * Ac);
      }
      mjtNum da = du / (tau > MIN_TAU ? tau : MIN_TAU);
      if (hp[6] == ACTIVATION_EXACT && act[0] >= 0.0 && act[0] <= 1.0) { /* the ODE's own solution over the step */
        da = (activation_after(u, act[0], g[3], g[4], dt) - act[0]) / dt;
      }
      dot[0] = da;
    }
    A = Ac;
  } else if (hp[6] == ACTIVATION_EXCITATION) { /* no activation dynamics: A = u */
    u = excitation(m, d, i);
    A = u;
  }
  const mjtNum e = d->actuator_length[i] * inv_x - l_ref;
  const mjtNum lengthening = d->actuator_velocity[i] * inv_x;
  const int rigid = law.tendon == TENDON_RIGID;
  mjtNum x, v, stress = 0.0;
  if (rigid) { /* the fibre where the MTU puts it (SE stretch 0), moving with the MTU */
    x = -e;
    dot[n - 1] = (x - s) / dt;
    stress = rigid_stress(&law, e, lengthening, A);
    dot[n] = (stress - act[n]) / dt;
    v = -lengthening;
  } else {
    x = implicit ? stop_at_shortest(&law, s, solve_backward_euler(&law, e, lengthening, s, A, dt)) : s;
    v = implicit ? (x - s) / dt : ce_velocity(&law, e, lengthening, s, A);
    dot[n - 1] = v;
    if (nonlinear) { /* the force slot: MuJoCo's force (act + dt act_dot, actearly) is P_T at the step's end */
      const mjtNum P = tendon_stress(&law, e + x);
      dot[n] = ((P > 0.0 ? P : 0.0) - act[n]) / dt;
    }
  }
  if (law.width > 0.0) { /* heat models read the fibre's velocity v_M = v cos(alpha) */
    mjtNum cosa;
    fibre_geometry(law.lce_ref - x, law.width, &cosa);
    v = v * cosa;
  }
  const mjtNum h = hp[0], c = hp[1], code = hp[2];
  mjtNum heat;
  if (code == HEAT_LINEAR) {
    heat = A * (h + c * v);
  } else if (code == HEAT_VELOCITY_DEPENDENT) {
    heat = A * (h + c * (1.0 + hp[3] * (v > 0.0 ? v : 0.0)) * v);
  } else if (code == HEAT_BHARGAVA) {
    mjtNum f[3];
    fibre_state(&law, e, x, f, stress, rigid); /* at the state v belongs to, as for Umberger's */
    heat = bhargava(hp, v, A, u, f, passive_stress(&law, x, f[0]), k[1]);
  } else {
    mjtNum f[3];
    fibre_state(&law, e, x, f, stress, rigid); /* at the state v belongs to: the step's end if implicit */
    heat = umberger(hp, v, A, u, f, k[9], k[3] * k[1] / k[2]);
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
    "hill_mj's compiled Hill update; loaded with ctypes by hill_mj.engine.fast.", -1, NULL,
};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&kernel_module); }
