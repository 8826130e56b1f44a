/* A reference from the replicate specimens of an approved batch: each specimen's signed log
 * ratio of measured to predicted stress (the fitted model's prediction of its own history), the
 * specimen-to-specimen scatter of those measures per rate (pooled within-rate standard
 * deviation) and what the specimens cover (modes, rates, stretch range, hold levels and times). */
#include "deapfit/check.h"
#include "deapfit/fit.h"
#include "internal.h"

#include <math.h>
#include <openssl/evp.h>
#include <stdlib.h>
#include <string.h>

#define MIN_ROWS 5 /* rows a median needs to mean anything */

deap_reference_options deap_reference_default_options(void) {
  return (deap_reference_options){.stretch_min = 1.1, .rate_tol = 0.15, .level_tol = 0.02,
                                  .hold_times_s = {10, 100, 1000}, .assumed_sd = 0.03,
                                  .min_specimens = 3, .z_warn = 1.959964, .z_fail = 3.0};
}

static int cmp_double(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* Median of v[0..n) (sorts v); NAN for n = 0. */
static double median(double *v, size_t n) {
  if (!n) return NAN;
  qsort(v, n, sizeof *v, cmp_double);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static void content_hash(const deap_record *rec, char hex[65]) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_MD_CTX *ctx = EVP_MD_CTX_new();
  hex[0] = '\0';
  if (!ctx || !EVP_DigestInit_ex(ctx, EVP_sha256(), NULL)) {
    EVP_MD_CTX_free(ctx);
    return;
  }
  for (size_t i = 0; i < rec->n; i++) {
    const double row[3] = {rec->time ? rec->time[i] : NAN, rec->stretch ? rec->stretch[i] : NAN,
                           rec->stress[i]};
    EVP_DigestUpdate(ctx, row, sizeof row);
  }
  if (EVP_DigestFinal_ex(ctx, md, &len) && len == 32)
    for (unsigned i = 0; i < 32; i++) snprintf(hex + 2 * i, 3, "%02x", md[i]);
  EVP_MD_CTX_free(ctx);
}

/* First row of the hold: stretch within 0.5 % of the stretch increment of the peak. */
static size_t hold_start(const deap_record *rec) {
  const double lim = rec->peak_stretch - 0.005 * (rec->peak_stretch - 1);
  for (size_t i = 0; i < rec->n; i++)
    if (rec->stretch[i] >= lim) return i;
  return rec->peak_index;
}

/* Median of v over rows of time in [t0, t1]; NAN without rows. */
static double window_median(const deap_record *rec, const double *v, size_t from, double t0,
                            double t1, double *buf) {
  size_t k = 0;
  for (size_t i = from; i < rec->n && rec->time[i] <= t1; i++)
    if (rec->time[i] >= t0) buf[k++] = v[i];
  return median(buf, k);
}

int deap_ref_specimen_measure(const deap_material *mat, const deap_record *rec,
                              const deap_reference_options *opt, double stretch_hi,
                              double hold_max_s, deap_ref_specimen *s, deap_error *err) {
  const deap_reference_options o = opt ? *opt : deap_reference_default_options();
  memset(s, 0, sizeof *s);
  const char *base = strrchr(rec->path ? rec->path : "", '/');
  deap__strlcpy(s->label, base ? base + 1 : rec->path ? rec->path : "", sizeof s->label);
  s->kind = rec->kind;
  s->mode = rec->mode;
  s->rate_per_s = s->hold_s = s->stretch_hi = NAN;
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) s->measure[m] = NAN;
  content_hash(rec, s->content_sha256);
  if (!rec->time || !rec->stretch || rec->n < MIN_ROWS)
    return deap__fail(err, DEAP_EDATA, rec->path, 0, 0, NULL,
                      "a reference measure needs time and stretch columns (a stretch history)");
  s->stretch_peak = rec->peak_stretch;
  double *pred = malloc(rec->n * sizeof *pred), *buf = malloc(rec->n * sizeof *buf);
  int rc = pred && buf ? 0 : DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (!rc && deap_predict_record(mat, rec, pred, NULL, NULL))
    rc = deap__fail(err, DEAP_EDATA, rec->path, 0, 0, NULL, "the model cannot predict this test");
  if (rc) goto done;

  /* loading branch: to the hold start for a relaxation file, the peak for a tensile one */
  const int relax = rec->kind == DEAP_TEST_RELAXATION;
  const size_t end = relax ? hold_start(rec) : rec->peak_index;
  const double hi = stretch_hi > 1 ? fmin(stretch_hi, rec->peak_stretch) : rec->peak_stretch;
  size_t k = 0;
  for (size_t i = 1; i <= end; i++) {
    const double dt = rec->time[i] - rec->time[i - 1];
    if (rec->stretch[i] >= o.stretch_min && dt > 0)
      buf[k++] = fabs(rec->stretch[i] - rec->stretch[i - 1]) / dt;
  }
  s->rate_per_s = median(buf, k);
  k = 0;
  for (size_t i = 0; i <= end; i++)
    if (rec->stretch[i] >= o.stretch_min && rec->stretch[i] <= hi && rec->stress[i] > 0 && pred[i] > 0)
      buf[k++] = log(rec->stress[i] / pred[i]);
  s->stretch_hi = hi;
  const double level = k >= MIN_ROWS ? median(buf, k) : NAN;
  s->measure[DEAP_MEASURE_LOADING] = level;
  if (!relax) goto done;

  /* hold: the ratio at the stated times */
  s->hold_s = rec->time[rec->n - 1] - rec->time[end];
  const double p0m = rec->stress[end], p0p = pred[end];
  double sum = 0;
  int used = 0;
  for (int j = 0; j < DEAP_REF_N_TIMES && p0m > 0 && p0p > 0; j++) {
    const double T = o.hold_times_s[j];
    if (!(T > 0) || T * 1.05 > s->hold_s || T > hold_max_s) continue;
    const double t0 = rec->time[end] + 0.95 * T, t1 = rec->time[end] + 1.05 * T;
    const double pm = window_median(rec, rec->stress, end, t0, t1, buf);
    const double pp = window_median(rec, pred, end, t0, t1, buf);
    if (pm > 0 && pp > 0) sum += log((pm / p0m) / (pp / p0p)), used++;
  }
  if (used) s->measure[DEAP_MEASURE_RATIO] = sum / used;
  if (used && used < DEAP_REF_N_TIMES)
    snprintf(s->note, sizeof s->note, "relaxation ratio at %d of the %d stated times (hold %.0f s)",
             used, DEAP_REF_N_TIMES, s->hold_s);
done:
  free(pred);
  free(buf);
  return rc;
}

/* Groups of specimens by rate (a new group when the rate exceeds the group's first by more than
 * rate_tol) and the pooled within-group sd of measure m. */
static void scatter(deap_reference *ref, deap_ref_measure_id m) {
  deap_ref_scatter *sc = &ref->scatter[m];
  const deap_reference_options *o = &ref->options;
  size_t idx[DEAP_REF_MAX_SPECIMENS], n = 0;
  memset(sc, 0, sizeof *sc);
  for (size_t i = 0; i < ref->n_specimens; i++)
    if (isfinite(ref->specimen[i].measure[m])) idx[n++] = i;
  for (size_t a = 1; a < n; a++) /* by rate, insertion sort (n <= 32) */
    for (size_t b = a; b > 0 && ref->specimen[idx[b]].rate_per_s < ref->specimen[idx[b - 1]].rate_per_s; b--) {
      const size_t t = idx[b];
      idx[b] = idx[b - 1];
      idx[b - 1] = t;
    }
  sc->n = n;
  double ss = 0, first = 0;
  for (size_t a = 0; a < n; a++) {
    const deap_ref_specimen *s = &ref->specimen[idx[a]];
    if (!sc->n_groups || (s->rate_per_s > first * (1 + o->rate_tol) && sc->n_groups < DEAP_REF_MAX_GROUPS)) {
      first = s->rate_per_s;
      sc->group[sc->n_groups++] = (deap_ref_group){.stretch_lo = o->stretch_min, .stretch_hi = 0};
    }
    deap_ref_group *g = &sc->group[sc->n_groups - 1];
    g->rate_per_s += s->rate_per_s;
    g->mean += s->measure[m];
    g->stretch_hi = fmax(g->stretch_hi, s->stretch_hi);
    g->n++;
  }
  size_t a = 0;
  for (size_t gi = 0; gi < sc->n_groups; gi++) {
    deap_ref_group *g = &sc->group[gi];
    g->rate_per_s /= (double)g->n;
    g->mean /= (double)g->n;
    double gss = 0;
    for (size_t j = 0; j < g->n; j++, a++) {
      const double d = ref->specimen[idx[a]].measure[m] - g->mean;
      gss += d * d;
    }
    g->sd = g->n > 1 ? sqrt(gss / (double)(g->n - 1)) : NAN;
    ss += gss;
    sc->dof += (double)(g->n - 1);
  }
  if (n >= o->min_specimens && sc->dof >= 1) {
    sc->sd = sqrt(ss / sc->dof);
    snprintf(sc->how, sizeof sc->how, "pooled within-rate standard deviation of %zu specimens in "
             "%zu rate group%s (%.0f degrees of freedom)", n, sc->n_groups, sc->n_groups > 1 ? "s" : "",
             sc->dof);
  } else {
    sc->sd = o->assumed_sd;
    sc->assumed = 1;
    snprintf(sc->how, sizeof sc->how, "%zu specimen%s (%.0f degrees of freedom), too few to estimate "
             "a scatter (at least %zu): assumed %.3g (log units, about %.1f %%)", n, n == 1 ? "" : "s",
             sc->dof, o->min_specimens, o->assumed_sd, 100 * o->assumed_sd);
    sc->dof = 0;
  }
}

int deap_reference_build(const deap_material *mat, const deap_record *const *records, size_t n,
                         const deap_reference_options *opt, deap_reference *ref, deap_error *err) {
  memset(ref, 0, sizeof *ref);
  ref->options = opt ? *opt : deap_reference_default_options();
  ref->material = *mat;
  if (n == 0 || n > DEAP_REF_MAX_SPECIMENS)
    return DEAP_FAIL(err, DEAP_EINVAL, "reference: 1 to %d records, got %zu", DEAP_REF_MAX_SPECIMENS, n);
  ref->tensile_rate_min = ref->ramp_rate_min = ref->relax_stretch_min = ref->relax_hold_min_s =
      ref->loading_rate_min = INFINITY;
  ref->tensile_rate_max = ref->ramp_rate_max = ref->relax_stretch_max = ref->tensile_stretch_max =
      ref->loading_rate_max = -INFINITY;
  ref->loading_stretch_hi = INFINITY;
  for (size_t i = 0; i < n; i++)
    if (records[i]->peak_stretch > 0) ref->loading_stretch_hi = fmin(ref->loading_stretch_hi, records[i]->peak_stretch);
  for (size_t i = 0; i < n; i++) {
    deap_ref_specimen *s = &ref->specimen[i];
    const int rc = deap_ref_specimen_measure(mat, records[i], &ref->options, ref->loading_stretch_hi,
                                             INFINITY, s, err);
    if (rc) return rc;
    for (size_t j = 0; j < i; j++)
      if (!strcmp(ref->specimen[j].content_sha256, s->content_sha256))
        return deap__fail(err, DEAP_EINVAL, records[i]->path, 0, 0, NULL, "the same numbers as %s "
                          "(content sha256 %.16s...): one specimen counted twice", ref->specimen[j].label,
                          s->content_sha256);
    ref->n_specimens++;
    ref->modes_tested[s->mode] = 1;
    if (isfinite(s->measure[DEAP_MEASURE_LOADING])) {
      ref->loading_rate_min = fmin(ref->loading_rate_min, s->rate_per_s);
      ref->loading_rate_max = fmax(ref->loading_rate_max, s->rate_per_s);
    }
    if (s->kind == DEAP_TEST_RELAXATION) {
      ref->ramp_rate_min = fmin(ref->ramp_rate_min, s->rate_per_s);
      ref->ramp_rate_max = fmax(ref->ramp_rate_max, s->rate_per_s);
      ref->relax_stretch_min = fmin(ref->relax_stretch_min, s->stretch_peak);
      ref->relax_stretch_max = fmax(ref->relax_stretch_max, s->stretch_peak);
      ref->relax_hold_min_s = fmin(ref->relax_hold_min_s, s->hold_s);
    } else {
      ref->tensile_rate_min = fmin(ref->tensile_rate_min, s->rate_per_s);
      ref->tensile_rate_max = fmax(ref->tensile_rate_max, s->rate_per_s);
      ref->tensile_stretch_max = fmax(ref->tensile_stretch_max, s->stretch_peak);
    }
  }
  if (!isfinite(ref->loading_rate_min)) ref->loading_rate_min = ref->loading_rate_max = NAN;
  if (!isfinite(ref->tensile_rate_min))
    ref->tensile_rate_min = ref->tensile_rate_max = ref->tensile_stretch_max = ref->loading_stretch_hi = NAN;
  if (!isfinite(ref->ramp_rate_min))
    ref->ramp_rate_min = ref->ramp_rate_max = ref->relax_stretch_min = ref->relax_stretch_max =
        ref->relax_hold_min_s = NAN;
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) scatter(ref, (deap_ref_measure_id)m);
  return 0;
}

double deap_reference_detection_limit(const deap_reference *ref, deap_ref_measure_id m, size_t n,
                                      double z) {
  const deap_ref_scatter *sc = &ref->scatter[m];
  if (m == DEAP_MEASURE_RATIO || !sc->n || !n) return NAN;
  return exp(z * sc->sd * sqrt(1.0 / (double)n + 1.0 / (double)sc->n)) - 1;
}
