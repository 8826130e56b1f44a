/* Fixtures shared by the Prony / QLV identification tests (tests/test_prony_fit.c,
 * tests/test_prony_terms.c, tests/test_prony_joint.c): parameter lookups, finite checks, records
 * built from arrays or synthesised, the single-file fit, the test material. */
#ifndef DEAP_TEST_PRONY_FIXTURE_H
#define DEAP_TEST_PRONY_FIXTURE_H

#define _POSIX_C_SOURCE 200809L
#include "testutil.h"
#include "deapfit/deapfit.h"
#include "params_internal.h"
#include "prony.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* Every backend compiled in (without Ceres: gsl and lm), in the library's table order. */
#define BACKENDS (tu_backends())
#define N_BACKENDS (tu_n_backends())

static inline double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static inline deap_params *params_new(void) {
  deap_params *p = malloc(sizeof *p);
  assert_non_null(p);
  return p;
}

/* Index of a fitted parameter by name, -1 if absent. */
static inline int param_index(const deap_params *p, const char *name) {
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (!strcmp(p->names[i], name)) return (int)i;
  return -1;
}

static inline int g_index(const deap_params *p, int k) {
  char name[DEAP_NAME_LEN];
  snprintf(name, sizeof name, "g_%d", k + 1);
  return param_index(p, name);
}

static inline int tau_index(const deap_params *p, int k) {
  char name[DEAP_NAME_LEN];
  snprintf(name, sizeof name, "tau_%d", k + 1);
  return param_index(p, name);
}

/* Every reported number the user sees is finite (standard errors may be NAN only where the
 * parameter is flagged as not identifiable). */
static inline void assert_all_finite(const deap_params *p, int has_stretch, const char *what) {
  for (size_t i = 0; i < p->n_fit_params; i++) {
    if (!isfinite(p->value[i])) fail_msg("%s: %s = %g", what, p->names[i], p->value[i]);
    if (p->identifiable[i] && !isfinite(p->std_error[i]))
      fail_msg("%s: %s identifiable but std error %g", what, p->names[i], p->std_error[i]);
  }
  if (has_stretch && !(isfinite(p->material.C10) && isfinite(p->material.C20) && isfinite(p->material.C30)))
    fail_msg("%s: Yeoh constants not finite", what);
  for (int k = 0; k < p->material.n_prony; k++)
    if (!isfinite(p->material.g[k]) || !(p->material.tau[k] > 0) || !isfinite(p->material.tau[k]))
      fail_msg("%s: term %d g %g tau %g", what, k + 1, p->material.g[k], p->material.tau[k]);
  if (!isfinite(p->cost) || !isfinite(p->rms_Pa)) fail_msg("%s: cost %g rms %g", what, p->cost, p->rms_Pa);
}

static inline deap_record *record_or_fail(const char *label, size_t n, const double *t, const double *l,
                                   const double *y) {
  deap_record *rec = NULL;
  deap_error err;
  if (deap_record_from_arrays(label, DEAP_TEST_RELAXATION, DEAP_MODE_UNIAXIAL, n, t, l, y, &rec, &err))
    fail_msg("%s: %s", label, err.message);
  return rec;
}

static inline deap_params *fit_step_record(const deap_record *rec, const char *backend, int K, int *rc) {
  deap_fit_options fo = deap_fit_default_options();
  fo.backend = backend;
  fo.prony_terms = K;
  deap_params *p = params_new();
  deap_error err;
  const deap_record *rs[1] = {rec};
  *rc = deap_fit(rs, 1, &fo, p, &err);
  if (*rc && *rc != DEAP_ENOCONV) fail_msg("%s: deap_fit: %s", backend, err.message);
  return p;
}

/* The Yeoh part of the test materials (synthetic, not literature). */
static inline deap_material yeoh_material(void) {
  return (deap_material){.C10 = 2.8e4, .C20 = -180.0, .C30 = 4.5, .n_prony = 0};
}


static inline deap_material material_with(int K, const double *g, const double *tau) {
  deap_material m = yeoh_material();
  m.n_prony = K;
  for (int k = 0; k < K; k++) {
    m.g[k] = g[k];
    m.tau[k] = tau[k];
  }
  return m;
}

static inline deap_record *synth_or_fail(const deap_material *mat, const deap_synth_options *o) {
  deap_record *rec = NULL;
  deap_error err;
  if (deap_synth(mat, o, &rec, &err)) fail_msg("synth: %s", err.message);
  return rec;
}

static inline deap_synth_options relaxation_protocol(double ramp_time, double hold_time, size_t n, double noise,
                                              unsigned long seed, int omit_stretch) {
  deap_synth_options o = deap_synth_default_options();
  o.protocol = DEAP_PROTO_RELAXATION;
  o.stretch_max = 3.0;
  o.ramp_time = ramp_time;
  o.hold_time = hold_time;
  o.n_points = n;
  o.noise_rel = noise;
  o.seed = seed;
  o.omit_stretch = omit_stretch;
  return o;
}

/* |value - truth| within max(rel * |truth|, 3 standard errors). */
static inline int within(double value, double truth, double se, double rel) {
  double tol = rel * fabs(truth);
  if (isfinite(se) && 3 * se > tol) tol = 3 * se;
  return fabs(value - truth) <= tol;
}

/* NIST StRD Lanczos data, y(t) = 0.0951 e^-t + 0.8607 e^-3t + 1.5576 e^-5t, t = 0, 0.05, ...,
 * 1.15, rounded to digits significant digits (0: full precision). */
#define LZ_N 24
static const double LZ_A[3] = {0.0951, 0.8607, 1.5576};
static const double LZ_RATE[3] = {1.0, 3.0, 5.0};

static inline void lanczos_data(int digits, double t[LZ_N], double y[LZ_N]) {
  for (int i = 0; i < LZ_N; i++) {
    t[i] = 0.05 * i;
    double v = 0;
    for (int k = 0; k < 3; k++) v += LZ_A[k] * exp(-LZ_RATE[k] * t[i]);
    if (digits > 0) {
      char buf[64];
      snprintf(buf, sizeof buf, "%.*e", digits - 1, v);
      v = strtod(buf, NULL);
    }
    y[i] = v;
  }
}

#endif
