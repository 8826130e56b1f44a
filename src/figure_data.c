/* What a figure draws (figure_data.h): thinned histories, delta-method bands, sample fates. */
#include "figure_data.h"

#include "deapfit/error.h"
#include "deapfit/sim.h"
#include "deapfit/uncertainty.h"

#include <math.h>
#include <stdlib.h>

/* The last row of the ramp of a history drawn on a log time axis (see deap_figure_thin). */
static size_t ramp_end(const double *stretch, const double *stress, size_t n) {
  size_t peak = 0;
  for (size_t i = 1; i < n; i++)
    if (fabs(stress[i]) > fabs(stress[peak])) peak = i;
  if (!stretch) return peak;
  double lo = stretch[0], hi = stretch[0];
  size_t top = 0;
  for (size_t i = 1; i < n; i++) {
    if (stretch[i] > hi) hi = stretch[i], top = i;
    lo = fmin(lo, stretch[i]);
  }
  const double hold = stretch[n - 1], tol = 1e-3 * (hi - lo);
  size_t reach = 0;
  while (reach + 1 < n && !(fabs(stretch[reach] - hold) <= tol)) reach++;
  size_t end = peak > top ? peak : top;
  return reach > end ? reach : end;
}

/* keep[] += i unless it is already the last kept row */
static void push(size_t *keep, size_t *m, size_t i) {
  if (*m == 0 || keep[*m - 1] < i) keep[(*m)++] = i;
}

size_t deap_figure_thin(const double *time, const double *stretch, const double *stress, size_t n,
                        int log_time, size_t max_points, size_t *keep) {
  if (max_points < 16) max_points = 16;
  size_t m = 0;
  if (n <= max_points) {
    for (size_t i = 0; i < n; i++)
      if (!log_time || time[i] > 0) keep[m++] = i;
    return m;
  }
  size_t peak = 0;
  for (size_t i = 1; i < n; i++)
    if (fabs(stress[i]) > fabs(stress[peak])) peak = i;
  if (!log_time) {
    const size_t step = (n - 3) / (max_points - 3) + 1; /* room for the peak and the last row */
    for (size_t i = 0; i < n; i += step) {
      if (peak < i) push(keep, &m, peak);
      push(keep, &m, i);
    }
    push(keep, &m, peak);
    push(keep, &m, n - 1);
    return m;
  }
  /* the ramp whole (every row while the stretch changes, so the peak is drawn as measured);
   * a ramp longer than half the budget one row in k, the peak kept */
  const size_t r = ramp_end(stretch, stress, n), budget = max_points / 2;
  const size_t rstep = r + 1 > budget ? r / (budget - 2) + 1 : 1;
  for (size_t i = 0; i <= r; i += rstep) {
    if (peak < i && time[peak] > 0) push(keep, &m, peak);
    if (time[i] > 0) push(keep, &m, i);
  }
  if (peak <= r && time[peak] > 0) push(keep, &m, peak);
  if (time[r] > 0) push(keep, &m, r);
  /* the hold: the first row in each of the remaining bins of equal width in log10(time) */
  size_t first = r + 1;
  while (first < n && !(time[first] > 0)) first++;
  if (first >= n) return m;
  if (m + 4 > max_points) return m;
  const size_t bins = max_points - m - 3; /* bins + 1 edge rows, the last row, a late peak */
  const double l0 = log10(time[first]), l1 = log10(time[n - 1]);
  const double w = l1 > l0 ? (l1 - l0) / (double)bins : 1;
  long last_bin = -1;
  for (size_t i = first; i < n; i++) {
    const long b = (long)floor((log10(time[i]) - l0) / w);
    if (b > last_bin || i == peak) {
      push(keep, &m, i);
      last_bin = b > last_bin ? b : last_bin;
    }
  }
  push(keep, &m, n - 1);
  return m;
}

void deap_figure_delta_sd(const double *jac, size_t n, size_t n_par, const double *cov,
                          size_t cov_stride, double *sd) {
  for (size_t i = 0; i < n; i++) {
    const double *J = jac + i * n_par;
    double q = 0;
    for (size_t a = 0; a < n_par; a++) {
      if (J[a] == 0) continue;
      double row = 0;
      for (size_t b = 0; b < n_par; b++) row += cov[a * cov_stride + b] * J[b];
      q += J[a] * row;
    }
    sd[i] = q >= 0 ? sqrt(q) : NAN;
  }
}

int deap_figure_relaxation(const deap_material *mat, const double *time, size_t n,
                           const double *cov, size_t cov_stride, double *G, double *sd) {
  if (mat->n_prony <= 0 || n == 0) return DEAP_EINVAL;
  const size_t np = deap_material_n_params(mat), ns = 1 + 2 * (size_t)mat->n_prony;
  const int want = cov && sd;
  double *step = want ? malloc(n * ns * sizeof *step) : NULL;
  double *jac = want ? calloc(n * np, sizeof *jac) : NULL;
  if (want && (!step || !jac)) {
    free(step);
    free(jac);
    return DEAP_ENOMEM;
  }
  /* G(t) is the ideal step response to a unit instantaneous stress */
  int rc = deap_qlv_step_stress(mat, 1.0, time, n, G, step);
  if (!rc && want) {
    for (size_t i = 0; i < n; i++) /* step order: s0, g_1, tau_1, ...; material: C10, C20, C30, g_1, ... */
      for (size_t k = 1; k < ns; k++) jac[i * np + DEAP_YEOH_N + k - 1] = step[i * ns + k];
    deap_figure_delta_sd(jac, n, np, cov, cov_stride, sd);
  }
  free(step);
  free(jac);
  return rc;
}

int deap_figure_model(const deap_material *mat, const deap_record *rec,
                      double stress_instantaneous_Pa, const double *cov, size_t cov_stride,
                      double *model, double *sd) {
  if (rec->n == 0) return DEAP_EDATA;
  if (!rec->stretch) {
    if (!isfinite(stress_instantaneous_Pa) || !rec->time || mat->n_prony <= 0) return DEAP_EDATA;
    const int rc = deap_figure_relaxation(mat, rec->time, rec->n, cov, cov_stride, model, sd);
    for (size_t i = 0; !rc && i < rec->n; i++) {
      model[i] *= stress_instantaneous_Pa;
      if (sd) sd[i] *= fabs(stress_instantaneous_Pa);
    }
    return rc;
  }
  const int want = cov && sd;
  const size_t np = deap_material_n_params(mat);
  double *jac = want ? malloc(rec->n * np * sizeof *jac) : NULL;
  if (want && !jac) return DEAP_ENOMEM;
  int rc = 0;
  if (mat->n_prony > 0 && rec->time) {
    rc = deap_qlv_stress(mat, rec->mode, rec->time, rec->stretch, rec->n, model, jac);
  } else {
    const double C[DEAP_YEOH_N] = {mat->C10, mat->C20, mat->C30};
    for (size_t i = 0; i < rec->n; i++) {
      double dC[DEAP_YEOH_N];
      model[i] = deap_yeoh_stress(rec->mode, C, rec->stretch[i], dC, NULL);
      for (size_t a = 0; jac && a < np; a++) jac[i * np + a] = a < DEAP_YEOH_N ? dC[a] : 0;
    }
  }
  if (!rc && want) deap_figure_delta_sd(jac, rec->n, np, cov, cov_stride, sd);
  free(jac);
  return rc;
}

deap_sample_fate deap_figure_sample_fate(const double *row) {
  if (!isfinite(row[DEAP_UQ_ENERGY_HARVESTED])) return DEAP_SAMPLE_FAILED;
  if (row[DEAP_UQ_MARGIN0 + DEAP_LIMIT_TENSION] < 0) return DEAP_SAMPLE_SLACK;
  for (int l = 0; l < DEAP_N_LIMITS; l++)
    if (row[DEAP_UQ_MARGIN0 + l] < 0) return DEAP_SAMPLE_CROSSED;
  return DEAP_SAMPLE_WITHIN;
}
