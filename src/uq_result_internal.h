/* The layout of the uncertainty result behind the opaque deap_uq_result of
 * deapfit/uncertainty.h. Private: the library and the in-tree CLI, tests and tools include it; an
 * embedder uses the getters (src/uq_result_access.c). */
#ifndef DEAP_UQ_RESULT_INTERNAL_H
#define DEAP_UQ_RESULT_INTERNAL_H

#include "deapfit/uncertainty.h"
#include "sim_result_internal.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The propagation of one distribution through one scene. */
struct deap_uq_result {
  deap_uq_method method;        /* of the parameter distribution */
  size_t n_params;
  int n_samples;                /* Monte Carlo samples drawn */
  int n_failed;                 /* samples whose simulation failed (no equilibrium, error) */
  int n_over_budget;            /* of those, samples stopped by their step budget */
  long sample_max_steps;        /* that budget, ODE steps (0 = none) */
  int stopped_early;            /* the Monte Carlo stopped once more than 1 - DEAP_UQ_MIN_SAMPLE_SHARE
                                   of the samples had failed (no interval could be given):
                                   n_failed is then that bound + 1, n_over_budget 0 (not counted)
                                   and limit_fraction NAN, whatever the thread count */
  double limit_fraction[DEAP_N_LIMITS]; /* share of samples that crossed each limit */
  deap_uq_output out[DEAP_UQ_N_OUTPUTS];
  deap_uq_extrapolation extrapolation;
  deap_sim_result centre;       /* the simulation at the centre parameters */
  int centre_status;            /* deap_simulate's status there (0 or DEAP_EUNSTABLE) */
  int mc_quasi_static;          /* the Monte Carlo samples ran quasi-static (see mc_reduce_tol) */
  double mc_reduction_shift;    /* largest sd of the inertia effect / sd_delta over the outputs;
                                   NAN = not tried */
};

#ifdef __cplusplus
}
#endif
#endif
