/* Numerics of src/measure.c on plain arrays (src/measure_numeric.c): statistics of a segment, a
 * channel's quantisation step, the sampling-aware integral of a current and a straight-line fit
 * with noise in x. Private to the library. */
#ifndef DEAPFIT_MEASURE_INTERNAL_H
#define DEAPFIT_MEASURE_INTERNAL_H

#include <stddef.h>

/* Mean of x over [from, to) into *mean, its sample standard deviation into *sd (may be NULL;
 * 0 for one value). */
void deap__trace_mean_sd(const double *x, size_t from, size_t to, double *mean, double *sd);

/* The smallest non-zero step between consecutive rows when 90 % of the n values are whole
 * multiples of it (a quantised channel); 0 otherwise. */
double deap__trace_resolution(const double *x, size_t n);

/* qsort comparison of doubles. */
int deap__trace_cmp(const void *a, const void *b);

/* 1.4826 x the median absolute deviation of x[0..m) (scratch: m values). */
double deap__trace_robust_sd(const double *x, size_t m, double *scratch);

/* Cumulative integral of f over rows [lo, hi] at times t into out (out[lo] = 0): the trapezoid
 * rule with the Hermite end correction where f is resolved by the sampling and stands above
 * floor; resolved[k] (interval ending on row k) decided when set, reused otherwise; d is
 * scratch for hi + 1 values. */
void deap__trace_integrate(const double *t, const double *f, size_t lo, size_t hi, double floor,
                           double *d, unsigned char *resolved, int set, double *out);

/* Straight line y = slope x + icpt through rows [from, to], x with noise variance sx2
 * (Deming's correction while it stays under half of x's spread). */
void deap__trace_fit_line(const double *x, const double *y, size_t from, size_t to, double sx2,
                          double *slope, double *icpt);

/* The rows of the named capacitances (src/measure_numeric.c): *hv the last row of a
 * high-voltage phase before the active one [a0, a1] (SIZE_MAX: none), *ps the plateau's first
 * row after the drop's transient. */
void deap__trace_named_rows(const double *v, const double *i, size_t first, size_t a0, size_t a1,
                            double v_peak, double v_active, double i_noise, size_t *hv,
                            size_t *ps);

#endif
