/* deapfit: nonlinear least squares, min_x 1/2 sum_i r_i(x)^2, through interchangeable backends
 * (GSL multifit_nlinear, Ceres Solver, and "lm", our own normal-equations Levenberg-Marquardt
 * for tall problems) fed from one problem description. */
#ifndef DEAPFIT_LSQ_H
#define DEAPFIT_LSQ_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Residual callback: fill r[n_residuals] at x[n_params]. Return 0, nonzero to abort the solve. */
typedef int (*deap_residual_fn)(const double *x, double *r, void *user_data);
/* Jacobian callback: fill J (n_residuals x n_params, row-major, J[i*n_params+j] = dr_i/dx_j).
 * r is also filled when not NULL (many models get both in one pass). Return 0 or nonzero. */
typedef int (*deap_jacobian_fn)(const double *x, double *r, double *J, void *user_data);

/* One problem, shared by every backend. */
typedef struct deap_lsq_problem {
  size_t n_residuals;
  size_t n_params;
  deap_residual_fn residual;
  deap_jacobian_fn jacobian;  /* NULL: the backend differentiates numerically */
  const double *lower;        /* n_params bounds or NULL (= -inf); honoured by backends that
                                 support bounds (ceres); "gsl" and "lm" reject a problem with
                                 bounds */
  const double *upper;        /* n_params or NULL (= +inf) */
  const double *x_scale;      /* n_params typical magnitudes or NULL (= auto) */
  void *user_data;
} deap_lsq_problem;

/* How the Jacobian is obtained. */
typedef enum deap_jacobian_kind {
  DEAP_JAC_ANALYTIC = 0,   /* the problem's jacobian callback */
  DEAP_JAC_FORWARD = 1,    /* forward differences of residual */
  DEAP_JAC_CENTRAL = 2     /* central differences of residual */
} deap_jacobian_kind;

/* How each trust-region step's linear least-squares subproblem is solved ("gsl", "ceres"; "lm"
 * ignores it: Cholesky of the normal equations, QR of J when those are ill-conditioned). */
typedef enum deap_lsq_linear_solver {
  DEAP_LSQ_QR = 0,        /* QR of J (gsl: pivoted QR; ceres: DENSE_QR): accurate to cond(J) */
  DEAP_LSQ_CHOLESKY = 1   /* Cholesky of J^T J (ceres: DENSE_NORMAL_CHOLESKY): about 2x faster
                             for n >> p, but accurate only to cond(J)^2 */
} deap_lsq_linear_solver;

/* Solver options. Start from deap_lsq_default_options(). */
typedef struct deap_lsq_options {
  int max_iterations;          /* default 200 */
  double ftol;                 /* relative cost decrease tolerance, default 1e-14 */
  double xtol;                 /* relative step tolerance, default 1e-14 */
  double gtol;                 /* gradient tolerance, default 1e-14 */
  deap_jacobian_kind jacobian; /* default analytic (falls back to forward if NULL) */
  int geodesic;                /* gsl: nonzero = lm with geodesic acceleration */
  deap_lsq_linear_solver linear_solver; /* default DEAP_LSQ_QR */
  double *covariance;          /* NULL (default): none; else a caller-owned buffer of
                                  covariance_len >= n_params^2 doubles (DEAP_EINVAL if smaller)
                                  that receives (J^T J)^-1 at the optimum, row-major, not yet
                                  scaled by the residual variance; valid only when
                                  summary.covariance_ok (0 when J is rank deficient) */
  size_t covariance_len;
} deap_lsq_options;

DEAP_API deap_lsq_options deap_lsq_default_options(void);

#define DEAP_LSQ_MAX_PARAMS 64

/* What a solve did. */
typedef struct deap_lsq_summary {
  int iterations;
  int n_residual_evals;
  int n_jacobian_evals;
  double initial_cost;        /* 1/2 sum r^2 at the start */
  double final_cost;          /* 1/2 sum r^2 at the returned x */
  int converged;              /* nonzero if a tolerance was met (not an iteration cap) */
  char termination[128];      /* the backend's reason, e.g. "small step (xtol)" */
  int covariance_ok;          /* options.covariance was given and holds the covariance */
} deap_lsq_summary;

/* A backend as a descriptor. solve() refines x in place; returns 0 when it ran to a normal
 * termination (converged or iteration cap: see summary->converged), else a status with err set. */
typedef struct deap_lsq_backend {
  const char *name;     /* "gsl", "ceres", "lm" */
  const char *summary;  /* one line for --help */
  int supports_bounds;
  int (*solve)(const deap_lsq_problem *problem, const deap_lsq_options *options, double *x,
               deap_lsq_summary *summary, deap_error *err);
} deap_lsq_backend;

/* Backend by name; NULL if unknown. */
DEAP_API const deap_lsq_backend *deap_lsq_backend_find(const char *name);
/* The i-th backend, NULL past the end (for listing). */
DEAP_API const deap_lsq_backend *deap_lsq_backend_at(size_t i);

/* Validate the problem, then run the named backend. */
DEAP_API int deap_lsq_solve(const char *backend, const deap_lsq_problem *problem,
                            const deap_lsq_options *options, double *x, deap_lsq_summary *summary,
                            deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
