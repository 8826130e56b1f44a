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
  double pe_prev;
  double q_new;        /* charge at the new step (charge mode) */
  double *y1;          /* scratch state at the trial stretch */
  long *evals;
} qs_res_ctx;

/* State at the trial stretch l: QLV recursion (exact for Pe linear in time over the step). */
static void qs_state(qs_res_ctx *q, double l, double *y1) {
  const sim_model *m = q->c->m;
  const int n = q->c->nstate;
  memcpy(y1, q->y0, (size_t)n * sizeof *y1);
  y1[Y_L] = l;
  const double dpe = deap__sim_pe(m, l, NULL) - q->pe_prev;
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
    double d = -m->L0 * m->H0 * sb * x.dpe;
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
  return DEAP_OK;
}

/* Ledger over one step from x (state y) to xn (state ynew), written into ynew: work and
 * dissipation by the trapezoid rule, conversion exact at constant voltage (1/2 V^2 dC) and
 * constant charge (q q' / 2 d(1/C)), leakage and series loss by the trapezoid rule. */
static void qs_step_ledger(const run_ctx *c, const inst *x, const inst *xn, const double *y,
                           double *ynew, double dt, double frame_dis) {
  const sim_model *m = c->m;
  const phase *P = c->ph;
  const int w = c->iw;
  const double dl = xn->l - x->l;
  const double two_l0 = 2 * m->L0;
  ynew[w + LEDGER_WORK_IN] = y[w + LEDGER_WORK_IN] + two_l0 * 0.5 * (x->Fext + xn->Fext) * dl;
  double conv;
  if (P->elec == ELEC_VOLTAGE)
    conv = 0.25 * (x->V * x->V + xn->V * xn->V) * (x->Cf - xn->Cf);
  else if (P->elec == ELEC_CHARGE)
    conv = 0.5 * x->q * xn->q * (1 / xn->Cf - 1 / x->Cf);
  else
    conv = 0;
  if (P->role == 1) ynew[w + LEDGER_CONVERTED] = y[w + LEDGER_CONVERTED] + conv;
  else ynew[w + LEDGER_ACTUATION] = y[w + LEDGER_ACTUATION] + conv;
  const double *h0 = y + Y_H, *h1 = ynew + Y_H;
  double dis = two_l0 * m->L0 * m->H0 * 0.5 *
               (deap__sim_sum_h(h0, m->nk) + deap__sim_sum_h(h1, m->nk)) * dl;
  ynew[w + LEDGER_DISSIPATED] = y[w + LEDGER_DISSIPATED] + dis + frame_dis;
  const double rp0 = deap__sim_film_rp(m, x->l), rp1 = deap__sim_film_rp(m, xn->l);
  const double lk0 = isfinite(rp0) ? x->V * x->V / rp0 : 0;
  const double lk1 = isfinite(rp1) ? xn->V * xn->V / rp1 : 0;
  ynew[w + LEDGER_LEAKAGE] = y[w + LEDGER_LEAKAGE] + 0.5 * (lk0 + lk1) * dt;
  double Iq = 0;
  if (P->elec == ELEC_VOLTAGE) {
    const double lkI = isfinite(rp1) ? 0.5 * (x->V / rp0 + xn->V / rp1) : 0;
    Iq = (xn->q - x->q) / dt + lkI;
  }
  ynew[w + LEDGER_SERIES] = y[w + LEDGER_SERIES] + m->Re * Iq * Iq * dt;
}

/* The stretch at step n of nqs: the schedule under position control, the equilibrium under force
 * control (pull-in recorded and DEAP_EUNSTABLE when there is none). */
static int qs_next_stretch(sim_run *r, qs_res_ctx *q, int p, int n, const inst *x, double *lnew,
                           deap_error *err) {
  const phase *P = &r->ph[p];
  if (P->mech == MECH_POSITION) {
    *lnew = P->l0 + (P->l1 - P->l0) * deap__smooth((double)n / r->nqs);
    if (!r->c.ann) return DEAP_OK;
    const double dt = P->T / r->nqs;
    const int rc = deap__annulus_step_interface(r->c.ann, dt, *lnew, P->elec ? x->V : 0, r->m->lp,
                                                err);
    if (rc) return rc;
    return DEAP_OK;
  }
  int rc;
  if (r->c.ann) {
    rc = qs_frame_step(r, q, p, lnew, err) ? DEAP_EUNSTABLE : DEAP_OK;
  } else {
    rc = qs_solve(q, r->nw, r->br, r->y[Y_L], lnew);
  }
  if (rc == DEAP_OK) return DEAP_OK;
  deap_sim_result *res = r->res;
  if (r->last) {
    res->limit_time_s[DEAP_LIMIT_PULL_IN] = q->t;
    const double mg = res->margin[DEAP_LIMIT_PULL_IN];
    res->margin[DEAP_LIMIT_PULL_IN] = fmin(isnan(mg) ? 0 : mg, 0);
  }
  deap_fail(err, DEAP_EUNSTABLE, NULL, 0, 0, NULL,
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
  int rc = DEAP_OK;
  for (int n = 1; n <= nqs && rc == DEAP_OK; n++) {
    const double t = P->t0 + n * dt;
    double ynew[MAX_STATE];
    q.t = t;
    q.y0 = y;
    q.l_prev = y[Y_L];
    q.pe_prev = x.pe;
    double frame_w0 = 0;
    if (c->ann) {
      deap__annulus_out o;
      deap__annulus_get(c->ann, &o);
      frame_w0 = o.passive_branch_work_J;
    }
    q.q_new = y[c->iq];
    if (P->elec == ELEC_CHARGE && (isfinite(m->Rp) || isfinite(m->rho_e)))
      q.q_new = y[c->iq] * exp(-dt / (deap__sim_film_rp(m, y[Y_L]) * x.Cf));
    double lnew;
    rc = qs_next_stretch(r, &q, p, n, &x, &lnew, err);
    if (rc) break;
    qs_state(&q, lnew, ynew);
    inst xn;
    deap__sim_evaluate(c, t, ynew, &xn);
    if (n == 1 && P->mech == MECH_FORCE && p > 0 && r->tr.record) {
      /* a voltage step under force control: the film jumps; with inertia it would ring
       * about the new equilibrium with up to this amplitude */
      const double Vs = fmax(fmax(x.V, xn.V), m->Vh);
      r->st->ring_J += 2 * fabs(lnew - x.l) * 0.5 * Vs * Vs * 4 * fmax(x.Cf / x.l, xn.Cf / xn.l);
    }
    double frame_dis = 0;
    if (c->ann) {
      deap__annulus_out o;
      deap__annulus_get(c->ann, &o);
      frame_dis = o.passive_branch_work_J - frame_w0;
      if (r->tr.record) {
        r->st->sup_dPe = fmax(r->st->sup_dPe, o.sup_pe_change_Pa);
        r->st->sup_rate_Pe = fmax(r->st->sup_rate_Pe, o.sup_pe_step_Pa / dt);
      }
    }
    qs_step_ledger(c, &x, &xn, y, ynew, dt, frame_dis);
    const double dl = xn.l - x.l;
    ynew[Y_V] = P->mech == MECH_FORCE ? dl / dt : xn.v;
    memcpy(y, ynew, (size_t)c->nstate * sizeof *y);
    x = xn;
    if (P->mech == MECH_FORCE) {
      /* rate and acceleration from differences (the inertia bound uses them) */
      x.v = ynew[Y_V];
      x.a = n >= 2 ? (x.l - 2 * l_back1 + l_back2) / (dt * dt) : 0;
    }
    l_back2 = l_back1;
    l_back1 = x.l;
    deap__sim_track(&r->tr, c, t, &x);
    if (r->tr.stop) rc = DEAP_ESTOPPED;
  }
  r->res->steps += nqs;
  return rc;
}
