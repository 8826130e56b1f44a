/* The "gsl" least-squares backend: GSL multifit_nlinear trust region, Levenberg-Marquardt
 * (optionally with geodesic acceleration), More scaling, our own iteration loop so that the
 * ftol test (compiled out in GSL 2.7's gsl_multifit_nlinear_test) is honoured. */
#include "deapfit/lsq.h"
#include "internal.h"
#include "lsq_backend.h"

#include <gsl/gsl_blas.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* What the GSL callbacks need; lives on the solve's stack. */
typedef struct gsl_context {
  const deap_lsq_problem *problem;
  deap_jacobian_kind jacobian;
  double *fd_work;        /* finite-difference scratch, NULL for analytic Jacobians */
  int fd_evals;           /* residual calls made by finite differences */
  int callback_rc;        /* first nonzero value a user callback returned */
  const char *callback;   /* "residual" or "jacobian": which one failed */
  int nonfinite;          /* residual evaluations that returned inf or NaN */
} gsl_context;

/* GSL 2.7's trust-region step accepts a trial point whose residuals are NaN (its ratio test
 * does not reject NaN), so non-finite residuals are replaced by this value: a cost of
 * 1/2 n 1e300, far above any real one, which the ratio test then rejects. */
#define NONFINITE_RESIDUAL 1e150

static int record_failure(gsl_context *ctx, int rc, const char *which) {
  if (!ctx->callback_rc) {
    ctx->callback_rc = rc;
    ctx->callback = which;
  }
  return GSL_EBADFUNC;
}

static int gsl_residual(const gsl_vector *x, void *params, gsl_vector *f) {
  gsl_context *ctx = params;
  if (x->stride != 1 || f->stride != 1) return GSL_EBADLEN;
  int rc = ctx->problem->residual(x->data, f->data, ctx->problem->user_data);
  if (rc) return record_failure(ctx, rc, "residual");
  if (!deap__all_finite(f->data, f->size)) {
    ctx->nonfinite++;
    for (size_t i = 0; i < f->size; i++) f->data[i] = NONFINITE_RESIDUAL;
  }
  return GSL_SUCCESS;
}

static int gsl_jacobian(const gsl_vector *x, void *params, gsl_matrix *J) {
  gsl_context *ctx = params;
  const deap_lsq_problem *pb = ctx->problem;
  if (x->stride != 1 || J->tda != pb->n_params) return GSL_EBADLEN;
  if (ctx->jacobian == DEAP_JAC_ANALYTIC) {
    int rc = pb->jacobian(x->data, NULL, J->data, pb->user_data);
    return rc ? record_failure(ctx, rc, "jacobian") : GSL_SUCCESS;
  }
  int rc = deap__lsq_numeric_jacobian(pb, ctx->jacobian, x->data, NULL, J->data, ctx->fd_work,
                                     &ctx->fd_evals);
  return rc ? record_failure(ctx, rc, "residual") : GSL_SUCCESS;
}

/* 1/2 |f|^2 by a plain sum: gslcblas' dnrm2 rescales at every element and was the single
 * largest cost of a 3-parameter solve at 1e4 residuals. Falls back to dnrm2 only when the
 * plain sum overflows (|f_i| > ~1e154). */
static double half_squared_norm(const gsl_vector *f) {
  double sum = 0.0;
  for (size_t i = 0; i < f->size; i++) sum += f->data[i * f->stride] * f->data[i * f->stride];
  if (isfinite(sum)) return 0.5 * sum;
  double norm = gsl_blas_dnrm2(f);
  return 0.5 * norm * norm;
}

static int matrix_finite(const gsl_matrix *J) {
  for (size_t i = 0; i < J->size1; i++)
    if (!deap__all_finite(J->data + i * J->tda, J->size2)) return 0;
  return 1;
}

/* Nonzero when every column of J is orthogonal to f up to 1e-8 (or f vanishes). */
/* J^T J and J^T f at the current point for deap__lsq_at_roundoff (p <= DEAP_LSQ_MAX_PARAMS). */
static int at_roundoff(const gsl_matrix *J, const gsl_vector *f, double cost, double ftol) {
  const size_t n = J->size1, p = J->size2;
  double A[DEAP_LSQ_MAX_PARAMS * DEAP_LSQ_MAX_PARAMS] = {0}, g[DEAP_LSQ_MAX_PARAMS] = {0};
  for (size_t i = 0; i < n; i++) {
    const double *Ji = J->data + i * J->tda, fi = gsl_vector_get(f, i);
    for (size_t a = 0; a < p; a++) {
      g[a] += Ji[a] * fi;
      for (size_t b = 0; b <= a; b++) A[a * p + b] += Ji[a] * Ji[b];
    }
  }
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b < a; b++) A[b * p + a] = A[a * p + b];
  return deap__lsq_at_roundoff(A, g, p, n, cost, ftol);
}

static int gsl_status_error(const gsl_context *ctx, int status, const char *stage,
                            deap_error *err) {
  if (ctx->callback_rc)
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq gsl: %s callback returned %d (%s)", ctx->callback,
                     ctx->callback_rc, stage);
  if (status == GSL_ENOMEM)
    return DEAP_FAIL(err, DEAP_ENOMEM, "lsq gsl: out of memory (%s)", stage);
  return DEAP_FAIL(err, DEAP_ESOLVER, "lsq gsl: %s (GSL status %d, %s)", gsl_strerror(status),
                   status, stage);
}

/* (J^T J)^-1 at the optimum from GSL's pivoted QR of J. Columns GSL finds dependent
 * (|R_kk| <= rcond |R_11|) come back as zero rows: then the covariance is reported missing. */
static void covariance(const gsl_matrix *J, double *out, deap_lsq_summary *s) {
  const size_t p = J->size2;
  gsl_matrix_view cov = gsl_matrix_view_array(out, p, p);
  if (gsl_multifit_nlinear_covar(J, DEAP_LSQ_COV_MIN_RCOND_J, &cov.matrix) != GSL_SUCCESS)
    return;
  for (size_t j = 0; j < p; j++)
    if (!(out[j * p + j] > 0.0)) return;
  s->covariance_ok = 1;
}

int deap__lsq_gsl_solve(const deap_lsq_problem *pb, const deap_lsq_options *opt, double *x,
                       deap_lsq_summary *s, deap_error *err) {
  deap__gsl_quiet();
  const size_t n = pb->n_residuals, p = pb->n_params;
  gsl_context ctx = {.problem = pb, .jacobian = opt->jacobian};
  if (opt->jacobian != DEAP_JAC_ANALYTIC) {
    ctx.fd_work = malloc(deap__lsq_numeric_work_size(pb) * sizeof *ctx.fd_work);
    if (!ctx.fd_work) return DEAP_FAIL(err, DEAP_ENOMEM, "lsq gsl: out of memory");
  }

  gsl_multifit_nlinear_parameters params = gsl_multifit_nlinear_default_parameters();
  params.trs = opt->geodesic ? gsl_multifit_nlinear_trs_lmaccel : gsl_multifit_nlinear_trs_lm;
  params.scale = gsl_multifit_nlinear_scale_more;
  params.solver = opt->linear_solver == DEAP_LSQ_CHOLESKY ? gsl_multifit_nlinear_solver_cholesky
                                                           : gsl_multifit_nlinear_solver_qr;
  gsl_multifit_nlinear_fdf fdf = {
      .f = gsl_residual, .df = gsl_jacobian, .fvv = NULL, .n = n, .p = p, .params = &ctx};

  int rc = DEAP_OK;
  gsl_multifit_nlinear_workspace *w = gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust,
                                                                 &params, n, p);
  if (!w) {
    free(ctx.fd_work);
    return DEAP_FAIL(err, DEAP_ENOMEM, "lsq gsl: cannot allocate a %zu x %zu workspace", n, p);
  }
  gsl_vector_view x0 = gsl_vector_view_array(x, p);
  int status = gsl_multifit_nlinear_init(&x0.vector, &fdf, w);
  if (status) {
    rc = gsl_status_error(&ctx, status, "at the initial point", err);
    goto done;
  }
  const gsl_vector *f = gsl_multifit_nlinear_residual(w);
  double cost = half_squared_norm(f);
  s->initial_cost = cost;
  if (ctx.nonfinite || !isfinite(cost)) {
    rc = DEAP_FAIL(err, DEAP_ESOLVER, "lsq gsl: residuals are not finite at the initial point");
    goto done;
  }
  if (!matrix_finite(gsl_multifit_nlinear_jac(w))) {
    rc = DEAP_FAIL(err, DEAP_ESOLVER, "lsq gsl: Jacobian is not finite at the initial point");
    goto done;
  }

  const char *why = "iteration limit reached";
  for (int iter = 0; iter < opt->max_iterations; iter++) {
    status = gsl_multifit_nlinear_iterate(w);
    if (status == GSL_ENOPROG) {
      /* 15 consecutive rejected steps: the trust region collapsed without finding a lower
       * cost. At an optimum this is the roundoff floor, elsewhere a stall. Tell them apart by
       * the scale-free stationarity measure max_j |J_j . f| / (|J_j| |f|), the cosine between
       * the residual and each column of J: at a least-squares optimum it is roundoff. */
      /* (or the residual fell to roundoff of the data: 12 orders below the start) */
      if (at_roundoff(gsl_multifit_nlinear_jac(w), f, half_squared_norm(f), opt->ftol) ||
          half_squared_norm(f) <= 1e-24 * s->initial_cost) {
        s->converged = 1;
        why = "stationary to roundoff: no step lowers the cost (GSL_ENOPROG)";
      } else {
        why = "no further progress: every trial step raised the cost (GSL_ENOPROG)";
      }
      break;
    }
    if (status) {
      rc = gsl_status_error(&ctx, status, "while iterating", err);
      goto done;
    }
    double new_cost = half_squared_norm(f);
    int info = 0;
    if (gsl_multifit_nlinear_test(opt->xtol, opt->gtol, 0.0, &info, w) == GSL_SUCCESS) {
      s->converged = 1;
      why = info == 1 ? "small step (xtol)" : "small gradient (gtol)";
      cost = new_cost;
      break;
    }
    /* Steps are only accepted when they lower the cost, so cost - new_cost >= 0. */
    if (cost - new_cost <= opt->ftol * cost) {
      s->converged = 1;
      why = "small relative cost decrease (ftol)";
      cost = new_cost;
      break;
    }
    cost = new_cost;
  }
  cost = half_squared_norm(f);
  if (!matrix_finite(gsl_multifit_nlinear_jac(w))) {
    rc = DEAP_FAIL(err, DEAP_ESOLVER, "lsq gsl: Jacobian is not finite at the final point");
    goto done;
  }
  memcpy(x, gsl_multifit_nlinear_position(w)->data, p * sizeof *x);
  s->final_cost = cost;
  s->iterations = (int)gsl_multifit_nlinear_niter(w);
  s->n_residual_evals = (int)(fdf.nevalf + fdf.nevalfvv) + ctx.fd_evals;
  s->n_jacobian_evals = (int)fdf.nevaldf;
  deap__strlcpy(s->termination, why, sizeof s->termination);
  if (opt->covariance) covariance(gsl_multifit_nlinear_jac(w), opt->covariance, s);

done:
  gsl_multifit_nlinear_free(w);
  free(ctx.fd_work);
  return rc;
}
