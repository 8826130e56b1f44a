/* A batch against published curves (a literature set made of curves, not parameters): "is this
 * batch within the published range of VHB 4910?". At each published loading rate and at
 * stretches on a fixed grid, the loading-branch stress of every published curve reaching it
 * (linear interpolation) gives the published geometric mean and the spread between the
 * published specimens; the batch's curves at the same rate are compared at the same points. */
#include "internal.h"

#include "deapfit/check.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Lowest stretch compared: below it the stress is a few kPa and digitisation dominates. */
#define CURVE_STRETCH_MIN 1.2
/* Grid step of the stretches compared. */
#define CURVE_STRETCH_STEP 0.1

deap_curve_check_options deap_curve_check_default_options(void) {
  return (deap_curve_check_options){.rate_tol = 0.15, .z_warn = 2.0, .z_fail = 3.0};
}

static int cmp_double(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* Median of the per-row stretch rates of the loading branch (1/s), NAN without time. */
static double loading_rate(const deap_record *r) {
  if (!r->time || !r->stretch || r->peak_index < 1) return NAN;
  double *v = malloc(r->peak_index * sizeof *v);
  if (!v) return NAN;
  size_t k = 0;
  for (size_t i = 1; i <= r->peak_index; i++) {
    const double dt = r->time[i] - r->time[i - 1];
    if (dt > 0 && r->stretch[i] > r->stretch[i - 1]) v[k++] = (r->stretch[i] - r->stretch[i - 1]) / dt;
  }
  qsort(v, k, sizeof *v, cmp_double);
  const double m = k == 0 ? NAN : k % 2 ? v[k / 2] : 0.5 * (v[k / 2 - 1] + v[k / 2]);
  free(v);
  return m;
}

/* Loading-branch stress at stretch x (first crossing, linear), NAN if the branch does not
 * reach it or the stress there is not positive. */
static double loading_stress_at(const deap_record *r, double x) {
  if (!r->stretch) return NAN;
  for (size_t i = 1; i <= r->peak_index; i++) {
    const double a = r->stretch[i - 1], b = r->stretch[i];
    if (a <= x && x <= b && b > a) {
      const double s = r->stress[i - 1] + (r->stress[i] - r->stress[i - 1]) * (x - a) / (b - a);
      return s > 0 ? s : NAN;
    }
  }
  return NAN;
}

static int same_rate(double a, double b, double tol) {
  return isfinite(a) && isfinite(b) && fabs(log(a / b)) <= log1p(tol);
}

int deap_check_against_curves(const deap_record *const *pub, size_t n_pub,
                              const deap_record *const *batch, size_t n_batch,
                              const deap_curve_check_options *opt, deap_curve_check *out,
                              deap_error *err) {
  if (err) deap_error_clear(err);
  if (!out || (n_pub && !pub) || (n_batch && !batch))
    return DEAP_FAIL(err, DEAP_EINVAL, "deap_check_against_curves: NULL argument");
  const deap_curve_check_options o = opt ? *opt : deap_curve_check_default_options();
  if (!(o.rate_tol >= 0) || !(o.z_warn > 0) || !(o.z_fail >= o.z_warn))
    return DEAP_FAIL(err, DEAP_EINVAL, "curve check options: rate_tol >= 0, 0 < z_warn <= z_fail");
  memset(out, 0, sizeof *out);
  out->options = o;
  out->n_published = n_pub;
  out->sigma_pub = out->median_log_ratio = out->worst_log_ratio = NAN;
  out->stretch_lo = out->stretch_hi = NAN;
  out->verdict = DEAP_PASS;
  double *rate_pub = calloc(n_pub ? n_pub : 1, sizeof *rate_pub);
  double *lv = calloc(n_pub ? n_pub : 1, sizeof *lv);
  double *ratios = NULL;
  size_t cap = 0, np = 0;
  int rc = rate_pub && lv ? 0 : DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  for (size_t i = 0; !rc && i < n_pub; i++) rate_pub[i] = loading_rate(pub[i]);
  double ss = 0; /* within-point sum of squares of ln stress among the published curves */
  size_t dof = 0;
  for (size_t b = 0; !rc && b < n_batch; b++) {
    const double rb = loading_rate(batch[b]);
    int used = 0;
    for (int step = 0; !rc; step++) {
      const double x = CURVE_STRETCH_MIN + step * CURVE_STRETCH_STEP;
      if (x > batch[b]->peak_stretch + 1e-9) break;
      const double sb = loading_stress_at(batch[b], x);
      if (!isfinite(sb)) continue;
      size_t m = 0;
      double mean = 0;
      for (size_t i = 0; i < n_pub; i++) {
        if (!same_rate(rate_pub[i], rb, o.rate_tol)) continue;
        const double s = loading_stress_at(pub[i], x);
        if (isfinite(s)) lv[m++] = log(s), mean += log(s);
      }
      if (m < 2) continue; /* one published curve gives no spread */
      mean /= (double)m;
      for (size_t i = 0; i < m; i++) ss += (lv[i] - mean) * (lv[i] - mean);
      dof += m - 1;
      if (np == cap) {
        cap = cap ? 2 * cap : 64;
        double *g = realloc(ratios, cap * sizeof *g);
        if (!g) {
          rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
          break;
        }
        ratios = g;
      }
      ratios[np++] = log(sb) - mean;
      used = 1;
      if (!(x >= out->stretch_lo)) out->stretch_lo = x;
      if (!(x <= out->stretch_hi)) out->stretch_hi = x;
    }
    out->n_batch_curves += used;
  }
  if (!rc) {
    out->n_points = np;
    out->dof_pub = dof;
    if (np == 0 || dof == 0) {
      out->covered = 0; /* another rate, or stretches no two published curves reach */
    } else {
      out->covered = 1;
      out->sigma_pub = sqrt(ss / (double)dof);
      for (size_t i = 0; i < np; i++)
        if (!(fabs(ratios[i]) <= fabs(out->worst_log_ratio))) out->worst_log_ratio = ratios[i];
      qsort(ratios, np, sizeof *ratios, cmp_double);
      out->median_log_ratio =
          np % 2 ? ratios[np / 2] : 0.5 * (ratios[np / 2 - 1] + ratios[np / 2]);
      out->warn = o.z_warn * out->sigma_pub;
      out->fail = o.z_fail * out->sigma_pub;
      const double d = fabs(out->median_log_ratio);
      out->verdict = d > out->fail ? DEAP_FAIL : d > out->warn ? DEAP_WARN : DEAP_PASS;
    }
  }
  free(rate_pub);
  free(lv);
  free(ratios);
  return rc;
}
