/* The quasi-static stepper: equilibrium of the edge at every time step (GSL roots), the QLV
 * internal variables by their exact recursion for Pe linear in time over a step, and the energy
 * ledger by quadrature over each step. */
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_internal.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_roots.h>
#include <math.h>
#include <string.h>

typedef struct qs_res_ctx {
  const run_ctx *c;
  double t;
  const double *y0;    /* state at the previous step */
  double l_prev;
  double a_h[DEAP_MAX_PRONY], b_h[DEAP_MAX_PRONY];
  double pe_prev;      /* the film's driver at the previous step */
  double drv_new;      /* the film's driver at the last trial (qs_state) */
  int slack_new;       /* and whether the film was slack there */
  double q_new;        /* charge at the new step (charge mode) */
  double *y1;          /* scratch state at the trial stretch */
  long *evals;
} qs_res_ctx;

/* State at the trial stretch l: QLV recursion (exact for the driver linear in time over the
 * step). A slack film (model "film") follows its own driver instead of the grip's: the step's
 * stress is D x + N in the new driver x (deap__qlv_film_driver). */
static void qs_state(qs_res_ctx *q, double l, double *y1) {
  const sim_model *m = q->c->m;
  const int n = q->c->nstate;
  memcpy(y1, q->y0, (size_t)n * sizeof *y1);
  y1[Y_L] = l;
  double drv = deap__sim_drv(m, l, NULL);
  q->slack_new = 0;
  if (m->slack == DEAP_SLACK_FILM && q->c->ph->mech == MECH_POSITION) {
    double D = m->s_el, N = m->P_off;
    for (int k = 0; k < m->nk; k++) {
      D += q->b_h[k];
      N += q->a_h[k] * q->y0[Y_H + k] - q->b_h[k] * q->pe_prev;
    }
    drv = deap__qlv_film_driver(drv, N, D, &q->slack_new);
  }
  q->drv_new = drv;
  const double dpe = drv - q->pe_prev;
  for (int k = 0; k < m->nk; k++) y1[Y_H + k] = q->a_h[k] * q->y0[Y_H + k] + q->b_h[k] * dpe;
  if (q->c->iq >= 0) y1[q->c->iq] = q->q_new;
}

/* Net outward force R(l) = F_ext - F_el + F_es and its derivative (no frame: a frame's
 * equilibrium is the annulus's own solve). */
static void qs_residual(qs_res_ctx *q, double l, double *R, double *dR) {
  const sim_model *m = q->c->m;
  (*q->evals)++;
  if (l <= 0) {
    *R = NAN;
    if (dR) *dR = NAN;
    return;
  }
  qs_state(q, l, q->y1);
  inst x;
  deap__sim_evaluate(q->c, q->t, q->y1, &x);
  *R = x.Fext - x.Fel + x.Fes;
  if (dR) {
    double sb = m->s_el;
    for (int k = 0; k < m->nk; k++) sb += q->b_h[k];
    /* dP/dl: sb D' for nominal-stress QLV, (sb D' - P) / l for the Cauchy driver; 0 slack */
    double d = -m->L0 * m->H0 * sb * x.dpe;
    if (m->form == DEAP_FORM_QLV_CAUCHY) d = -m->L0 * m->H0 * (sb * x.dpe - x.P_taut) / l;
    if (x.P != x.P_taut || q->slack_new) d = 0;
    if (x.V > 0) d += (q->c->ph->elec == ELEC_CHARGE ? -5.0 : 3.0) * x.Fes / l;
    *dR = d;
  }
}

static double qs_f(double l, void *p) {
  double R;
  qs_residual(p, l, &R, NULL);
  return R;
}
static double qs_df(double l, void *p) {
  double R, dR;
  qs_residual(p, l, &R, &dR);
  return dR;
}
static void qs_fdf(double l, void *p, double *R, double *dR) { qs_residual(p, l, R, dR); }

/* Equilibrium stretch near guess: Newton (GSL), then a bracketed Brent fallback on the stable
 * branch (R decreasing). Returns 0 or DEAP_EUNSTABLE when no stable equilibrium exists. */
static int qs_solve(qs_res_ctx *q, gsl_root_fdfsolver *nw, gsl_root_fsolver *br, double guess,
                    double *out) {
  gsl_function_fdf FDF = {.f = qs_f, .df = qs_df, .fdf = qs_fdf, .params = q};
  gsl_root_fdfsolver_set(nw, &FDF, guess);
  double x = guess;
  int ok = 0;
  for (int it = 0; it < 50; it++) {
    if (gsl_root_fdfsolver_iterate(nw) != GSL_SUCCESS) break;
    const double x0 = x;
    x = gsl_root_fdfsolver_root(nw);
    if (!isfinite(x)) break;
    if (gsl_root_test_delta(x, x0, 0, 1e-14) == GSL_SUCCESS) {
      ok = 1;
      break;
    }
  }
  if (ok) {
    double R, dR;
    qs_residual(q, x, &R, &dR);
    if (dR < 0 && fabs(x - guess) < 0.5 * guess) {
      *out = x;
      return DEAP_OK;
    }
  }
  /* Bracket: R(guess) sign tells the direction of motion. */
  double R0 = qs_f(guess, q);
  if (!isfinite(R0)) return DEAP_EUNSTABLE;
  if (R0 == 0) {
    *out = guess;
    return DEAP_OK;
  }
  const double dir = R0 > 0 ? 1 : -1;
  double a = guess, Ra = R0, b = guess;
  for (int i = 1; i <= 80; i++) {
    b = guess * pow(1 + 0.02 * i, dir);
    if (b < 1e-3) break;
    const double Rb = qs_f(b, q);
    if (!isfinite(Rb)) break;
    if ((Ra > 0) != (Rb > 0)) {
      gsl_function F = {.function = qs_f, .params = q};
      double lo = fmin(a, b), hi = fmax(a, b);
      gsl_root_fsolver_set(br, &F, lo, hi);
      double root = 0.5 * (lo + hi);
      for (int it = 0; it < 200; it++) {
        if (gsl_root_fsolver_iterate(br)) break;
        root = gsl_root_fsolver_root(br);
        if (gsl_root_test_interval(gsl_root_fsolver_x_lower(br), gsl_root_fsolver_x_upper(br), 0,
                                   1e-14) == GSL_SUCCESS)
          break;
      }
      *out = root;
      return DEAP_OK;
    }
    a = b;
    Ra = Rb;
  }
  return DEAP_EUNSTABLE;
}

static const char *phase_name(int p) { return p == 0 ? "stretch" : p == 1 ? "active" : "return"; }

/* A force-controlled step of the frame: the annulus and the electrode solved together at the
 * step's voltage (or charge) and agent load. */
static int qs_frame_step(sim_run *r, const qs_res_ctx *q, int p, double *lnew, deap_error *err) {
  const sim_model *m = r->m;
  const phase *P = &r->ph[p];
  const double dt = P->T / r->nqs;
  const double u = P->T > 0 ? (q->t - P->t0) / P->T : 1;
  const double Fext = P->F0 + (P->F1 - P->F0) * deap__smooth(u) + m->F_grav;
  deap__annulus_set_load(r->c.ann, Fext / (m->L0 * m->H0));
  int rc;
  if (P->elec == ELEC_CHARGE) {
    rc = deap__annulus_step_charge(r->c.ann, dt, q->q_new, m->lp, err);
  } else {
    double V = 0;
    if (P->elec == ELEC_VOLTAGE) V = P->V0 + (P->V1 - P->V0) * deap__smooth(u);
    rc = deap__annulus_step(r->c.ann, dt, V, m->lp, err);
  }
  if (rc) return rc;
  deap__annulus_out o;
  deap__annulus_get(r->c.ann, &o);
  *lnew = o.stretch;
  if (r->tr.record) {
    r->st->sup_dPe = fmax(r->st->sup_dPe, o.sup_pe_change_Pa);
    r->st->sup_rate_Pe = fmax(r->st->sup_rate_Pe, o.sup_pe_step_Pa / dt);
  }
  return DEAP_OK;
}

/* Net viscous edge force of state y: the active film's branches (the part of the film force
 * that does not derive from the elastic energy), N. The frame's branches are booked by the
 * annulus itself (inst.W_frame). */
static double visc_force(const run_ctx *c, const double *y) {
  return deap__sim_visc_force(c->m, y[Y_L], y + Y_H, c->ph->mech == MECH_POSITION);
}

/* Out-of-balance edge force R = F_ext + F_frame - F_el + F_es at instant x, N. */
static double balance_force(const inst *x) { return x->Fext + x->Ffr - x->Fel + x->Fes; }

/* 8-point Gauss-Legendre nodes and weights on [-1, 1] (Abramowitz & Stegun table 25.4). */
static const double gl_x[4] = {0.1834346424956498, 0.5255324099163290, 0.7966664774136267,
                               0.9602898564975363};
static const double gl_w[4] = {0.3626837833783620, 0.3137066376114172, 0.2223810344533745,
                               0.1012285362903763};

/* A jump from l0 to the new equilibrium l1 within one step (the film released out of balance):
 * the work of the out-of-balance force and of the viscous branches along the path, with the
 * internal variables of the step's recursion at each stretch, by Gauss-Legendre quadrature, J. */
static void qs_jump(qs_res_ctx *q, const deap__annulus *frame0, double dt, double l0, double l1,
                    double *snap, double *dis, double *frame_work) {
  const sim_model *m = q->c->m;
  const double half = 0.5 * (l1 - l0), mid = 0.5 * (l1 + l0);
  double sR = 0, sV = 0, sF = 0;
  for (int i = 0; i < 8; i++) {
    const double l = mid + (i < 4 ? -1 : 1) * half * gl_x[i % 4];
    qs_state(q, l, q->y1);
    inst x;
    deap__sim_evaluate(q->c, q->t, q->y1, &x);
    if (frame0) {
      /* the annulus in balance at this stretch, the step's recursion from its state before */
      double T;
      x.Ffr = deap__annulus_pull(frame0, dt, 1, l, m->lp, &T, NULL, NULL) ? NAN : m->L0 * m->H0 * T;
    }
    sR += gl_w[i % 4] * balance_force(&x);
    sV += gl_w[i % 4] * visc_force(q->c, q->y1);
    sF += gl_w[i % 4] * x.Ffr;
  }
  *snap = 2 * m->L0 * half * sR;
  *dis = 2 * m->L0 * half * sV;
  *frame_work = -2 * m->L0 * half * sF; /* the electrode's work on the frame along the path */
}

/* Elastic energy of the active film at stretch l: the hyperelastic branch and the constant
 * relaxed stress of folded frozen terms (its nominal stress P_off, or P_off / l for the Cauchy
 * driver), J; its derivative is 2 L0 times the non-viscous part of the film
 * force. Plus the frame's annulus at its committed state. */
double deap__sim_elastic_energy(const run_ctx *c, double l) {
  const sim_model *m = c->m;
  const double I1 = 2 * l * l + 1 / (l * l * l * l);
  const double off = m->form == DEAP_FORM_QLV_CAUCHY ? log(l) : l;
  double E = m->V0 * (m->s_el * deap_yeoh_energy(m->C, I1) + 2 * m->P_off * off);
  if (c->ann) {
    deap__annulus_out o;
    deap__annulus_get(c->ann, &o);
    E += o.passive_elastic_J;
  }
  return E;
}

/* Film-only elastic energy at l (the frame's part comes from its states). */
static double film_elastic_energy(const sim_model *m, double l) {
  const run_ctx c = {.m = m};
  return deap__sim_elastic_energy(&c, l);
}

/* Ledger over one step from x (state y) to xn (state ynew), written into ynew. Conversion exact
 * at constant voltage (1/2 V^2 dC) and constant charge (q q' / 2 d(1/C)); the load's work as the
 * exact change of the conservative energies (elastic, 1/2 V^2 C) plus the trapezoid rule on the
 * rest of its force (viscous and out-of-balance), so that an elastic film closes the ledger to
 * rounding; dissipation, leakage and series loss by the trapezoid rule. A jump (jump != NULL:
 * snap and viscous work along the path) books the snap and measures the load's work directly. */
static void qs_step_ledger(const run_ctx *c, const inst *x, const inst *xn, const double *y,
                           double *ynew, double dt, const double *jump) {
  const sim_model *m = c->m;
  const phase *P = c->ph;
  const double *w0 = y + c->iw;
  double *w1 = ynew + c->iw;
  const double dl = xn->l - x->l;
  const double two_l0 = 2 * m->L0;
  double conv;
  if (P->elec == ELEC_VOLTAGE)
    conv = 0.25 * (x->V * x->V + xn->V * xn->V) * (x->Cf - xn->Cf);
  else if (P->elec == ELEC_CHARGE)
    conv = 0.5 * x->q * xn->q * (1 / xn->Cf - 1 / x->Cf);
  else
    conv = 0;
  w1[LEDGER_CONVERTED] = w0[LEDGER_CONVERTED] + (P->role == 1 ? conv : 0);
  w1[LEDGER_ACTUATION] = w0[LEDGER_ACTUATION] + (P->role == 1 ? 0 : conv);
  const double Fv0 = visc_force(c, y), Fv1 = visc_force(c, ynew);
  /* the frame: the work the electrode does on the annulus is its elastic change plus its
   * branches' work (both from the annulus's states before and after the step) */
  const double frame_dis = xn->W_frame - x->W_frame, frame_dE = xn->E_frame - x->E_frame;
  double work, dis, snap = 0;
  if (jump) {
    snap = jump[0];
    /* the frame's branches over a jump: the work into it along the path less its elastic change
     * (the annulus's own trapezoid rule on its internal variables is too coarse across a jump) */
    dis = jump[1] + (c->ann ? jump[2] - frame_dE : 0);
    work = two_l0 * 0.5 * (x->Fext + xn->Fext) * dl;
  } else {
    const double dE = film_elastic_energy(m, xn->l) - film_elastic_energy(m, x->l) + frame_dE;
    dis = two_l0 * 0.5 * (Fv0 + Fv1) * dl + frame_dis;
    work = dE + conv + frame_dis +
           two_l0 * 0.5 * (balance_force(x) + Fv0 + balance_force(xn) + Fv1) * dl;
  }
  w1[LEDGER_WORK_IN] = w0[LEDGER_WORK_IN] + work;
  w1[LEDGER_DISSIPATED] = w0[LEDGER_DISSIPATED] + dis;
  w1[LEDGER_SNAP] = w0[LEDGER_SNAP] + snap;
  const double rp0 = deap__sim_film_rp(m, x->l), rp1 = deap__sim_film_rp(m, xn->l);
  const double lk0 = isfinite(rp0) ? x->V * x->V / rp0 : 0;
  const double lk1 = isfinite(rp1) ? xn->V * xn->V / rp1 : 0;
  w1[LEDGER_LEAKAGE] = w0[LEDGER_LEAKAGE] + 0.5 * (lk0 + lk1) * dt;
  double Iq = 0;
  if (P->elec == ELEC_VOLTAGE) {
    const double lkI = isfinite(rp1) ? 0.5 * (x->V / rp0 + xn->V / rp1) : 0;
    Iq = (xn->q - x->q) / dt + lkI;
  }
  w1[LEDGER_SERIES] = w0[LEDGER_SERIES] + m->Re * Iq * Iq * dt;
}

/* A step of a force-controlled phase that starts out of balance (a voltage step): more than
 * rounding of the forces present. */
static int is_jump(const phase *P, const inst *x) {
  if (P->mech != MECH_FORCE) return 0;
  const double scale = fabs(x->Fel) + fabs(x->Ffr) + fabs(x->Fes) + fabs(x->Fext);
  return fabs(balance_force(x)) > 1e-9 * scale;
}

/* The stretch at step n of nqs: the schedule under position control, the equilibrium under force
 * control (pull-in recorded and DEAP_EUNSTABLE when there is none). */
static int qs_next_stretch(sim_run *r, qs_res_ctx *q, int p, int n, const inst *x, double *lnew,
                           deap_error *err) {
  const phase *P = &r->ph[p];
  if (P->mech == MECH_POSITION) {
    if (r->m->sine) deap__sim_position(r->m, P, P->t0 + P->T * n / r->nqs, lnew, NULL, NULL);
    else *lnew = P->l0 + (P->l1 - P->l0) * deap__smooth((double)n / r->nqs);
    if (!r->c.ann) return DEAP_OK;
    return deap__annulus_step_interface(r->c.ann, P->T / r->nqs, *lnew, P->elec ? x->V : 0,
                                        r->m->lp, err);
  }
  const int rc = r->c.ann ? (qs_frame_step(r, q, p, lnew, err) ? DEAP_EUNSTABLE : DEAP_OK)
                          : qs_solve(q, r->nw, r->br, r->y[Y_L], lnew);
  if (rc == DEAP_OK) return DEAP_OK;
  deap_sim_result *res = r->res;
  if (r->last) {
    res->limit_time_s[DEAP_LIMIT_PULL_IN] = q->t;
    const double mg = res->margin[DEAP_LIMIT_PULL_IN];
    res->margin[DEAP_LIMIT_PULL_IN] = fmin(isnan(mg) ? 0 : mg, 0);
  }
  deap__fail(err, DEAP_EUNSTABLE, NULL, 0, 0, NULL,
            "no stable equilibrium in the %s phase at t = %.6g s (stretch %.6g, voltage %.6g V): "
            "electromechanical instability",
            phase_name(p), q->t, r->y[Y_L], x->V);
  return rc;
}

int deap__sim_qs_phase(sim_run *r, int p, deap_error *err) {
  const sim_model *m = r->m;
  const phase *P = &r->ph[p];
  run_ctx *c = &r->c;
  double *y = r->y;
  const int nqs = r->nqs;
  const double dt = P->T / nqs;
  qs_res_ctx q = {.c = c, .evals = &r->evals};
  double y1[MAX_STATE];
  q.y1 = y1;
  for (int k = 0; k < m->nk; k++) {
    const double x = dt / m->tau[k];
    q.a_h[k] = exp(-x);
    q.b_h[k] = -m->g[k] * expm1(-x) / x;
  }
  inst x;
  deap__sim_evaluate(c, P->t0, y, &x);
  deap__sim_track(&r->tr, c, P->t0, &x);
  double l_back1 = y[Y_L], l_back2 = y[Y_L];
  int rc = DEAP_OK, jumped_before = 0;
  for (int n = 1; n <= nqs && rc == DEAP_OK; n++) {
    const double t = P->t0 + n * dt;
    double ynew[MAX_STATE];
    q.t = t;
    q.y0 = y;
    q.l_prev = y[Y_L];
    q.pe_prev = c->film_slack ? c->film_drv : x.pe;
    if (c->ann) deap__annulus_assign(r->frame0, c->ann); /* the frame before the step */
    q.q_new = y[c->iq];
    if (P->elec == ELEC_CHARGE && (isfinite(m->Rp) || isfinite(m->rho_e)))
      q.q_new = y[c->iq] * exp(-dt / (deap__sim_film_rp(m, y[Y_L]) * x.Cf));
    double lnew;
    rc = qs_next_stretch(r, &q, p, n, &x, &lnew, err);
    if (rc) break;
    qs_state(&q, lnew, ynew);
    const double drv_new = q.drv_new;
    const int slack_new = q.slack_new;
    inst xn;
    deap__sim_evaluate(c, t, ynew, &xn);
    double jump[3] = {0, 0, 0};
    const int jumped = is_jump(P, &x);
    if (jumped) {
      qs_jump(&q, c->ann ? r->frame0 : NULL, dt, x.l, lnew, &jump[0], &jump[1], &jump[2]);
      if (r->tr.record) {
        /* with inertia the film would ring about the new equilibrium with up to this amplitude,
         * at the phase's own voltage, for the rest of the phase */
        const double V = fmax(x.V, xn.V);
        const double dC = 4 * fmax(x.Cf / x.l, xn.Cf / xn.l);
        r->st->jump_conv_J[p] += 0.5 * V * V * dC * fabs(lnew - x.l);
        r->st->jump_time_s[p] = P->t0 + P->T - t;
      }
    }
    qs_step_ledger(c, &x, &xn, y, ynew, dt, jumped ? jump : NULL);
    if (jumped && n == 1 && p == 1 && r->last) {
      /* the jump that opens the active phase: the plateau starts after it; its conversion is
       * the ledger's over this step (at the active phase's voltage) */
      r->res->capacitance_plateau_start_F = xn.Cf;
      r->res->energy_step_J = ynew[c->iw + LEDGER_CONVERTED] - y[c->iw + LEDGER_CONVERTED];
    }
    const double dl = xn.l - x.l;
    ynew[Y_V] = P->mech == MECH_FORCE ? dl / dt : xn.v;
    memcpy(y, ynew, (size_t)c->nstate * sizeof *y);
    c->film_slack = slack_new;
    c->film_drv = drv_new;
    x = xn;
    if (P->mech == MECH_FORCE) {
      /* rate and acceleration from differences (the inertia bound uses them) */
      x.v = ynew[Y_V];
      /* (not across a jump: its ringing is bounded on its own) */
      x.a = n >= 2 && !jumped && !jumped_before ? (x.l - 2 * l_back1 + l_back2) / (dt * dt) : 0;
    }
    l_back2 = l_back1;
    l_back1 = x.l;
    jumped_before = jumped;
    deap__sim_track(&r->tr, c, t, &x);
    if (r->tr.stop) rc = DEAP_ESTOPPED;
  }
  r->res->steps += nqs;
  return rc;
}
