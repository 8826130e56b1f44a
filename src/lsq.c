/* Nonlinear least squares: options, the backend table, problem validation shared by every
 * backend, the finite-difference Jacobian every backend uses, and the test that tells a
 * backend's stop without progress at an optimum from a stall. */
#include "deapfit/lsq.h"
#include "internal.h"
#include "lsq_backend.h"

#include <gsl/gsl_eigen.h>
#include <gsl/gsl_matrix.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

deap_lsq_options deap_lsq_default_options(void) {
  return (deap_lsq_options){
      .max_iterations = 200,
      .ftol = 1e-14,
      .xtol = 1e-14,
      .gtol = 1e-14,
      .jacobian = DEAP_JAC_ANALYTIC,
      .geodesic = 0,
      .linear_solver = DEAP_LSQ_QR,
      .covariance = NULL,
      .covariance_len = 0,
  };
}

static int validate(const char *name, int supports_bounds, const deap_lsq_problem *pb,
                    const deap_lsq_options *opt, const double *x, deap_error *err) {
  if (!pb) return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: no problem given", name);
  if (!x) return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: no parameter vector given", name);
  if (pb->n_params < 1 || pb->n_params > DEAP_LSQ_MAX_PARAMS)
    return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: n_params = %zu, expected 1..%d", name,
                     pb->n_params, DEAP_LSQ_MAX_PARAMS);
  if (pb->n_residuals < pb->n_params)
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "lsq %s: %zu residuals for %zu parameters: need at least as many "
                     "residuals as parameters", name, pb->n_residuals, pb->n_params);
  if (!pb->residual)
    return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: residual callback is NULL", name);
  if (opt->max_iterations < 0)
    return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: max_iterations = %d, expected >= 0", name,
                     opt->max_iterations);
  const double tol[3] = {opt->ftol, opt->xtol, opt->gtol};
  const char *tol_name[3] = {"ftol", "xtol", "gtol"};
  for (int k = 0; k < 3; k++)
    if (!(tol[k] >= 0.0) || !isfinite(tol[k]))
      return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: %s = %g, expected a finite value >= 0", name,
                       tol_name[k], tol[k]);
  if (opt->jacobian != DEAP_JAC_ANALYTIC && opt->jacobian != DEAP_JAC_FORWARD &&
      opt->jacobian != DEAP_JAC_CENTRAL)
    return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: unknown jacobian kind %d", name,
                     (int)opt->jacobian);
  if (opt->linear_solver != DEAP_LSQ_QR && opt->linear_solver != DEAP_LSQ_CHOLESKY)
    return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: unknown linear solver %d", name,
                     (int)opt->linear_solver);
  const size_t p = pb->n_params;
  if (opt->covariance && opt->covariance_len < p * p)
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "lsq %s: covariance buffer of %zu doubles, expected at least %zu (n_params^2)",
                     name, opt->covariance_len, p * p);
  for (size_t j = 0; j < p; j++)
    if (!isfinite(x[j]))
      return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: initial x[%zu] = %g is not finite", name, j,
                       x[j]);
  if (pb->x_scale)
    for (size_t j = 0; j < p; j++)
      if (!(pb->x_scale[j] > 0.0) || !isfinite(pb->x_scale[j]))
        return DEAP_FAIL(err, DEAP_EINVAL, "lsq %s: x_scale[%zu] = %g, expected finite > 0",
                         name, j, pb->x_scale[j]);
  if (pb->lower || pb->upper) {
    if (!supports_bounds)
      return DEAP_FAIL(err, DEAP_EINVAL,
                       "lsq %s: this backend does not support bounds (use \"ceres\")", name);
    for (size_t j = 0; j < p; j++) {
      double lo = pb->lower ? pb->lower[j] : -INFINITY;
      double hi = pb->upper ? pb->upper[j] : INFINITY;
      if (isnan(lo) || isnan(hi) || lo == INFINITY || hi == -INFINITY || !(lo < hi))
        return DEAP_FAIL(err, DEAP_EINVAL,
                         "lsq %s: bounds of x[%zu] are [%g, %g], expected lower < upper", name,
                         j, lo, hi);
      if (!(x[j] >= lo && x[j] <= hi))
        return DEAP_FAIL(err, DEAP_EINVAL,
                         "lsq %s: initial x[%zu] = %g lies outside its bounds [%g, %g]", name,
                         j, x[j], lo, hi);
    }
  }
  return DEAP_OK;
}

typedef int (*backend_impl)(const deap_lsq_problem *, const deap_lsq_options *, double *,
                            deap_lsq_summary *, deap_error *);

/* Every table entry goes through here, so a caller of backend->solve gets the same checks as
 * a caller of deap_lsq_solve. */
static int checked_solve(const char *name, int supports_bounds, backend_impl impl,
                         const deap_lsq_problem *pb, const deap_lsq_options *options,
                         double *x, deap_lsq_summary *summary, deap_error *err) {
  deap_lsq_options opt = options ? *options : deap_lsq_default_options();
  deap_lsq_summary local;
  if (!summary) summary = &local;
  memset(summary, 0, sizeof *summary);
  int rc = validate(name, supports_bounds, pb, &opt, x, err);
  if (rc) return rc;
  if (opt.jacobian == DEAP_JAC_ANALYTIC && !pb->jacobian) opt.jacobian = DEAP_JAC_FORWARD;

  /* The backend works on a copy: x is only changed by a successful solve. */
  double xw[DEAP_LSQ_MAX_PARAMS];
  memcpy(xw, x, pb->n_params * sizeof *xw);
  rc = impl(pb, &opt, xw, summary, err);
  if (rc) return rc;
  if (!deap__all_finite(xw, pb->n_params))
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq %s: solver returned a non-finite parameter", name);
  if (!isfinite(summary->final_cost))
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq %s: final cost %g is not finite", name,
                     summary->final_cost);
  if (summary->covariance_ok && !deap__all_finite(opt.covariance, pb->n_params * pb->n_params))
    summary->covariance_ok = 0;
  memcpy(x, xw, pb->n_params * sizeof *xw);
  return DEAP_OK;
}

static int solve_gsl(const deap_lsq_problem *pb, const deap_lsq_options *opt, double *x,
                     deap_lsq_summary *summary, deap_error *err) {
  return checked_solve("gsl", 0, deap__lsq_gsl_solve, pb, opt, x, summary, err);
}

static int solve_lm(const deap_lsq_problem *pb, const deap_lsq_options *opt, double *x,
                    deap_lsq_summary *summary, deap_error *err) {
  return checked_solve("lm", 0, deap__lsq_lm_solve, pb, opt, x, summary, err);
}

#ifdef DEAP_HAVE_CERES /* the CMake option DEAP_WITH_CERES */
static int solve_ceres(const deap_lsq_problem *pb, const deap_lsq_options *opt, double *x,
                       deap_lsq_summary *summary, deap_error *err) {
  return checked_solve("ceres", 1, deap__lsq_ceres_solve, pb, opt, x, summary, err);
}
#endif

/* The first entry is the default backend (name NULL in deap_lsq_solve). */
static const deap_lsq_backend backends[] = {
    {.name = "gsl",
     .summary = "GSL multifit_nlinear Levenberg-Marquardt (optionally geodesic), no bounds",
     .supports_bounds = 0,
     .solve = solve_gsl},
#ifdef DEAP_HAVE_CERES
    {.name = "ceres",
     .summary = "Ceres Solver trust-region Levenberg-Marquardt, dense QR, box bounds",
     .supports_bounds = 1,
     .solve = solve_ceres},
#endif
    {.name = "lm",
     .summary = "Levenberg-Marquardt on the normal equations (QR when ill-conditioned), fast for "
                "n >> p, no bounds",
     .supports_bounds = 0,
     .solve = solve_lm},
};

const deap_lsq_backend *deap_lsq_backend_at(size_t i) {
  return i < sizeof backends / sizeof backends[0] ? &backends[i] : NULL;
}

const deap_lsq_backend *deap_lsq_backend_find(const char *name) {
  if (!name) return NULL;
  for (size_t i = 0; i < sizeof backends / sizeof backends[0]; i++)
    if (strcmp(backends[i].name, name) == 0) return &backends[i];
  return NULL;
}

int deap_lsq_solve(const char *backend, const deap_lsq_problem *problem,
                   const deap_lsq_options *options, double *x, deap_lsq_summary *summary,
                   deap_error *err) {
  const deap_lsq_backend *b = backend ? deap_lsq_backend_find(backend) : &backends[0];
  if (!b) {
    if (summary) memset(summary, 0, sizeof *summary);
    char known[64] = "";
    for (size_t i = 0; i < sizeof backends / sizeof backends[0]; i++)
      snprintf(known + strlen(known), sizeof known - strlen(known), "%s%s", i ? ", " : "",
               backends[i].name);
    return DEAP_FAIL(err, DEAP_EINVAL, "unknown least-squares backend \"%s\" (known: %s)",
                     backend, known);
  }
  return b->solve(problem, options, x, summary, err);
}

size_t deap__lsq_numeric_work_size(const deap_lsq_problem *pb) {
  return pb->n_params + 3 * pb->n_residuals;
}

int deap__lsq_numeric_jacobian(const deap_lsq_problem *pb, deap_jacobian_kind kind,
                              const double *x, const double *r0, double *J, double *work,
                              int *n_evals) {
  const size_t n = pb->n_residuals, p = pb->n_params;
  double *xh = work, *r_plus = work + p, *r_minus = r_plus + n, *r_base = r_minus + n;
  int evals = 0, rc = 0;
  /* Steps: sqrt(eps) (forward) and cbrt(eps) (central) times the typical magnitude balance
   * truncation against rounding error (Dennis & Schnabel 1996, sec. 5.4). */
  const double rel_step = kind == DEAP_JAC_CENTRAL ? cbrt(DBL_EPSILON) : sqrt(DBL_EPSILON);
  memcpy(xh, x, p * sizeof *xh);
  for (size_t j = 0; j < p && !rc; j++) {
    double typical = fabs(x[j]);
    if (pb->x_scale && pb->x_scale[j] > typical) typical = pb->x_scale[j];
    if (typical == 0.0) typical = 1.0;
    double h = rel_step * typical;
    const double lo = pb->lower ? pb->lower[j] : -INFINITY;
    const double hi = pb->upper ? pb->upper[j] : INFINITY;
    int central = kind == DEAP_JAC_CENTRAL && x[j] - h >= lo && x[j] + h <= hi;
    if (!central && x[j] + h > hi) {
      /* One-sided into the box: the side with more room, shortened if the box is narrow. */
      if (x[j] - h < lo) h = hi - x[j] >= x[j] - lo ? hi - x[j] : -(x[j] - lo);
      else h = -h;
    }
    if (!central && !r0) {
      rc = pb->residual(x, r_base, pb->user_data);
      evals++;
      r0 = r_base;
      if (rc) break;
    }
    /* Use the step actually representable in floating point. */
    volatile double shifted = x[j] + h;
    h = shifted - x[j];
    xh[j] = shifted;
    rc = pb->residual(xh, r_plus, pb->user_data);
    evals++;
    if (!rc && central) {
      xh[j] = x[j] - h;
      rc = pb->residual(xh, r_minus, pb->user_data);
      evals++;
    }
    xh[j] = x[j];
    if (rc) break;
    if (central) {
      const double inv = 1.0 / (2.0 * h);
      for (size_t i = 0; i < n; i++) J[i * p + j] = (r_plus[i] - r_minus[i]) * inv;
    } else {
      const double inv = 1.0 / h;
      for (size_t i = 0; i < n; i++) J[i * p + j] = (r_plus[i] - r0[i]) * inv;
    }
  }
  if (n_evals) *n_evals += evals;
  return rc;
}

double deap__lsq_gn_step(const double *A, const double *g, size_t p, double *step) {
  double D[DEAP_LSQ_MAX_PARAMS];
  for (size_t j = 0; j < p; j++) D[j] = A[j * p + j] > 0.0 ? sqrt(A[j * p + j]) : 0.0;
  /* in the column-scaled variables (the same number, better conditioned) */
  double As[DEAP_LSQ_MAX_PARAMS * DEAP_LSQ_MAX_PARAMS], Vd[DEAP_LSQ_MAX_PARAMS * DEAP_LSQ_MAX_PARAMS],
      ed[DEAP_LSQ_MAX_PARAMS];
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b < p; b++)
      As[a * p + b] = D[a] > 0.0 && D[b] > 0.0 ? A[a * p + b] / (D[a] * D[b]) : (a == b);
  gsl_matrix_view Am = gsl_matrix_view_array(As, p, p), V = gsl_matrix_view_array(Vd, p, p);
  gsl_vector_view e = gsl_vector_view_array(ed, p);
  gsl_eigen_symmv_workspace *ws = gsl_eigen_symmv_alloc(p);
  if (!ws) return -1.0;
  const int bad = gsl_eigen_symmv(&Am.matrix, &e.vector, &V.matrix, ws) != 0;
  gsl_eigen_symmv_free(ws);
  if (bad) return -1.0;
  double emax = 0.0, gain = 0.0;
  for (size_t k = 0; k < p; k++) emax = fmax(emax, ed[k]);
  if (step)
    for (size_t j = 0; j < p; j++) step[j] = 0.0;
  for (size_t k = 0; k < p; k++) {
    if (!(ed[k] > 1e-14 * emax)) continue;
    double c = 0.0;
    for (size_t j = 0; j < p; j++) c += Vd[j * p + k] * (D[j] > 0.0 ? g[j] / D[j] : 0.0);
    gain += 0.5 * c * c / ed[k];
    if (step)
      for (size_t j = 0; j < p; j++)
        if (D[j] > 0.0) step[j] -= Vd[j * p + k] * (c / ed[k]) / D[j];
  }
  return gain;
}

int deap__lsq_at_roundoff(const double *A, const double *g, size_t p, size_t n, double cost,
                         double ftol) {
  if (!(cost > 0.0)) return 1;
  const double rnorm = sqrt(2.0 * cost);
  double worst = 0.0;
  for (size_t j = 0; j < p; j++) {
    const double D = A[j * p + j] > 0.0 ? sqrt(A[j * p + j]) : 0.0;
    if (D > 0.0) worst = fmax(worst, fabs(g[j]) / (D * rnorm));
  }
  if (worst <= DEAP_LSQ_STATIONARY_COS) return 1;
  const double gain = deap__lsq_gn_step(A, g, p, NULL);
  if (gain < 0.0) return 0;
  return gain <= fmax(ftol, DBL_EPSILON * sqrt((double)n)) * cost;
}
