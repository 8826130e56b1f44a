/* The ODE driver of the dynamic cycle: the equation of motion of the edge with the moving mass,
 * the QLV internal variables in differential form, the charge and the energy ledger as
 * quadratures, integrated phase by phase with GSL odeiv2 (a descriptor table of step types). */
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_internal.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_odeiv2.h>
#include <math.h>
#include <string.h>
#include <strings.h>

/* Right-hand side of the ODE. */
static int rhs(double t, const double y[], double dydt[], void *params) {
  run_ctx *c = params;
  const sim_model *m = c->m;
  c->rhs++;
  inst x;
  deap__sim_evaluate(c, t, y, &x);
  /* Outside the domain (a trial step that folds the frame's annulus): GSL_FAILURE makes the
   * evolver retry with a smaller step, GSL_EBADFUNC would abort. */
  if (!isfinite(x.Fel) || !isfinite(x.Ffr)) return GSL_FAILURE;
  dydt[Y_L] = x.v;
  dydt[Y_V] = x.a;
  double dpedt = x.dpe * x.v;
  if (m->slack == DEAP_SLACK_FILM && x.P != x.P_taut) {
    /* slack film: its own driver keeps its stress at zero, d/dt (s_el D + sum h) = 0 */
    double num = 0, den = m->s_el;
    for (int k = 0; k < m->nk; k++) num += y[Y_H + k] / m->tau[k], den += m->g[k];
    if (den > 0) dpedt = num / den;
  }
  for (int k = 0; k < m->nk; k++) dydt[Y_H + k] = -y[Y_H + k] / m->tau[k] + m->g[k] * dpedt;
  const double rp = deap__sim_film_rp(m, x.l);
  const double leak = isfinite(rp) ? x.V * x.V / rp : 0;
  if (c->iq >= 0) dydt[c->iq] = c->ph->elec == ELEC_CHARGE && isfinite(rp) ? -x.V / rp : 0;
  double *dw = dydt + c->iw;
  const double two_l0 = 2 * m->L0;
  dw[LEDGER_WORK_IN] = two_l0 * x.Fext * x.v;
  const double conv = -two_l0 * x.Fes * x.v;
  dw[LEDGER_CONVERTED] = c->ph->role == 1 ? conv : 0;
  dw[LEDGER_ACTUATION] = c->ph->role == 1 ? 0 : conv;
  /* the frame: the electrode's work on the massless annulus (its elastic change is taken out at
   * each commit, so the rest is what its branches took) */
  dw[LEDGER_DISSIPATED] = two_l0 * (deap__sim_visc_force(m, x.l, y + Y_H, c->ph->mech == MECH_POSITION) - x.Ffr) * x.v;
  dw[LEDGER_LEAKAGE] = leak;
  dw[LEDGER_SERIES] = m->Re * x.I * x.I;
  dw[LEDGER_SNAP] = 0; /* with inertia a voltage step rings: kinetic energy, then dissipation */
  return GSL_SUCCESS;
}

/* Jacobian by forward differences of the right-hand side (small system, called rarely by the
 * implicit steppers). */
static int jac(double t, const double y[], double *dfdy, double dfdt[], void *params) {
  run_ctx *c = params;
  const int n = c->nstate;
  double *y1 = c->ywork, *f1 = c->fwork, *f0 = c->f0work;
  int rc = rhs(t, y, f0, params);
  if (rc) return rc;
  memcpy(y1, y, (size_t)n * sizeof *y1);
  for (int j = 0; j < n; j++) {
    const double h = 1e-7 * (fabs(y[j]) + (j == Y_L ? 1.0 : j == Y_V ? 1e-3 : 1e-9));
    y1[j] = y[j] + h;
    rc = rhs(t, y1, f1, params);
    if (rc) return rc;
    for (int i = 0; i < n; i++) dfdy[i * n + j] = (f1[i] - f0[i]) / h;
    y1[j] = y[j];
  }
  const double ht = 1e-7 * (fabs(t) + 1e-3);
  rc = rhs(t + ht, y, f1, params);
  if (rc) return rc;
  for (int i = 0; i < n; i++) dfdt[i] = (f1[i] - f0[i]) / ht;
  return GSL_SUCCESS;
}

/* ---------- integrators as a descriptor table ---------- */

static const deap_integrator_desc integrators[] = {
    {.name = "explicit", .gsl_name = "rk8pd", .implicit = 0},
    {.name = "rk8pd", .gsl_name = "rk8pd", .implicit = 0},
    {.name = "rkf45", .gsl_name = "rkf45", .implicit = 0},
    {.name = "implicit", .gsl_name = "msbdf", .implicit = 1},
    {.name = "msbdf", .gsl_name = "msbdf", .implicit = 1},
    {.name = "bsimp", .gsl_name = "bsimp", .implicit = 1},
    {.name = "rk4imp", .gsl_name = "rk4imp", .implicit = 1},
};

const deap_integrator_desc *deap_integrator_get(const char *name) {
  if (!name) name = "explicit";
  for (size_t i = 0; i < sizeof integrators / sizeof integrators[0]; i++)
    if (strcasecmp(name, integrators[i].name) == 0) return &integrators[i];
  return NULL;
}

static const gsl_odeiv2_step_type *gsl_step(const char *gsl_name) {
  if (strcmp(gsl_name, "rk8pd") == 0) return gsl_odeiv2_step_rk8pd;
  if (strcmp(gsl_name, "rkf45") == 0) return gsl_odeiv2_step_rkf45;
  if (strcmp(gsl_name, "msbdf") == 0) return gsl_odeiv2_step_msbdf;
  if (strcmp(gsl_name, "bsimp") == 0) return gsl_odeiv2_step_bsimp;
  return gsl_odeiv2_step_rk4imp;
}



/* Scales of the state components for the driver's error control. */
static void ode_scales(const sim_run *r, const phase *P, double *scale) {
  const sim_model *m = r->m;
  const run_ctx *c = &r->c;
  const double Pscale = fmax(fabs(deap__sim_drv(m, fmax(m->lmax, m->lp * 1.1), NULL)), 1.0);
  const double Cmax = deap__sim_cap(m, fmax(m->lmax, m->lp));
  const double Vs = fmax(m->Vh, m->Vact);
  const double Escale = fmax(0.5 * Cmax * Vs * Vs, 1e-30);
  scale[Y_L] = 1;
  scale[Y_V] = fmax(fabs(m->lmax - m->lp) / P->T, 1e-3 / P->T);
  for (int k = Y_H; k < c->iq; k++) scale[k] = Pscale;
  scale[c->iq] = Cmax * Vs;
  for (int w = 0; w < LEDGER_N; w++) scale[c->iw + w] = Escale;
}

/* Lumped-mass frame: commit the massless annulus at the electrode's stretch at time t (its
 * internal variables advanced by the QLV recursion since the last commit); the ledger's
 * dissipation, which integrates the electrode's work on the annulus, gives back its elastic
 * change. */
static int ode_frame_commit(sim_run *r, double t, inst *x, deap_error *err) {
  run_ctx *c = &r->c;
  deap__annulus_out o;
  deap__annulus_get(c->ann, &o);
  const double E0 = o.passive_elastic_J;
  const double dt = t - c->frame_t;
  const int rc = deap__annulus_step_interface(c->ann, dt, x->l, x->V, c->m->lp, err);
  if (rc) return rc;
  c->frame_t = t;
  deap__annulus_get(c->ann, &o);
  r->y[c->iw + LEDGER_DISSIPATED] -= o.passive_elastic_J - E0;
  if (r->tr.record) {
    r->st->sup_dPe = fmax(r->st->sup_dPe, o.sup_pe_change_Pa);
    if (dt > 0) r->st->sup_rate_Pe = fmax(r->st->sup_rate_Pe, o.sup_pe_step_Pa / dt);
  }
  deap__sim_evaluate(c, t, r->y, x);
  return DEAP_OK;
}

/* A failed integration. Past the pull-in of a force-controlled phase (the voltage above the
 * pull-in voltage, or the stretch beyond the pull-in stretch) the film runs away: the stretch
 * grows without bound until the step size collapses. That is the electromechanical instability,
 * named as such and recorded as a pull-in crossing, as the quasi-static stepper does. */
static int ode_failure(sim_run *r, int p, double t, int g, deap_error *err) {
  const phase *P = &r->ph[p];
  deap_sim_result *res = r->res;
  inst x;
  deap__sim_evaluate(&r->c, t, r->y, &x);
  const double Vpi = r->tr.pull_V;
  if (P->mech == MECH_FORCE && r->tr.pull_applies && isfinite(Vpi) &&
      (x.V >= Vpi || x.l > res->pull_in_stretch)) {
    if (r->last) {
      const double mg = res->margin[DEAP_LIMIT_PULL_IN];
      res->margin[DEAP_LIMIT_PULL_IN] = fmin(isnan(mg) ? 0 : mg, 0);
      if (isnan(res->limit_time_s[DEAP_LIMIT_PULL_IN])) res->limit_time_s[DEAP_LIMIT_PULL_IN] = t;
    }
    return deap__fail(err, DEAP_EUNSTABLE, NULL, 0, 0, NULL,
                      "electromechanical instability in phase %d: past the pull-in (%.6g V at "
                      "stretch %.6g) the film ran away, stretch %.6g at %.6g V when the %s "
                      "integrator stopped at t = %.6g s", p, Vpi, res->pull_in_stretch, x.l, x.V,
                      r->id->name, t);
  }
  return deap__fail(err, g == GSL_EMAXITER ? DEAP_ENOCONV : DEAP_ESOLVER, NULL, 0, 0, NULL,
                    "ODE integrator %s failed in phase %d at t = %.6g s: %s", r->id->name, p, t,
                    gsl_strerror(g));
}

int deap__sim_ode_phase(sim_run *r, int p, deap_error *err) {
  phase *P = &r->ph[p];
  run_ctx *c = &r->c;
  double *y = r->y;
  const int nsm = r->nsm;
  gsl_odeiv2_system sys = {.function = rhs, .jacobian = jac, .dimension = (size_t)c->nstate,
                           .params = c};
  double scale[MAX_STATE];
  ode_scales(r, P, scale);
  const gsl_odeiv2_step_type *T = gsl_step(r->id->gsl_name);
  const double h0 = fmin(P->T / nsm, 1e-3 * P->T);
  gsl_odeiv2_driver *d =
      gsl_odeiv2_driver_alloc_scaled_new(&sys, T, h0, r->o->atol, r->o->rtol, 1.0, 0.0, scale);
  if (!d) return DEAP_FAIL(err, DEAP_ENOMEM, "cannot allocate the ODE driver");
  gsl_odeiv2_driver_set_nmax(d, 20000000UL);
  int rc = DEAP_OK;
  double t = P->t0;
  c->frame_t = t;
  inst x;
  deap__sim_evaluate(c, t, y, &x);
  deap__sim_track(&r->tr, c, t, &x);
  const int cycles = r->o->cycles > 0 ? r->o->cycles : 1;
  const long cap = r->o->dynamic_step_budget > 0 ? r->o->dynamic_step_budget * cycles : 0;
  const long limit = r->o->max_steps > 0 ? r->o->max_steps : 0;
  for (int n = 1; n <= nsm; n++) {
    const double ti = P->t0 + P->T * n / nsm;
    long left = cap > 0 ? (cap > r->res->steps ? cap - r->res->steps : 1) : 20000000L;
    if (limit > 0 && limit - r->res->steps < left) left = limit > r->res->steps ? limit - r->res->steps : 1;
    if (cap > 0 || limit > 0) gsl_odeiv2_driver_set_nmax(d, (unsigned long)left);
    const int g = gsl_odeiv2_driver_apply(d, &t, ti, y);
    r->res->steps += (long)d->n;
    if (g == GSL_EMAXITER && limit > 0 && r->res->steps >= limit) {
      rc = deap__fail(err, DEAP_ENOCONV, NULL, 0, 0, NULL, "the run exceeded its limit of %ld ODE "
                      "steps (option max_steps) in phase %d at t = %.6g s", limit, p, t);
      break;
    }
    if (g == GSL_EMAXITER && cap > 0 && r->res->steps >= cap) {
      r->st->over_budget = 1;
      rc = deap__fail(err, DEAP_ENOCONV, NULL, 0, 0, NULL, "the dynamic run exceeded its budget "
                      "of %ld ODE steps in phase %d at t = %.6g s", cap, p, t);
      break;
    }
    if (g != GSL_SUCCESS) {
      rc = ode_failure(r, p, t, g, err);
      break;
    }
    deap__sim_evaluate(c, t, y, &x);
    if (c->ann && (rc = ode_frame_commit(r, t, &x, err))) break;
    deap__sim_track(&r->tr, c, t, &x);
    if (r->tr.stop) {
      rc = DEAP_ESTOPPED;
      break;
    }
  }
  gsl_odeiv2_driver_free(d);
  if (P->mech == MECH_POSITION && r->m->sine) {
    deap__sim_position(r->m, P, P->t0 + P->T, &y[Y_L], &y[Y_V], NULL);
  } else if (P->mech == MECH_POSITION) {
    y[Y_L] = P->l1;
    y[Y_V] = 0;
  }
  return rc;
}
