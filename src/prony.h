/* Private: helpers for Prony-series identification (window, non-negative least squares). */
#ifndef DEAP_PRONY_H
#define DEAP_PRONY_H

#include "deapfit/record.h"
#include <stddef.h>

/* Window of relaxation times [tau_min, tau_max] (s) the record can resolve: tau_min from the
 * ramp time (time from start to peak stretch) and the sampling step, tau_max from the test
 * duration. For a record without stretch (ideal step), tau_min from the sampling step. */
void deap__prony_window(const deap_record *rec, double *tau_min, double *tau_max);

/* Lawson-Hanson non-negative least squares: min ||A x - b||_2 subject to x >= 0.
 * A is m x n row-major (not modified), b has m entries, x receives n. rnorm (may be NULL)
 * receives the residual 2-norm. Returns 0, DEAP_ENOMEM, or DEAP_ENOCONV after 3n iterations. */
int deap__nnls(const double *A, size_t m, size_t n, const double *b, double *x, double *rnorm);

#endif
