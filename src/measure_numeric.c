/* Numerics of the bench-trace measurement (measure_internal.h), on plain arrays: segment
 * statistics, a channel's quantisation step, the sampling-aware integral of the current and the
 * straight-line fit of a capacitor transient. */
#include "measure_internal.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>

void deap__trace_mean_sd(const double *x, size_t from, size_t to, double *mean, double *sd) {
  double m = 0, s = 0;
  for (size_t k = from; k < to; ++k) m += x[k];
  m /= (double)(to - from);
  for (size_t k = from; k < to; ++k) s += (x[k] - m) * (x[k] - m);
  *mean = m;
  if (sd) *sd = to - from > 1 ? sqrt(s / (double)(to - from - 1)) : 0;
}

/* The resolution of a channel: the smallest non-zero step between consecutive rows when 90 %
 * of the values are whole multiples of it (a quantised channel); 0 otherwise. */
double deap__trace_resolution(const double *x, size_t n) {
  double step = INFINITY;
  for (size_t k = 1; k < n; ++k) {
    double d = fabs(x[k] - x[k - 1]);
    if (d > 0 && d < step) step = d;
  }
  if (!isfinite(step)) return 0;
  /* quantised: (nearly) every value a whole multiple of that step; a continuous channel
   * sampled coarsely (a noise-free simulated trace) is not */
  size_t whole = 0;
  for (size_t k = 0; k < n; ++k) {
    double m = x[k] / step;
    whole += fabs(m - round(m)) < 1e-3 || fabs(m) > 1e12;
  }
  return (double)whole >= 0.9 * (double)n ? step : 0;
}

int deap__trace_cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

double deap__trace_robust_sd(const double *x, size_t m, double *scratch) {
  for (size_t k = 0; k < m; ++k) scratch[k] = x[k];
  qsort(scratch, m, sizeof *scratch, deap__trace_cmp);
  double med = scratch[m / 2];
  for (size_t k = 0; k < m; ++k) scratch[k] = fabs(x[k] - med);
  qsort(scratch, m, sizeof *scratch, deap__trace_cmp);
  return 1.4826 * scratch[m / 2];
}

/* |a - b| small against |a| + |b|, which stand above floor (the noise): a current resolved by
 * its sampling between two rows (where noise dominates, the correction is noise only). */
static int smooth_step(double a, double b, double floor) {
  return fabs(a) + fabs(b) > floor && fabs(a - b) <= 0.25 * (fabs(a) + fabs(b));
}

/* Cumulative integral of f over rows [lo, hi] into out (out[lo] = 0): the trapezoid rule with
 * the Hermite end correction h^2/12 (f'(t0) - f'(t1)) on every interval where f is resolved by
 * the sampling (it and its neighbours change by less than a quarter of their size; f' by
 * three-point differences on the rows' own times, so non-uniform sampling is handled). The
 * plain trapezoid rule errs by h^2/12 of the integral of f'' (2e-4 of an RC pulse sampled at a
 * twentieth of its time constant); a step or a one-row pulse (a simulated jump's ramp row, the
 * cell average of its charge) keeps the plain rule. resolved[k] says so for the interval
 * ending on row k: decided on the trace itself (set) and kept for the Monte Carlo draws, so
 * that the estimator stays linear in the noise the draws add. d is scratch for hi + 1 values. */
void deap__trace_integrate(const double *t, const double *f, size_t lo, size_t hi, double floor,
                      double *d, unsigned char *resolved, int set, double *out) {
  for (size_t k = lo; k <= hi; ++k) {
    if (hi == lo) d[k] = 0;
    else if (hi == lo + 1) d[k] = (f[hi] - f[lo]) / (t[hi] - t[lo]);
    else if (k == lo) { /* one-sided, second order */
      double h1 = t[k + 1] - t[k], h2 = t[k + 2] - t[k + 1];
      d[k] = -(2 * h1 + h2) / (h1 * (h1 + h2)) * f[k] + (h1 + h2) / (h1 * h2) * f[k + 1] -
             h1 / (h2 * (h1 + h2)) * f[k + 2];
    } else if (k == hi) {
      double h1 = t[k - 1] - t[k - 2], h2 = t[k] - t[k - 1];
      d[k] = h2 / (h1 * (h1 + h2)) * f[k - 2] - (h1 + h2) / (h1 * h2) * f[k - 1] +
             (2 * h2 + h1) / (h2 * (h1 + h2)) * f[k];
    } else {
      double h1 = t[k] - t[k - 1], h2 = t[k + 1] - t[k];
      d[k] = (-h2 / (h1 * (h1 + h2))) * f[k - 1] + ((h2 - h1) / (h1 * h2)) * f[k] +
             (h1 / (h2 * (h1 + h2))) * f[k + 1];
    }
  }
  out[lo] = 0;
  for (size_t k = lo + 1; k <= hi; ++k) {
    double h = t[k] - t[k - 1], step = 0.5 * (f[k] + f[k - 1]) * h;
    if (set)
      resolved[k] = smooth_step(f[k], f[k - 1], floor) &&
                    (k - 1 == lo || smooth_step(f[k - 1], f[k - 2], floor)) &&
                    (k == hi || smooth_step(f[k + 1], f[k], floor));
    if (resolved[k]) step += h * h / 12 * (d[k - 1] - d[k]);
    out[k] = out[k - 1] + step;
  }
}

/* Straight line y = slope x + icpt through (x[k], y[k]), k in [from, to], with x carrying
 * independent noise of variance sx2 (Deming's correction of the attenuation, taken while it
 * stays below half of x's spread). */
void deap__trace_fit_line(const double *x, const double *y, size_t from, size_t to, double sx2,
                     double *slope, double *icpt) {
  double mx = 0, my = 0, m = (double)(to - from + 1);
  for (size_t k = from; k <= to; ++k) mx += x[k], my += y[k];
  mx /= m, my /= m;
  double sxx = 0, sxy = 0;
  for (size_t k = from; k <= to; ++k) sxx += (x[k] - mx) * (x[k] - mx), sxy += (x[k] - mx) * (y[k] - my);
  double noise = (m - 1) * sx2;
  double den = noise < 0.5 * sxx ? sxx - noise : sxx;
  *slope = den > 0 ? sxy / den : NAN;
  *icpt = my - *slope * mx;
}

/* A high-voltage phase before the active one: the charge reaches more than this times the
 * active voltage (the paper's 4 kV -> 2 kV drop), held for HV_MIN_ROWS rows at least. */
#define HV_RATIO 1.05
#define HV_MIN_ROWS 3
#define HV_HOLD 0.99 /* of the peak voltage: the high-voltage phase's rows */
#define SETTLE_K 3.0 /* a settled row's current changes by at most this times the plateau's */

/* The rows of the named capacitances, from the recorded channels (the same rows for every
 * Monte Carlo draw): *hv the last row of the high-voltage phase before the drop (SIZE_MAX:
 * none), *ps the first row of the plateau after the drop's transient, where the current has
 * settled: its change to the next row within SETTLE_K times the mean change over the plateau's
 * second half plus 5 noise sigmas. */
void deap__trace_named_rows(const double *v, const double *i, size_t first, size_t a0, size_t a1,
                            double v_peak, double v_active, double i_noise, size_t *hv,
                            size_t *ps) {
  *hv = SIZE_MAX, *ps = a0;
  if (!(v_peak > HV_RATIO * v_active)) return;
  size_t held = 0, last = SIZE_MAX;
  for (size_t k = first; k < a0; ++k)
    if (v[k] >= HV_HOLD * v_peak) ++held, last = k;
  if (held < HV_MIN_ROWS) return;
  *hv = last;
  const size_t mid = a0 + (a1 - a0) / 2;
  double mean = 0;
  for (size_t k = mid; k < a1; ++k) mean += fabs(i[k + 1] - i[k]);
  mean /= (double)(a1 > mid ? a1 - mid : 1);
  const double tol = SETTLE_K * mean + 5 * sqrt(2.0) * i_noise;
  for (size_t k = a0; k < mid; ++k)
    if (fabs(i[k + 1] - i[k]) <= tol) {
      *ps = k;
      return;
    }
  *ps = mid;
}
