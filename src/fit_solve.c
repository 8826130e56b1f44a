/* One fit at a fixed number of Prony terms: the backend's solve over the free parameters,
 * parameters run onto a constraint held there, several starts, and the term-count criterion. */
#include "fit_internal.h"
#include "lsq_backend.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Remaining Gauss-Newton step below which a stop without progress is an optimum, in standard
 * errors (the Mahalanobis length of the step under the fit's own covariance). */
#define STALL_MAX_SE 0.05

/* The held values of full vector u kept in pb->u_hold, and its free ones packed into x (the
 * inverse of deap__unpack). */
static void hold_and_pack(problem *pb, const double *u, double *x) {
  memcpy(pb->u_hold, u, pb->n_p * sizeof *u);
  for (size_t i = 0; i < pb->n_free; i++) x[i] = u[pb->free_idx[i]];
}

/* The Gauss-Newton model at free point x over the rows the solver sees: cost, gradient g = J^T r
 * and A = J^T J (nf x nf). Returns 0 or a status. */
static int gn_model(problem *pb, const double *x, double *A, double *g, double *cost) {
  const size_t nf = pb->n_free, m = deap__solver_rows(pb);
  double *r = malloc(m * sizeof *r), *J = malloc(m * nf * sizeof *J);
  int rc = r && J ? deap__fit_jacobian(x, r, J, pb) : DEAP_ENOMEM;
  if (!rc) {
    for (size_t a = 0; a < nf; a++) {
      g[a] = 0;
      for (size_t k = 0; k < m; k++) g[a] += J[k * nf + a] * r[k];
      for (size_t b = 0; b < nf; b++) {
        double v = 0;
        for (size_t k = 0; k < m; k++) v += J[k * nf + a] * J[k * nf + b];
        A[a * nf + b] = v;
      }
    }
    *cost = 0;
    for (size_t k = 0; k < m; k++) *cost += 0.5 * r[k] * r[k];
  }
  free(r);
  free(J);
  return rc;
}

/* The gain of a Gauss-Newton step STALL_MAX_SE standard errors long, over the cost. */
static double se_gain(const problem *pb) {
  return STALL_MAX_SE * STALL_MAX_SE / (double)(pb->n_res - pb->n_p);
}

/* A stop without progress (every trial step raised the cost) judged on the rows the fit
 * stands for. It is an optimum when deap__lsq_at_roundoff says so with n = n_res (the backend of
 * a streamed solve saw n_p + 1 rows, so its rounding allowance eps sqrt(n) was that of n_p + 1
 * terms), or when the Gauss-Newton step that remains is shorter than STALL_MAX_SE standard
 * errors: its promised gain gamma is then at most STALL_MAX_SE^2 cost / (n - p), since the step
 * d has d^T (J^T J) d / sigma^2 = 2 gamma / sigma^2 with sigma^2 = 2 cost / (n - p). No step is
 * found there because the cost is not smooth at that scale (a slack film's rows switching
 * between slack and taut), not because an optimum is far: the answer would move by a few
 * hundredths of its error bar at most. Returns 1 (at roundoff), 2 (within the standard-error
 * bound) or 0. */
static int stall_is_optimum(problem *pb, const double *x, double ftol) {
  double A[MAX_P * MAX_P], g[MAX_P], cost = 0;
  if (gn_model(pb, x, A, g, &cost)) return 0;
  if (deap__lsq_at_roundoff(A, g, pb->n_free, pb->n_res, cost, ftol)) return 1;
  if (deap__lsq_at_roundoff(A, g, pb->n_free, pb->n_res, cost, se_gain(pb))) return 2;
  return 0;
}

/* Solve from u (full vector, refined in place) over the free parameters pb->free_idx; the held
 * ones keep their values in u. */
static int solve_free(problem *pb, const deap_fit_options *opt, double *u, deap_lsq_summary *sum,
                      deap_error *err) {
  double x[MAX_P];
  hold_and_pack(pb, u, x);
  deap_lsq_problem lp = {
      .n_residuals = deap__solver_rows(pb),
      .n_params = pb->n_free,
      .residual = deap__fit_residual,
      .jacobian = deap__fit_jacobian,
      .user_data = pb,
  };
  deap_lsq_options lo = opt->lsq;
  lo.covariance = NULL;
  int rc = deap_lsq_solve(opt->backend, &lp, &lo, x, sum, err);
  if (!rc && pb->linear) {
    /* The compressed rows R C - z are a square system, so its cost at the solution is rounding,
     * not the data's residual, and a backend's relative tests may not fire there (lm then stops
     * with no step lowering the cost). It is solved when |R C - z| is at the rounding level of
     * |z| (the backend's own converged verdict is kept). */
    double zz = 0.0;
    for (size_t k = 0; k < LINEAR_ROWS; k++) zz += pb->lin->R[k][DEAP_YEOH_N] * pb->lin->R[k][DEAP_YEOH_N];
    zz *= pb->res_scale * pb->res_scale;
    const double tol = 1e3 * DBL_EPSILON;
    if (!sum->converged && sum->iterations < lo.max_iterations && 2.0 * sum->final_cost <= tol * tol * zz) {
      sum->converged = 1;
      deap__strlcpy(sum->termination, "R C = z solved to rounding (the 3-row compressed problem)",
                   sizeof sum->termination);
    }
    const double r0 = pb->res_scale * pb->lin->R[DEAP_YEOH_N][DEAP_YEOH_N];
    sum->initial_cost += 0.5 * r0 * r0; /* the constant part, rho^2 / 2 */
    sum->final_cost += 0.5 * r0 * r0;
  } else if (!rc && !sum->converged && sum->iterations < lo.max_iterations &&
      sum->final_cost <= 1e-26 * (double)pb->n_res) {
    /* The solver stalled with residuals at the rounding level of the data (they are scaled to
     * O(1) here): exact data, nothing left to fit. Angle tests between r and J are meaningless
     * there, so the backend could not tell. */
    sum->converged = 1;
    deap__strlcpy(sum->termination, "residual at the rounding level of the data", sizeof sum->termination);
  } else if (!rc && !sum->converged && pb->qlv && sum->iterations < lo.max_iterations) {
    const int v = stall_is_optimum(pb, x, lo.ftol);
    if (v) {
      sum->converged = 1;
      snprintf(sum->termination, sizeof sum->termination, "%s",
               v == 1 ? "stationary to roundoff: no step lowers the cost (judged over every row)"
                      : "stationary: no step lowers the cost and the Gauss-Newton step left is below "
                        "0.05 standard errors");
    }
  }
  if (!rc) {
    deap__unpack(pb, x, u);
    const double s2 = pb->res_scale * pb->res_scale;
    sum->initial_cost /= s2;
    sum->final_cost /= s2;
  }
  return rc;
}

static void free_all(problem *pb) {
  pb->n_free = pb->n_p;
  for (size_t i = 0; i < pb->n_p; i++) pb->free_idx[i] = (int)i;
}

/* A transformed parameter that ran onto its constraint converges only linearly (the map's
 * derivative vanishes there), so the backends' tolerances may never trigger. Put such parameters
 * exactly on the constraint, hold them there, and let the solver finish the rest. Returns the
 * number of parameters newly held. */
static int snap_to_bounds(problem *pb, double *u) {
  int held[MAX_P] = {0}, n_new = 0;
  for (size_t i = 0; i < pb->n_p; i++) held[i] = 1;
  for (size_t i = 0; i < pb->n_free; i++) held[pb->free_idx[i]] = 0;
  int dead = 0; /* an earlier stick took everything: later terms are zero */
  for (int k = 0; k < pb->K; k++) {
    const int ig = deap__idx_g(pb, k), it = deap__idx_tau(pb, k);
    const double sk = sin(u[ig]) * sin(u[ig]);
    if (dead || sk < 1e-6) {
      /* g_k = 0: the term vanished and its tau means nothing */
      if (!held[ig]) { u[ig] = 0; held[ig] = 1; n_new++; }
      if (!held[it]) { held[it] = 1; n_new++; }
      continue;
    }
    if (sk > 1 - 1e-6 && !held[ig]) {
      u[ig] = M_PI / 2; /* g_inf (and later terms) = 0 */
      held[ig] = 1;
      n_new++;
    }
    if (sk > 1 - 1e-6) dead = 1;
    if (fabs(cos(u[it])) < 1e-3 && !held[it]) {
      u[it] = sin(u[it]) > 0 ? M_PI / 2 : -M_PI / 2;
      held[it] = 1;
      n_new++;
    }
  }
  pb->n_free = 0;
  for (size_t i = 0; i < pb->n_p; i++)
    if (!held[i]) pb->free_idx[pb->n_free++] = (int)i;
  return n_new;
}

/* The settle rule, for a solve that ran out of iterations (the short first pass of
 * deap__solve_from): the answer is reached when the Gauss-Newton step left is below
 * STALL_MAX_SE standard errors (stall_is_optimum) and the last step the backend accepted gained
 * less than such a step promises, STALL_MAX_SE^2 cost / (n - p). The second condition matters:
 * along the flat valley of a QLV fit the Gauss-Newton model holds only part of the curvature,
 * so the backends creep at a linear rate there (each step ~30 % of the way on the shared VHB
 * files) while the Gauss-Newton step promises less than the distance left; a creeping solve
 * still gains more per step than the bound, a settled one (the rest is the rounding and
 * slack-switching noise of the cost) does not. Stream only (pb->best_cost is tracked by the
 * factor); a settled solve is spared the further passes in which every trial step fails. */
static int settled(problem *pb, const double *u, double ftol) {
  if (!pb->stream || !(pb->prev_best_cost < INFINITY) || pb->n_res <= pb->n_p) return 0;
  if (pb->prev_best_cost - pb->best_cost > se_gain(pb) * pb->best_cost) return 0;
  double x[MAX_P];
  hold_and_pack(pb, u, x);
  return stall_is_optimum(pb, x, ftol);
}

/* Backend restarts after a stop that left a Gauss-Newton step worth taking (resume). */
#define MAX_RESUMES 8
/* The longest multiple of the Gauss-Newton step a leap tries. */
#define LEAP_MAX 64.0

/* The cost at free point x (one pass over the rows). */
static int cost_at(problem *pb, const double *x, double *cost) {
  const size_t m = deap__solver_rows(pb);
  double *r = malloc(m * sizeof *r);
  int rc = r ? deap__fit_residual(x, r, pb) : DEAP_ENOMEM;
  if (!rc) {
    *cost = 0;
    for (size_t k = 0; k < m; k++) *cost += 0.5 * r[k] * r[k];
  }
  free(r);
  return rc;
}

/* Along the Gauss-Newton step d from x (cost c0): x + t d for t = 1, 2, 4, ... LEAP_MAX while
 * the cost keeps falling, x moved to the lowest (left alone when t = 1 already raises the cost).
 * Where the residuals' own curvature is negative along the step (a large-residual fit: the
 * Gauss-Newton model then holds only part of the curvature and underestimates the gain), the
 * minimum along d lies beyond t = 1, and a damped step, shorter still, creeps towards it. */
static void leap(problem *pb, double *x, const double *d, double c0) {
  const size_t nf = pb->n_free;
  double best = c0, t_best = 0, xt[MAX_P];
  for (double t = 1; t <= LEAP_MAX; t *= 2) {
    for (size_t i = 0; i < nf; i++) xt[i] = x[i] + t * d[i];
    double c;
    if (cost_at(pb, xt, &c) || !(c < best)) break;
    best = c;
    t_best = t;
  }
  for (size_t i = 0; i < nf; i++) x[i] += t_best * d[i];
}

/* A stop the backend called converged (its ftol, xtol or gtol test) is the optimum only when
 * the Gauss-Newton step left is below STALL_MAX_SE standard errors (the bound of the settle rule
 * and of stall_is_optimum): a relative cost change below ftol is also what a solve creeping with
 * a large damping shows (the 1d5-out fold of the shared VHB files stopped so with a step that
 * promised 5 % of the cost). Otherwise leap along that step and restart the backend there (its
 * damping reset), at most MAX_RESUMES times; a stop that still leaves such a step is reported
 * not converged, with the step's length in its termination. */
static void resume(problem *pb, const deap_fit_options *opt, double *u, deap_lsq_summary *sum,
                   int *total_iter) {
  if (pb->n_free == 0 || pb->n_res <= pb->n_p) return;
  for (int k = 0;; k++) {
    double x[MAX_P], A[MAX_P * MAX_P], g[MAX_P], d[MAX_P], cost;
    hold_and_pack(pb, u, x);
    if (gn_model(pb, x, A, g, &cost)) return;
    const double gain = deap__lsq_gn_step(A, g, pb->n_free, d);
    /* (a cost at the rounding level of the data is solved: no model step means anything there) */
    if (!(gain > se_gain(pb) * cost) || cost <= 1e-26 * (double)pb->n_res) return;
    if (k == MAX_RESUMES || !sum->converged) {
      char why[sizeof sum->termination];
      deap__strlcpy(why, sum->termination, 64);
      sum->converged = 0;
      snprintf(sum->termination, sizeof sum->termination, "%.40s, a Gauss-Newton step of %.2g "
               "SE left (gain %.2g of cost): not an optimum", why,
               sqrt(gain / cost * (double)(pb->n_res - pb->n_p)), gain / cost);
      return;
    }
    leap(pb, x, d, cost);
    deap__unpack(pb, x, u);
    deap_lsq_summary s2;
    deap_error e2;
    if (solve_free(pb, opt, u, &s2, &e2)) {
      sum->converged = 0;
      snprintf(sum->termination, sizeof sum->termination, "restart failed: %.100s", e2.message);
      return;
    }
    *total_iter += s2.iterations;
    const double gained = cost - s2.final_cost * pb->res_scale * pb->res_scale;
    *sum = s2;
    if (sum->converged && !(gained > se_gain(pb) * cost)) {
      /* the leap and the restarted backend together gained less than a 0.05-SE step promises:
       * the model's promise is not there to take (the cost is not smooth at that scale, or the
       * Gauss-Newton model is wrong along a nearly unidentifiable direction), as for
       * stall_is_optimum's second verdict; the tensile-only fold of the demo files at 2 terms
       * is such a case (its cost within 3e-10 of an lm solve to 1e-14) */
      snprintf(sum->termination, sizeof sum->termination, "%.40s, a restart gained under 0.05 SE "
               "of the Gauss-Newton step's promise", s2.termination);
      return;
    }
  }
}

int deap__solve_from(problem *pb, const deap_fit_options *opt, double *u, deap_lsq_summary *sum,
                      deap_error *err) {
  free_all(pb);
  pb->best_cost = pb->prev_best_cost = INFINITY;
  if (pb->K == 0) return solve_free(pb, opt, u, sum, err);
  /* A short first pass lets parameters run onto their constraints; they are then held there and
   * the solve continues with the full iteration budget. */
  deap_fit_options o1 = *opt;
  o1.lsq.max_iterations = opt->lsq.max_iterations < 30 ? opt->lsq.max_iterations : 30;
  int rc = solve_free(pb, &o1, u, sum, err);
  if (rc) return rc;
  int total_iter = sum->iterations;
  const double initial = sum->initial_cost;
  for (int pass = 0; pass < 4; pass++) {
    const int snapped = snap_to_bounds(pb, u);
    if (pass > 0 && !snapped && sum->converged) break;
    if (pass == 0 && !snapped && !sum->converged && sum->iterations == o1.lsq.max_iterations &&
        settled(pb, u, opt->lsq.ftol)) {
      sum->converged = 1;
      deap__strlcpy(sum->termination, "settled: the Gauss-Newton step left and the last step's "
                    "gain are below 0.05 standard errors", sizeof sum->termination);
      break;
    }
    if (pb->n_free == 0 || pb->n_res <= pb->n_free) break;
    deap_lsq_summary s2;
    deap_error e2;
    if (solve_free(pb, opt, u, &s2, &e2)) break;
    total_iter += s2.iterations;
    *sum = s2;
    if (sum->converged && !snap_to_bounds(pb, u)) break;
  }
  if (sum->converged) resume(pb, opt, u, sum, &total_iter);
  sum->initial_cost = initial;
  sum->iterations = total_iter;
  return DEAP_OK;
}

/* The relaxation times of the first start: variable projection (deap__varpro_taus) from the best
 * of several shifted log grids (one linear solve each). Both only look for the basin of the
 * optimum, which the full solve then polishes on every row, so on a problem with more than
 * DEAP_MAX_ROWS_PRONY rows in some file they run on the files' row selection under that cap
 * (the selection --max-rows makes): each of their hundreds of linear solves then covers a few
 * thousand rows per file instead of every row. */
static void start_taus(problem *pb, const deap_fit_options *opt, const deap_material *shape,
                       double *tau) {
  problem sub, *ps = pb;
  int big = 0;
  for (size_t b = 0; b < pb->n_blocks; b++) big |= pb->blocks[b].n_res > DEAP_MAX_ROWS_PRONY;
  if (big) {
    const deap_record *recs[DEAP_MAX_INPUTS];
    for (size_t b = 0; b < pb->n_blocks; b++) recs[b] = pb->blocks[b].rec;
    deap_fit_options o = *opt;
    o.max_rows_per_file = DEAP_MAX_ROWS_PRONY;
    if (deap__problem_build(recs, pb->n_blocks, &o, pb->K, 1, &sub, NULL) == DEAP_OK) ps = &sub;
  }
  const double w = ps->ln_hi - ps->ln_lo;
  double best_c2 = INFINITY, cand[DEAP_MAX_PRONY];
  for (int g = 0; g < 5; g++) {
    for (int k = 0; k < ps->K; k++) cand[k] = exp(ps->ln_lo + w * (0.05 + 0.9 * (k + 0.1 + 0.2 * g) / ps->K));
    double c2;
    if (!deap__prony_linear_start(ps, shape, cand, &c2, NULL, NULL) && c2 < best_c2) {
      best_c2 = c2;
      memcpy(tau, cand, sizeof cand);
    }
  }
  deap__varpro_taus(ps, shape, tau, 60 * ps->K);
  if (big) deap__problem_free(&sub);
}

int deap__fit_fixed_K(problem *pb, const deap_fit_options *opt, const double Cstart[3],
                       candidate *best, deap_error *err) {
  best->ok = 0;
  best->K = pb->K;
  best->cost = INFINITY;
  const int n_starts = pb->K > 0 ? (opt->n_starts > 0 ? opt->n_starts : 1) : 1;
  int last_rc = 0;
  deap_error last_err;
  deap_error_clear(&last_err);
  for (int s = 0; s < n_starts; s++) {
    /* the start's linear solve needs the formulation (sigma stays linear in g) but not the
     * slack (which is not) */
    deap_material mat = {.C10 = Cstart[0], .C20 = Cstart[1], .C30 = Cstart[2], .n_prony = 0,
                         .formulation = pb->formulation};
    double sigma0[DEAP_MAX_INPUTS] = {0};
    if (pb->K > 0) {
      /* log-spaced taus across the window, shifted by a fraction of a spacing per start */
      double tau[DEAP_MAX_PRONY];
      const double w = pb->ln_hi - pb->ln_lo;
      for (int k = 0; k < pb->K; k++) {
        double z = (k + 0.5 + (s - (n_starts - 1) * 0.5) / (double)(n_starts + 1)) / pb->K;
        tau[k] = exp(pb->ln_lo + w * (0.05 + 0.9 * z));
      }
      const deap_material shape = mat;
      /* The first start: variable projection from the best of several shifted grids (cheap:
       * one linear solve each); further starts (--starts) are plain shifted grids. */
      if (s == 0) start_taus(pb, opt, &shape, tau);
      int rc = deap__prony_linear_start(pb, &shape, tau, NULL, &mat, sigma0);
      if (rc) return DEAP_FAIL(err, rc, "Prony start: linear solve failed (%s)", deap_strerror(rc));
    }
    double u[MAX_P];
    deap__phys_to_u(pb, &mat, sigma0, u, 1);
    deap_lsq_summary sum;
    int rc = deap__solve_from(pb, opt, u, &sum, &last_err);
    if (opt->log && pb->K > 0)
      fprintf(opt->log, "  K=%d start %d: cost %.6g, %d iterations, %s\n", pb->K, s + 1,
              rc ? NAN : sum.final_cost, rc ? 0 : sum.iterations, rc ? last_err.message : sum.termination);
    if (rc) {
      last_rc = rc;
      continue;
    }
    if (sum.final_cost < best->cost) {
      best->cost = sum.final_cost;
      memcpy(best->u, u, pb->n_p * sizeof *u);
      best->summary = sum;
      best->ok = 1;
    }
  }
  if (!best->ok) {
    if (err) *err = last_err;
    return last_rc ? last_rc : DEAP_ESOLVER;
  }
  return DEAP_OK;
}

double deap__criterion_score(deap_criterion c, double cost, size_t n, size_t k) {
  const double rss = 2 * cost;
  const double nn = (double)n, kk = (double)k;
  if (c == DEAP_CRIT_BIC) return nn * log(rss / nn) + kk * log(nn);
  return nn * log(rss / nn) + 2 * kk + (nn - kk - 1 > 0 ? 2 * kk * (kk + 1) / (nn - kk - 1) : INFINITY);
}
