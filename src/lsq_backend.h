/* Private interface between src/lsq.c (validation, backend table, numerical differentiation)
 * and the backends (src/lsq_gsl.c, src/lsq_lm.c, src/lsq_ceres.cc). */
#ifndef DEAP_LSQ_BACKEND_H
#define DEAP_LSQ_BACKEND_H

#include "deapfit/lsq.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Rank threshold shared by both backends' covariance: J is treated as rank deficient (and the
 * covariance reported as not computed) when sigma_min/sigma_max of J falls below this, i.e.
 * the reciprocal condition number of J^T J below 1e-14 (Ceres' documented default for
 * Covariance::Options::min_reciprocal_condition_number). */
#define DEAP_LSQ_COV_MIN_RCOND_JTJ 1e-14
#define DEAP_LSQ_COV_MIN_RCOND_J 1e-7

/* Deciding what a stop without progress means. A backend that can no longer lower the cost has
 * either reached the roundoff floor of an optimum (converged) or stalled elsewhere. It is the
 * floor when, with A = J^T J (full symmetric, row-major p x p) and g = J^T r at x and cost
 * = |r|^2 / 2 over n residuals:
 *  - every column of J is orthogonal to r to a cosine of DEAP_LSQ_STATIONARY_COS, or
 *  - the Gauss-Newton model itself promises at most max(ftol, eps sqrt(n)) of the cost:
 *    1/2 g^T A^+ g over the eigen-directions of the column-scaled A above 1e-14 of the largest.
 *    Even the best model step would then pass the ftol test of an accepted step (eps sqrt(n):
 *    the rounding of the cost sum itself). This catches optima where the cosine stays above
 *    1e-8 although no representable step lowers the cost (the joint fit of 305k rows stopped
 *    with a cosine above 1e-8 and a model gain of 5e-15 of the cost).
 * Returns 1 for the floor. */
#define DEAP_LSQ_STATIONARY_COS 1e-8
int deap__lsq_at_roundoff(const double *A, const double *g, size_t p, size_t n, double cost,
                         double ftol);
/* The Gauss-Newton model at a point (A = J^T J, g = J^T r as above): its gain 1/2 g^T A^+ g
 * (the cost decrease it promises), returned, and its step -A^+ g into step (p doubles; may be
 * NULL), both over the eigen-directions of the column-scaled A above 1e-14 of the largest (a
 * column of J that vanishes gets step 0). Returns -1 when the eigen-solve fails. */
double deap__lsq_gn_step(const double *A, const double *g, size_t p, double *step);

/* Backend entry points. They are only called by src/lsq.c after the problem and options were
 * validated, jacobian kind resolved (analytic only when problem->jacobian != NULL), x copied,
 * and summary zeroed. Same contract as deap_lsq_backend.solve otherwise. */
int deap__lsq_gsl_solve(const deap_lsq_problem *problem, const deap_lsq_options *options,
                       double *x, deap_lsq_summary *summary, deap_error *err);
int deap__lsq_lm_solve(const deap_lsq_problem *problem, const deap_lsq_options *options,
                      double *x, deap_lsq_summary *summary, deap_error *err);
int deap__lsq_ceres_solve(const deap_lsq_problem *problem, const deap_lsq_options *options,
                         double *x, deap_lsq_summary *summary, deap_error *err);

/* Doubles of scratch deap__lsq_numeric_jacobian needs for a problem. */
size_t deap__lsq_numeric_work_size(const deap_lsq_problem *problem);

/* Finite-difference Jacobian (kind DEAP_JAC_FORWARD or DEAP_JAC_CENTRAL) of problem->residual
 * at x into J (row-major n x p). r0 = residual at x, or NULL (then evaluated here when needed).
 * Steps stay inside the problem's bounds (one-sided near a bound). work holds
 * deap__lsq_numeric_work_size() doubles. *n_evals (may be NULL) is increased by the number of
 * residual calls. Returns 0 or the first nonzero value a residual call returned. */
int deap__lsq_numeric_jacobian(const deap_lsq_problem *problem, deap_jacobian_kind kind,
                              const double *x, const double *r0, double *J, double *work,
                              int *n_evals);

#ifdef __cplusplus
}
#endif
#endif
