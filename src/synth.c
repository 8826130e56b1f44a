/* Virtual tests from a known material: the ground truth of the test suite and the sample data. */
#include "deapfit/synth.h"
#include "deapfit/io.h"
#include "internal.h"

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

deap_synth_options deap_synth_default_options(void) {
  return (deap_synth_options){
      .protocol = DEAP_PROTO_TENSILE,
      .mode = DEAP_MODE_UNIAXIAL,
      .stretch_max = 3.0,
      .rate = 0.05,
      .ramp_time = 2.0,
      .hold_time = 600.0,
      .n_cycles = 1,
      .n_points = 200,
      .noise_rel = 0.0,
      .seed = 1,
      .omit_stretch = 0,
  };
}

/* Time and stretch samples of a protocol. */
static int history(const deap_synth_options *o, double *t, double *l, deap_error *err) {
  const size_t n = o->n_points;
  const double dl = o->stretch_max - 1.0;
  switch (o->protocol) {
  case DEAP_PROTO_TENSILE: {
    const double t_end = dl / o->rate;
    for (size_t i = 0; i < n; i++) {
      t[i] = t_end * (double)i / (double)(n - 1);
      l[i] = 1.0 + o->rate * t[i];
    }
    l[n - 1] = o->stretch_max;
    return DEAP_OK;
  }
  case DEAP_PROTO_RELAXATION: {
    /* a quarter of the rows on the ramp, the rest uniformly over the hold */
    size_t n_ramp = n / 4 < 10 ? 10 : n / 4;
    if (n_ramp >= n - 2) return DEAP_FAIL(err, DEAP_EINVAL, "relaxation needs at least 13 points");
    for (size_t i = 0; i < n_ramp; i++) {
      t[i] = o->ramp_time * (double)i / (double)(n_ramp - 1);
      l[i] = 1.0 + dl * t[i] / o->ramp_time;
    }
    const size_t n_hold = n - n_ramp;
    for (size_t i = 0; i < n_hold; i++) {
      t[n_ramp + i] = o->ramp_time + o->hold_time * (double)(i + 1) / (double)n_hold;
      l[n_ramp + i] = o->stretch_max;
    }
    return DEAP_OK;
  }
  case DEAP_PROTO_CYCLIC: {
    const double half = dl / o->rate, period = 2 * half;
    const double t_end = period * o->n_cycles;
    for (size_t i = 0; i < n; i++) {
      t[i] = t_end * (double)i / (double)(n - 1);
      double ph = fmod(t[i], period);
      if (i == n - 1) ph = 0; /* ends unloaded */
      l[i] = ph <= half ? 1.0 + o->rate * ph : 1.0 + o->rate * (period - ph);
    }
    return DEAP_OK;
  }
  }
  return DEAP_FAIL(err, DEAP_EINVAL, "unknown protocol");
}

int deap_synth(const deap_material *mat, const deap_synth_options *o, deap_record **out,
               deap_error *err) {
  *out = NULL;
  if (!(o->stretch_max > 1.0) || !isfinite(o->stretch_max))
    return DEAP_FAIL(err, DEAP_EINVAL, "option stretch_max must be > 1 (got %g)", o->stretch_max);
  if (o->protocol != DEAP_PROTO_RELAXATION && !(o->rate > 0))
    return DEAP_FAIL(err, DEAP_EINVAL, "option rate must be > 0 1/s (got %g)", o->rate);
  if (o->protocol == DEAP_PROTO_RELAXATION && (!(o->ramp_time > 0) || !(o->hold_time > 0)))
    return DEAP_FAIL(err, DEAP_EINVAL, "option ramp_time and option hold_time must be > 0 s");
  if (o->protocol == DEAP_PROTO_CYCLIC && o->n_cycles < 1)
    return DEAP_FAIL(err, DEAP_EINVAL, "option n_cycles must be >= 1");
  if (o->protocol == DEAP_PROTO_CYCLIC && (o->n_cycles > 1000000 || o->n_points < 20 * (size_t)o->n_cycles + 1))
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "option n_points must be at least 20 per cycle plus one (%d cycles need %zu) so that "
                     "every turning point is sampled", o->n_cycles, 20 * (size_t)o->n_cycles + 1);
  if (o->n_points < 4 || o->n_points > 100000000)
    return DEAP_FAIL(err, DEAP_EINVAL, "option n_points must be 4 to 1e8 (got %zu)", o->n_points);
  if (!(o->noise_rel >= 0)) return DEAP_FAIL(err, DEAP_EINVAL, "option noise_rel must be >= 0");
  const size_t n = o->n_points;
  double *t = malloc(n * sizeof *t), *l = malloc(n * sizeof *l), *P = malloc(n * sizeof *P);
  int rc = (!t || !l || !P) ? DEAP_FAIL(err, DEAP_ENOMEM, "out of memory") : DEAP_OK;
  if (!rc) rc = history(o, t, l, err);
  if (!rc) {
    if (o->omit_stretch && o->protocol == DEAP_PROTO_RELAXATION) {
      /* ideal step at t = 0 to stretch_max: keep the hold rows, time from the step */
      const double C[3] = {mat->C10, mat->C20, mat->C30};
      const double s0 = deap_yeoh_stress(o->mode, C, o->stretch_max, NULL, NULL);
      for (size_t i = 0; i < n; i++) t[i] = o->hold_time * (double)i / (double)(n - 1);
      rc = deap_qlv_step_stress(mat, s0, t, n, P, NULL);
    } else if (mat->n_prony > 0) {
      rc = deap_qlv_stress(mat, o->mode, t, l, n, P, NULL);
    } else {
      const double C[3] = {mat->C10, mat->C20, mat->C30};
      for (size_t i = 0; i < n; i++) P[i] = deap_yeoh_stress(o->mode, C, l[i], NULL, NULL);
    }
    if (rc) rc = DEAP_FAIL(err, rc, "model evaluation failed (check the parameters)");
  }
  if (!rc && o->noise_rel > 0) {
    double peak = 0;
    for (size_t i = 0; i < n; i++) peak = fmax(peak, fabs(P[i]));
    gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
    if (!rng) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    else {
      gsl_rng_set(rng, o->seed);
      for (size_t i = 0; i < n; i++) P[i] += gsl_ran_gaussian_ziggurat(rng, o->noise_rel * peak);
      gsl_rng_free(rng);
    }
  }
  if (!rc) {
    const deap_test_kind kind = o->protocol == DEAP_PROTO_RELAXATION ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE;
    const int no_l = o->omit_stretch && o->protocol == DEAP_PROTO_RELAXATION;
    rc = deap_record_from_arrays("synthetic", kind, o->mode, n, t, no_l ? NULL : l, P, out, err);
  }
  free(t);
  free(l);
  free(P);
  return rc;
}

int deap_record_write_csv(const char *path, const deap_record *rec, int overwrite, deap_error *err) {
  deap_atomic_file *f;
  int rc = deap_atomic_open(path, overwrite, &f, err);
  if (rc) return rc;
  FILE *s = deap_atomic_stream(f);
  int bad = 0;
  if (rec->time && rec->stretch) bad |= fprintf(s, "time [s],stretch [-],stress [Pa]\n") < 0;
  else if (rec->time) bad |= fprintf(s, "time [s],stress [Pa]\n") < 0;
  else bad |= fprintf(s, "stretch [-],stress [Pa]\n") < 0;
  for (size_t i = 0; i < rec->n && !bad; i++) {
    if (rec->time) bad |= fprintf(s, "%.17g,", rec->time[i]) < 0;
    if (rec->stretch) bad |= fprintf(s, "%.17g,", rec->stretch[i]) < 0;
    bad |= fprintf(s, "%.17g\n", rec->stress[i]) < 0;
  }
  /* a failed write (bad) set the stream's error flag: commit reports why and leaves nothing */
  return deap_atomic_commit(f, err);
}
