/* The generator over many cycles: the periodic steady state of a cycle, how many cycles a film
 * takes to reach it from rest, the creep (ratchet) of its mean stretch, and the cycle that crosses
 * a limit on the way (docs/simulator.md, "Many cycles").
 *
 * The cycle map. A cycle takes the state S at its start (stretch, rate, every internal variable
 * of the active film and of the frame's annulus) to the state at its end, Phi(S). Each internal
 * variable of Prony term k obeys dh/dt = -h/tau_k + g_k dD/dt, so over a period T
 *   h(T) = a_k h(0) + b_k,   a_k = exp(-T / tau_k),
 * with b_k the one-cycle response from h = 0 (exact for the recursion of model.md section 2).
 * When the drive does not depend on h (a prescribed stretch) the periodic state is closed form,
 *   h_per = b_k / (1 - a_k) = (Phi(S) - a_k S) / (1 - a_k)   for any start S,
 * and one cycle from any state gives it. Under a load the drive depends on h through the
 * equilibrium; the same update is then a quasi-Newton step on Phi(S) - S with the Jacobian
 * approximated by diag(a_k) - I, iterated (damped when the change grows) until the state and the
 * energies repeat within the tolerance. A slow term (tau = 600 s at 10 Hz: a = 0.99983) needs
 * tens of thousands of cycles to settle when integrated; the solve takes a handful.
 *
 * How many cycles from rest. About the periodic state the transient of mode k decays by a_k per
 * cycle: after cycle j the state of mode k is S*_k - a_k^j S*_k (from rest, S = 0), its change
 * over cycle j + 1 a_k^j (1 - a_k) S*_k, and any per-cycle quantity Q (energies, mean stretch,
 * margins) Q_j = Q* - sum_k a_k^(j-1) q_k with q_k = Q(S*) - Q(S* with mode k at rest), one cycle
 * each. Exact for a prescribed stretch (the map is affine), first order about S* otherwise. */
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_internal.h"

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The per-cycle quantities the modal model carries: the ledger's four energies, the mean
 * stretch and the margins of the limits. */
enum { Q_CONVERTED = 0, Q_HARVESTED, Q_DISSIPATED, Q_WORK_IN, Q_STRETCH_MEAN, Q_MARGIN0, Q_N =
       Q_MARGIN0 + DEAP_N_LIMITS };
enum { N_ENERGY = 4 };

deap_cycles_options deap_cycles_default_options(void) {
  return (deap_cycles_options){.steady = 1, .cycles = 0, .tol = 1e-6, .max_iterations = 40};
}

/* One cycle of model m from state start (NULL: rest) into res, the end state into *end. */
typedef struct cyc_ctx {
  const deap_material *mat;
  const deap_scene *s;
  const sim_model *m;
  deap_sim_options o; /* quiet: no callback, no budget, one cycle */
  int qs;
  double period;
  double a[DEAP_MAX_PRONY]; /* exp(-T / tau_k) of the kept terms */
  int iterations;
} cyc_ctx;

static int one_cycle(cyc_ctx *c, const sim_state *start, sim_state *end, deap_sim_result *res,
                     sim_stats *st, deap_error *err) {
  c->iterations++;
  return deap__sim_run_state(c->m, c->mat, c->s, &c->o, c->qs, start, end, res, st, err);
}

static void quantities(const deap_sim_result *r, const sim_stats *st, double period, double *q) {
  q[Q_CONVERTED] = r->energy_converted_J;
  q[Q_HARVESTED] = r->energy_harvested_J;
  q[Q_DISSIPATED] = r->dissipated_J;
  q[Q_WORK_IN] = r->work_in_J;
  q[Q_STRETCH_MEAN] = st->stretch_time_integral / period;
  for (int i = 0; i < DEAP_N_LIMITS; i++) q[Q_MARGIN0 + i] = r->margin[i];
}

static double energy_scale(const double *q) {
  double e = 0;
  for (int i = 0; i < N_ENERGY; i++) e = fmax(e, fabs(q[i]));
  return e > 0 ? e : DBL_MIN;
}

/* Size and change of mode k between two states (film and frame), Pa. */
static double mode_size(const sim_model *m, const sim_state *s, int k) {
  double d = fabs(s->y[Y_H + k]);
  if (m->frame && s->frame) d = fmax(d, deap__annulus_term_size(s->frame, k));
  return d;
}
static double mode_change(const sim_model *m, const sim_state *a, const sim_state *b, int k) {
  double d = fabs(a->y[Y_H + k] - b->y[Y_H + k]);
  if (m->frame && a->frame && b->frame) d = fmax(d, deap__annulus_term_change(a->frame, b->frame, k));
  return d;
}

/* The next start: into end, h = (1 - beta) S + beta (Phi(S) - a S) / (1 - a) for every mode (the
 * closed-form periodic part at beta = 1), the stretch and rate relaxed the same way. */
static void periodic_update(const cyc_ctx *c, sim_state *end, const sim_state *start, double beta) {
  const sim_model *m = c->m;
  double we[DEAP_MAX_PRONY], ws[DEAP_MAX_PRONY];
  for (int k = 0; k < m->nk; k++) {
    const double om = -expm1(-c->period / m->tau[k]); /* 1 - a_k without cancellation */
    we[k] = beta / om;
    ws[k] = (1 - beta) - beta * c->a[k] / om;
    end->y[Y_H + k] = we[k] * end->y[Y_H + k] + ws[k] * start->y[Y_H + k];
  }
  for (int i = 0; i < Y_H; i++) end->y[i] = (1 - beta) * start->y[i] + beta * end->y[i];
  if (m->frame && end->frame && start->frame)
    deap__annulus_combine_terms(end->frame, start->frame, we, ws);
}

static int copy_state(sim_state *dst, const sim_state *src, deap_error *err) {
  memcpy(dst->y, src->y, sizeof dst->y);
  dst->film_slack = src->film_slack;
  dst->film_drv = src->film_drv;
  if (!src->frame) return DEAP_OK;
  if (dst->frame) {
    deap__annulus_assign(dst->frame, src->frame);
    return DEAP_OK;
  }
  return deap__annulus_clone(src->frame, &dst->frame, err);
}

/* The largest change of a mode over the cycle, relative to the stress scale, and the stretch's. */
static double state_residual(const cyc_ctx *c, const sim_state *start, const sim_state *end,
                             const sim_stats *st) {
  const sim_model *m = c->m;
  double scale = st->sup_dPe, r = 0;
  for (int k = 0; k < m->nk; k++) scale = fmax(scale, mode_size(m, end, k));
  scale = fmax(scale, DBL_MIN);
  for (int k = 0; k < m->nk; k++) r = fmax(r, mode_change(m, start, end, k) / scale);
  return fmax(r, fabs(end->y[Y_L] - start->y[Y_L]) / fmax(fabs(start->y[Y_L]), 1));
}

/* The periodic solve. On success *per holds the periodic start state, res/st its cycle. */
static int periodic_solve(cyc_ctx *c, const deap_cycles_options *co, sim_state *per,
                          deap_sim_result *res, sim_stats *st, int *converged, deap_error *err) {
  /* (Sg, Fg): the start and end of the last accepted cycle; the trial starts at the update of
   * that pair with the step beta, halved when the trial fails (no equilibrium) or its residual
   * grows more than twofold, doubled back towards 1 when it is accepted */
  sim_state Sg = {.frame = NULL}, Fg = {.frame = NULL}, S = {.frame = NULL}, F = {.frame = NULL};
  double q_prev[Q_N], q[Q_N];
  int rc;
  double beta = 1, rg = INFINITY;
  *converged = 0;
  rc = one_cycle(c, NULL, &Fg, res, st, err); /* from rest */
  if (rc) goto done;
  quantities(res, st, c->period, q_prev);
  Sg.y[Y_L] = c->m->lp; /* rest: h = 0 (the frame's terms zeroed on a clone of the end) */
  if (Fg.frame) rc = deap__annulus_clone(Fg.frame, &Sg.frame, err);
  if (!rc && Sg.frame) {
    const double zero[DEAP_MAX_PRONY] = {0};
    deap__annulus_combine_terms(Sg.frame, Sg.frame, zero, zero);
  }
  if (rc) goto done;
  while (c->iterations < co->max_iterations) {
    rc = copy_state(&S, &Fg, err);
    if (rc) goto done;
    periodic_update(c, &S, &Sg, beta);
    rc = one_cycle(c, &S, &F, res, st, err);
    if (rc == DEAP_EUNSTABLE || rc == DEAP_ENOCONV) {
      deap_error_clear(err);
      rc = DEAP_OK;
      if ((beta *= 0.5) < 1.0 / 1024) break;
      continue;
    }
    if (rc) goto done;
    quantities(res, st, c->period, q);
    const double rs = state_residual(c, &S, &F, st);
    if (rs > 2 * rg) {
      if ((beta *= 0.5) < 1.0 / 1024) break;
      continue;
    }
    double re = 0;
    for (int i = 0; i < N_ENERGY; i++) re = fmax(re, fabs(q[i] - q_prev[i]) / energy_scale(q));
    if (rs <= co->tol && re <= co->tol) {
      *converged = 1;
      rc = copy_state(per, &S, err);
      goto done;
    }
    memcpy(q_prev, q, sizeof q);
    rg = rs;
    beta = fmin(1, 2 * beta);
    if ((rc = copy_state(&Sg, &S, err)) || (rc = copy_state(&Fg, &F, err))) goto done;
  }
done:
  deap__sim_state_free(&Sg);
  deap__sim_state_free(&Fg);
  deap__sim_state_free(&S);
  deap__sim_state_free(&F);
  return rc;
}

/* The transient about the periodic state, linearised: in coordinates x (one per kept term) the
 * start of cycle j + 1 is x_(j+1) = J x_j, the state S* + (the deviation x), its per-cycle
 * quantities Q* + G x (G: Q_N x nk, row-major), a unit of x_k weighs w_k Pa; from rest x_1 = x0.
 * Film only (no frame): x = h - h*, J and G by finite differences (the shooting Jacobian).
 * With a frame: x_k the amplitude of mode k (the state of term k, film and annulus, at S*), from
 * rest -1, J = diag(a_k), G's column k = Q(S*) - Q(S* with mode k at rest) (one cycle each). */
typedef struct transient {
  int n;
  double J[DEAP_MAX_PRONY * DEAP_MAX_PRONY], G[Q_N * DEAP_MAX_PRONY];
  double w[DEAP_MAX_PRONY], x0[DEAP_MAX_PRONY];
} transient;

/* Step of the finite differences on h_k: 1e-6 of the stress scale. */
static double fd_step(const cyc_ctx *c, const sim_state *S, double scale, int k) {
  (void)c;
  return 1e-6 * fmax(fabs(S->y[Y_H + k]), scale);
}

/* The Jacobian of the cycle map on the film's internal variables at S (its cycle: F, q) and of
 * the per-cycle quantities, by forward differences (nk cycles). */
static int film_jacobian(cyc_ctx *c, const sim_state *S, const sim_state *F, const double *q,
                         double scale, transient *t, deap_error *err) {
  const int n = c->m->nk;
  deap_sim_result *r = deap_sim_result_alloc();
  if (!r) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  int rc = DEAP_OK;
  t->n = n;
  for (int j = 0; j < n && rc == DEAP_OK; j++) {
    sim_state Sp = {.frame = NULL}, Fp = {.frame = NULL};
    rc = copy_state(&Sp, S, err);
    const double d = fd_step(c, S, scale, j);
    Sp.y[Y_H + j] += d;
    sim_stats st;
    if (rc == DEAP_OK) rc = one_cycle(c, &Sp, &Fp, r, &st, err);
    if (rc == DEAP_OK) {
      double qp[Q_N];
      quantities(r, &st, c->period, qp);
      for (int i = 0; i < n; i++) t->J[i * n + j] = (Fp.y[Y_H + i] - F->y[Y_H + i]) / d;
      for (int i = 0; i < Q_N; i++) t->G[i * n + j] = (qp[i] - q[i]) / d;
    }
    deap__sim_state_free(&Sp);
    deap__sim_state_free(&Fp);
  }
  deap_sim_result_free(r);
  return rc;
}

/* Solve the n x n system A x = b in place (partial pivoting); 0 or -1 when singular. */
static int solve_small(int n, double *A, double *b) {
  for (int c = 0; c < n; c++) {
    int p = c;
    for (int r = c + 1; r < n; r++)
      if (fabs(A[r * n + c]) > fabs(A[p * n + c])) p = r;
    if (!(fabs(A[p * n + c]) > 0)) return -1;
    if (p != c) {
      for (int k = 0; k < n; k++) {
        const double tmp = A[c * n + k];
        A[c * n + k] = A[p * n + k];
        A[p * n + k] = tmp;
      }
      const double tb = b[c];
      b[c] = b[p];
      b[p] = tb;
    }
    for (int r = c + 1; r < n; r++) {
      const double f = A[r * n + c] / A[c * n + c];
      for (int k = c; k < n; k++) A[r * n + k] -= f * A[c * n + k];
      b[r] -= f * b[c];
    }
  }
  for (int c = n - 1; c >= 0; c--) {
    double s = b[c];
    for (int k = c + 1; k < n; k++) s -= A[c * n + k] * b[k];
    b[c] = s / A[c * n + c];
  }
  return 0;
}

/* Newton (shooting) on Phi(S) - S for the film's internal variables (no frame). On success *per
 * holds the periodic start, res/st its cycle and *t the transient about it. */
static int newton_solve(cyc_ctx *c, const deap_cycles_options *co, sim_state *per,
                        deap_sim_result *res, sim_stats *st, transient *t, int *converged,
                        deap_error *err) {
  const int n = c->m->nk;
  sim_state S = {.frame = NULL}, F = {.frame = NULL};
  double q[Q_N];
  int rc;
  *converged = 0;
  rc = one_cycle(c, NULL, &S, res, st, err); /* from rest: S its end */
  if (rc) goto done;
  /* Newton from the end of the cycle from rest (for an affine map, a prescribed stretch, its
   * first step is the closed-form periodic part) */
  double r_prev = INFINITY;
  sim_state S_prev = {.frame = NULL};
  double step[DEAP_MAX_PRONY] = {0};
  while (c->iterations < co->max_iterations) {
    rc = one_cycle(c, &S, &F, res, st, err);
    if (rc == DEAP_EUNSTABLE && S_prev.y[Y_L] > 0) {
      /* the step went too far (no equilibrium there): halve it */
      deap_error_clear(err);
      for (int k = 0; k < n; k++) {
        step[k] *= 0.5;
        S.y[Y_H + k] = S_prev.y[Y_H + k] + step[k];
      }
      continue;
    }
    if (rc) goto done;
    quantities(res, st, c->period, q);
    const double rs = state_residual(c, &S, &F, st);
    if (rs > 2 * r_prev && S_prev.y[Y_L] > 0) { /* diverging: back-track */
      for (int k = 0; k < n; k++) {
        step[k] *= 0.5;
        S.y[Y_H + k] = S_prev.y[Y_H + k] + step[k];
      }
      continue;
    }
    double scale = st->sup_dPe;
    for (int k = 0; k < n; k++) scale = fmax(scale, fabs(F.y[Y_H + k]));
    rc = film_jacobian(c, &S, &F, q, scale, t, err);
    if (rc) goto done;
    /* the energies of the next cycle, linearised: Q(Phi(S)) - Q(S) = G (Phi(S) - S) */
    double re = 0;
    for (int i = 0; i < N_ENERGY; i++) {
      double d = 0;
      for (int k = 0; k < n; k++) d += t->G[i * n + k] * (F.y[Y_H + k] - S.y[Y_H + k]);
      re = fmax(re, fabs(d) / energy_scale(q));
    }
    if (rs <= co->tol && re <= co->tol) {
      *converged = 1;
      rc = copy_state(per, &S, err);
      goto done;
    }
    r_prev = rs;
    double A[DEAP_MAX_PRONY * DEAP_MAX_PRONY], b[DEAP_MAX_PRONY];
    for (int i = 0; i < n; i++) {
      for (int j = 0; j < n; j++) A[i * n + j] = t->J[i * n + j] - (i == j);
      b[i] = -(F.y[Y_H + i] - S.y[Y_H + i]);
    }
    if (solve_small(n, A, b)) break; /* singular: no Newton step */
    rc = copy_state(&S_prev, &S, err);
    if (rc) goto done;
    for (int k = 0; k < n; k++) {
      step[k] = b[k];
      S.y[Y_H + k] += b[k];
    }
  }
done:
  deap__sim_state_free(&S);
  deap__sim_state_free(&F);
  deap__sim_state_free(&S_prev);
  if (*converged) {
    for (int k = 0; k < n; k++) {
      t->w[k] = 1;
      t->x0[k] = -per->y[Y_H + k];
    }
  }
  return rc;
}

/* The diagonal (modal) transient about S* for a frame: one cycle per mode. */
static int modal_model(cyc_ctx *c, const sim_state *per, const double *q_star, transient *t,
                       deap_error *err) {
  const sim_model *m = c->m;
  deap_sim_result *r = deap_sim_result_alloc();
  if (!r) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  int rc = DEAP_OK;
  const int n = m->nk;
  t->n = n;
  memset(t->J, 0, sizeof t->J);
  for (int k = 0; k < n && rc == DEAP_OK; k++) {
    t->J[k * n + k] = c->a[k];
    t->w[k] = mode_size(m, per, k);
    t->x0[k] = -1;
    sim_state S = {.frame = NULL};
    rc = copy_state(&S, per, err);
    if (rc) break;
    double we[DEAP_MAX_PRONY], ws[DEAP_MAX_PRONY] = {0};
    for (int j = 0; j < n; j++) we[j] = j == k ? 0 : 1;
    S.y[Y_H + k] = 0;
    if (S.frame) deap__annulus_combine_terms(S.frame, S.frame, we, ws);
    sim_stats st;
    rc = one_cycle(c, &S, NULL, r, &st, err);
    deap__sim_state_free(&S);
    if (rc) break;
    double q[Q_N];
    quantities(r, &st, c->period, q);
    for (int i = 0; i < Q_N; i++) t->G[i * n + k] = q_star[i] - q[i];
  }
  deap_sim_result_free(r);
  return rc;
}

/* Count and the first crossing from the linearised transient: cycle j (from 1) starts at x_j,
 * changes the state by (J - I) x_j and its quantities by G (J - I) x_j to cycle j + 1; it is
 * periodic when both are below the tolerances. */
static void modal_count(const cyc_ctx *c, const deap_cycles_options *co, const transient *t,
                        const sim_stats *st_star, const double *q_star,
                        const deap_sim_result *first, const deap_sim_result *star,
                        deap_cycles_summary *sum) {
  const sim_model *m = c->m;
  const int n = t->n;
  double scale = st_star->sup_dPe;
  for (int k = 0; k < n; k++) scale = fmax(scale, fabs(t->w[k] * t->x0[k]));
  const double tol_S = co->tol * fmax(scale, DBL_MIN), tol_E = co->tol * energy_scale(q_star);
  sum->count = -1;
  sum->limit = first->first_limit;
  sum->limit_cycle = first->first_limit >= 0 ? 1 : 0;
  if (sum->limit >= 0) sum->time_to_limit_s = first->limit_time_s[sum->limit];
  double x[DEAP_MAX_PRONY];
  memcpy(x, t->x0, sizeof x);
  for (long j = 1; j <= co->cycles; j++) {
    double xn[DEAP_MAX_PRONY], dx[DEAP_MAX_PRONY];
    for (int i = 0; i < n; i++) {
      xn[i] = 0;
      for (int k = 0; k < n; k++) xn[i] += t->J[i * n + k] * x[k];
      dx[i] = xn[i] - x[i];
    }
    double dS = 0, dE = 0;
    for (int k = 0; k < n; k++) dS = fmax(dS, fabs(t->w[k] * dx[k]));
    for (int i = 0; i < N_ENERGY; i++) {
      double d = 0;
      for (int k = 0; k < n; k++) d += t->G[i * n + k] * dx[k];
      dE = fmax(dE, fabs(d));
    }
    if (sum->limit < 0 && j > 1) {
      for (int i = 0; i < DEAP_N_LIMITS; i++) {
        double mg = q_star[Q_MARGIN0 + i];
        if (isnan(mg)) continue;
        for (int k = 0; k < n; k++)
          if (isfinite(t->G[(Q_MARGIN0 + i) * n + k])) mg += t->G[(Q_MARGIN0 + i) * n + k] * x[k];
        if (mg < -1e-9) {
          sum->limit = i;
          sum->limit_cycle = j;
          const double tin = star->limit_time_s[i];
          sum->time_to_limit_s = (double)(j - 1) * c->period + (isfinite(tin) ? tin : 0);
          break;
        }
      }
    }
    if (sum->count < 0 && dS <= tol_S && dE <= tol_E) sum->count = j;
    /* past the count the margins only approach the steady cycle's: scan on only while that one
     * crosses a limit not yet reached */
    if (sum->count > 0 && (sum->limit >= 0 || star->first_limit < 0)) break;
    memcpy(x, xn, sizeof x);
  }
  /* the slowest term alone: 1 + the cycles its mode's change (1 - a) a^(j-1) takes to fall below
   * both tolerances */
  int ks = -1;
  for (int k = 0; k < m->nk; k++)
    if (ks < 0 || m->tau[k] > m->tau[ks]) ks = k;
  sum->count_slowest = 0;
  if (ks >= 0) {
    const double om = -expm1(-c->period / m->tau[ks]), la = -c->period / m->tau[ks];
    const double size = fabs(t->w[ks] * t->x0[ks]);
    double need = 0; /* max over the criteria of ln(tol / change in the first cycle) / ln a */
    if (size * om > tol_S) need = fmax(need, log(tol_S / (size * om)) / la);
    for (int i = 0; i < N_ENERGY; i++) {
      const double qk = fabs(t->G[i * n + ks] * t->x0[ks]);
      if (qk * om > tol_E) need = fmax(need, log(tol_E / (qk * om)) / la);
    }
    sum->count_slowest = 1 + (long)ceil(need);
  }
}

/* Cycles integrated one by one from rest (steady 0, or a periodic solve that failed): the last
 * into res; stops at max cycles, at the first crossing of a limit (steady only), or when the
 * state and energies repeat within the tolerance (steady only). */
static int integrate_cycles(cyc_ctx *c, const deap_cycles_options *co, long n, int steady,
                            deap_sim_result *res, sim_stats *st, deap_cycles_summary *sum,
                            sim_state *last_start, int *from_rest, deap_error *err) {
  sim_state S = {.frame = NULL}, F = {.frame = NULL};
  *from_rest = 1;
  double q_prev[Q_N] = {0}, q[Q_N];
  int rc = DEAP_OK, have = 0;
  sum->limit = -1;
  for (long j = 1; j <= n; j++) {
    *from_rest = j == 1;
    if (j > 1 && (rc = copy_state(last_start, &S, err))) break;
    rc = one_cycle(c, j == 1 ? NULL : &S, &F, res, st, err);
    if (rc == DEAP_EUNSTABLE) {
      /* no equilibrium: creep through pull-in in this cycle */
      sum->limit = DEAP_LIMIT_PULL_IN;
      sum->limit_cycle = j;
      const double t = res->limit_time_s[DEAP_LIMIT_PULL_IN];
      sum->time_to_limit_s = (double)(j - 1) * c->period + (isfinite(t) ? t : 0);
      sum->count = j;
      deap_error_clear(err);
      rc = DEAP_OK;
      break;
    }
    if (rc) break;
    quantities(res, st, c->period, q);
    if (sum->limit < 0 && res->first_limit >= 0) {
      sum->limit = res->first_limit;
      sum->limit_cycle = j;
      sum->time_to_limit_s = (double)(j - 1) * c->period + res->limit_time_s[res->first_limit];
    }
    sum->count = j;
    if (have) sum->creep_per_cycle = q[Q_STRETCH_MEAN] - q_prev[Q_STRETCH_MEAN];
    if (steady && have) {
      double re = 0;
      for (int i = 0; i < N_ENERGY; i++) re = fmax(re, fabs(q[i] - q_prev[i]) / energy_scale(q));
      if (state_residual(c, &S, &F, st) <= co->tol && re <= co->tol) {
        sum->steady = 1;
        break;
      }
    }
    if (steady && sum->limit >= 0) break;
    memcpy(q_prev, q, sizeof q);
    have = 1;
    rc = copy_state(&S, &F, err);
    if (rc) break;
  }
  sum->stretch_mean_last = st->stretch_time_integral / c->period;
  deap__sim_state_free(&S);
  deap__sim_state_free(&F);
  return rc;
}

/* Rupture reached by the mean stretch's creep, extrapolated linearly (no crossing in the cycles
 * run and no steady state). */
static void extrapolate_limit(const deap_scene *s, const deap_sim_result *last, double period,
                              deap_cycles_summary *sum) {
  if (sum->steady || sum->limit >= 0 || !(sum->creep_per_cycle > 0)) return;
  const double l_rupture = sqrt(s->rupture_area_stretch);
  const double left = l_rupture - last->stretch_max;
  if (!(left > 0)) return;
  sum->limit = DEAP_LIMIT_RUPTURE;
  sum->limit_cycle = sum->count + (long)ceil(left / sum->creep_per_cycle);
  sum->time_to_limit_s = (double)sum->limit_cycle * period;
  sum->limit_extrapolated = 1;
}

/* What the reported cycle keeps of the first cycle's run: its numerical item (same
 * discretisation) and the scene's checks (fidelity plan, long term, warnings). */
static void inherit_checks(const deap_sim_result *first, deap_sim_result *last) {
  /* the numerical item and the scene's checks of the first cycle (same discretisation) */
  for (size_t i = 0; i < first->n_items && last->n_items < DEAP_MAX_FIDELITY_ITEMS; i++)
    if (strcmp(first->items[i].name, "numerical") == 0) {
      last->items[last->n_items++] = first->items[i];
      last->error_bound_J += first->items[i].bound_J;
      last->work_error_bound_J += first->items[i].bound_J;
    }
  last->quasi_static = first->quasi_static;
  last->full = first->full;
  last->n_prony_kept = first->n_prony_kept;
  last->natural_period_s = first->natural_period_s;
  last->leakage_time_s = first->leakage_time_s;
  last->long_term_voltage_V = first->long_term_voltage_V;
  last->long_term_stretch = first->long_term_stretch;
  memcpy(last->long_term_margin, first->long_term_margin, sizeof last->long_term_margin);
  last->long_term_limit = first->long_term_limit;
  last->long_term_time_s = first->long_term_time_s;
  memcpy(last->warnings, first->warnings, sizeof last->warnings);
  last->energy_valid = last->completed && last->first_limit < 0;
}

int deap_simulate_cycles(const deap_material *mat, const deap_scene *s,
                         const deap_sim_options *opts, const deap_cycles_options *copts,
                         deap_sim_result *first, deap_sim_result *last,
                         deap_cycles_summary *sum, deap_error *err) {
  const deap_cycles_options co0 = copts ? *copts : deap_cycles_default_options();
  deap_cycles_options co = co0;
  if (!first || !last || !sum) return DEAP_FAIL(err, DEAP_EINVAL, "no result or summary");
  memset(sum, 0, sizeof *sum);
  sum->limit = -1;
  sum->time_to_limit_s = NAN;
  if (!co.steady && !(co.cycles >= 1 && co.cycles <= 100000))
    return DEAP_FAIL(err, DEAP_EINVAL, "cycles %ld out of range: expected 1 to 100000", co.cycles);
  if (co.steady && co.cycles == 0) co.cycles = 10000000;
  if (co.steady && !(co.cycles >= 1 && co.cycles <= 1000000000L))
    return DEAP_FAIL(err, DEAP_EINVAL, "cycles %ld out of range: expected 1 to 1e9", co.cycles);
  if (!(co.tol > 0 && co.tol < 1))
    return DEAP_FAIL(err, DEAP_EINVAL, "periodicity tolerance %g: expected 0 < tol < 1", co.tol);
  if (!(co.max_iterations >= 2 && co.max_iterations <= 10000))
    return DEAP_FAIL(err, DEAP_EINVAL, "max_iterations %d: expected 2 to 10000",
                     co.max_iterations);
  sum->tol = co.tol;
  deap_sim_options o = opts ? *opts : deap_sim_default_options();
  /* The plan of a long run: no term frozen (its transient is what the cycles resolve). */
  deap_sim_options plan_o = o;
  plan_o.cycles = INT_MAX;
  sim_plan plan, used;
  if (!mat || !s) return DEAP_FAIL(err, DEAP_EINVAL, "no material or scene");
  int rc = deap_scene_validate(s, err);
  if (rc) return rc;
  deap__fidelity_plan(mat, s, &plan_o, &plan);
  deap_sim_options o1 = o;
  o1.cycles = 1;
  o1.trajectory = NULL;
  o1.user_data = NULL;
  o1.buffer = NULL;
  o1.buffer_len = 0;
  rc = deap__simulate_plan(mat, s, &o1, &plan, &used, first, err);
  if (rc) return rc;

  sim_model m;
  deap__sim_model(mat, s, &used, &m);
  cyc_ctx c = {.mat = mat, .s = s, .m = &m, .o = o1, .qs = first->quasi_static,
               .period = 1 / s->frequency_Hz};
  c.o.dynamic_step_budget = 0;
  for (int k = 0; k < m.nk; k++) {
    c.a[k] = exp(-c.period / m.tau[k]);
    if (m.tau[k] > sum->slowest_tau_s) sum->slowest_tau_s = m.tau[k];
  }
  sum->decay_per_cycle = sum->slowest_tau_s > 0 ? exp(-c.period / sum->slowest_tau_s) : 0;
  sim_stats st;
  memset(&st, 0, sizeof st);
  deap_sim_result *star = deap_sim_result_alloc();
  if (!star) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  /* the mean stretch of the first cycle (its run does not keep the statistics) */
  rc = one_cycle(&c, NULL, NULL, star, &st, err);
  if (rc == DEAP_OK) sum->stretch_mean_first = st.stretch_time_integral / c.period;

  sim_state per = {.frame = NULL};
  int converged = 0, from_rest = 0;
  transient *tr = calloc(1, sizeof *tr);
  if (!tr) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (rc == DEAP_OK && co.steady) {
    rc = m.frame ? periodic_solve(&c, &co, &per, star, &st, &converged, err)
                 : newton_solve(&c, &co, &per, star, &st, tr, &converged, err);
    if (rc == DEAP_EUNSTABLE || rc == DEAP_ENOCONV) { /* no periodic cycle near the iterates */
      deap_error_clear(err);
      rc = DEAP_OK;
      converged = 0;
    }
  }
  if (rc == DEAP_OK && co.steady && converged) {
    double q_star[Q_N];
    quantities(star, &st, c.period, q_star);
    const sim_stats st_star = st;
    if (m.frame) rc = modal_model(&c, &per, q_star, tr, err);
    if (rc == DEAP_OK) {
      modal_count(&c, &co, tr, &st_star, q_star, first, star, sum);
      sum->method = 0;
      sum->steady = sum->count > 0;
      sum->stretch_mean_last = q_star[Q_STRETCH_MEAN];
      sum->creep_per_cycle = 0;
      if (!sum->steady) sum->count = co.cycles;
    }
  } else if (rc == DEAP_OK) {
    sum->method = 1;
    /* a periodic solve that failed: integrate a few thousand cycles for the creep and a limit */
    const long n = co.steady ? (co.cycles < 2000 ? co.cycles : 2000) : co.cycles;
    rc = integrate_cycles(&c, &co, n, co.steady, star, &st, sum, &per, &from_rest, err);
    if (rc == DEAP_OK && co.steady) extrapolate_limit(s, star, c.period, sum);
  }
  /* the reported cycle again, with the caller's callback, its bounds and the first's checks */
  if (rc == DEAP_OK) {
    deap_sim_options ol = c.o;
    ol.trajectory = o.trajectory;
    ol.user_data = o.user_data;
    ol.buffer = o.buffer;
    ol.buffer_len = o.buffer_len;
    rc = deap__sim_run_state(&m, mat, s, &ol, c.qs, from_rest ? NULL : &per, NULL, last, &st,
                             err);
    if (rc == DEAP_EUNSTABLE) { /* the cycle that creeps through pull-in: reported as stopped */
      deap_error_clear(err);
      rc = DEAP_OK;
    }
    if (rc == DEAP_OK) {
      sim_plan dummy;
      deap__fidelity_bounds(mat, s, &o1, &used, &m, &st, last, &dummy);
    }
    if (rc == DEAP_OK) {
      inherit_checks(first, last);
      last->energy_valid = last->completed && last->first_limit < 0;
    }
  }
  sum->iterations = c.iterations;
  free(tr);
  deap__sim_state_free(&per);
  deap_sim_result_free(star);
  return rc;
}
