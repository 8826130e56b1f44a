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

/* Backend entry points. They are only called by src/lsq.c after the problem and options were
 * validated, jacobian kind resolved (analytic only when problem->jacobian != NULL), x copied,
 * and summary zeroed. Same contract as deap_lsq_backend.solve otherwise. */
int deap_lsq_gsl_solve(const deap_lsq_problem *problem, const deap_lsq_options *options,
                       double *x, deap_lsq_summary *summary, deap_error *err);
int deap_lsq_lm_solve(const deap_lsq_problem *problem, const deap_lsq_options *options,
                      double *x, deap_lsq_summary *summary, deap_error *err);
int deap_lsq_ceres_solve(const deap_lsq_problem *problem, const deap_lsq_options *options,
                         double *x, deap_lsq_summary *summary, deap_error *err);

/* Doubles of scratch deap_lsq_numeric_jacobian needs for a problem. */
size_t deap_lsq_numeric_work_size(const deap_lsq_problem *problem);

/* Finite-difference Jacobian (kind DEAP_JAC_FORWARD or DEAP_JAC_CENTRAL) of problem->residual
 * at x into J (row-major n x p). r0 = residual at x, or NULL (then evaluated here when needed).
 * Steps stay inside the problem's bounds (one-sided near a bound). work holds
 * deap_lsq_numeric_work_size() doubles. *n_evals (may be NULL) is increased by the number of
 * residual calls. Returns 0 or the first nonzero value a residual call returned. */
int deap_lsq_numeric_jacobian(const deap_lsq_problem *problem, deap_jacobian_kind kind,
                              const double *x, const double *r0, double *J, double *work,
                              int *n_evals);

#ifdef __cplusplus
}
#endif
#endif
