/* Fixtures shared by the least-squares tests (tests/test_lsq.c, tests/test_lsq_errors.c): the
 * solve variants, and the test problems with their oracles (a linear problem and its QR solve,
 * exponential decay, Rosenbrock, Box 3-D and Powell singular from Moré-Garbow-Hillstrom, a
 * logarithm whose Gauss-Newton step leaves the domain). */
#ifndef DEAP_TEST_LSQ_FIXTURE_H
#define DEAP_TEST_LSQ_FIXTURE_H

#define _POSIX_C_SOURCE 200809L
#include "testutil.h"
#include "deapfit/lsq.h"
#include "lsq_backend.h"

#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* Every way a problem is solved here: every backend, GSL with and without geodesic
 * acceleration. */
typedef struct variant {
  const char *backend;
  int geodesic;
  const char *label;
} variant;
static const variant variants[] = {
    {"gsl", 0, "gsl lm"}, {"gsl", 1, "gsl lmaccel"}, {"ceres", 0, "ceres"}, {"lm", 0, "lm"}};
#define N_VARIANTS (sizeof variants / sizeof variants[0])
/* The variants whose backend is compiled in (a build without Ceres skips the "ceres" one). */
#define FOR_EACH_VARIANT(k)                                                                      \
  for (size_t k = 0; k < N_VARIANTS; k++)                                                        \
    if (tu_has_backend(variants[k].backend))

static inline deap_lsq_options variant_options(const variant *v) {
  deap_lsq_options opt = deap_lsq_default_options();
  opt.geodesic = v->geodesic;
  return opt;
}

static inline void solve_ok(const variant *v, const deap_lsq_problem *pb, deap_lsq_options opt,
                     double *x, deap_lsq_summary *s) {
  deap_error err;
  deap_error_clear(&err);
  opt.geodesic = v->geodesic;
  int rc = deap_lsq_solve(v->backend, pb, &opt, x, s, &err);
  if (rc) fail_msg("%s: status %d: %s", v->label, rc, err.message);
}

/* ---- linear problem r = A x - y ------------------------------------------------------- */

typedef struct linear_data {
  size_t n, p;
  const double *A; /* n x p row-major */
  const double *y;
} linear_data;

static inline int linear_residual(const double *x, double *r, void *ud) {
  const linear_data *d = ud;
  for (size_t i = 0; i < d->n; i++) {
    double s = -d->y[i];
    for (size_t j = 0; j < d->p; j++) s += d->A[i * d->p + j] * x[j];
    r[i] = s;
  }
  return 0;
}

static inline int linear_jacobian(const double *x, double *r, double *J, void *ud) {
  const linear_data *d = ud;
  if (r) linear_residual(x, r, ud);
  memcpy(J, d->A, d->n * d->p * sizeof *J);
  return 0;
}

/* Deterministic, irregular "noise" in [-1, 1]. */
static inline double wobble(size_t i) { return sin(1.7 * (double)i + 0.3) * cos(0.37 * (double)(i * i)); }

#define LIN_N 60
#define LIN_P 4
static inline void make_linear(double *A, double *y) {
  for (size_t i = 0; i < LIN_N; i++) {
    double t = -1.0 + 2.0 * (double)i / (LIN_N - 1);
    A[i * LIN_P + 0] = 1.0;
    A[i * LIN_P + 1] = t;
    A[i * LIN_P + 2] = exp(t);
    A[i * LIN_P + 3] = 1.0 / (2.0 + t);
    y[i] = 3.0 - 2.0 * t + 0.5 * exp(t) + 4.0 / (2.0 + t) + 0.05 * wobble(i);
  }
}

/* Oracle: Householder QR least squares (GSL linalg, not multifit_nlinear). */
static inline void qr_oracle(const double *A, const double *y, size_t n, size_t p, double *x) {
  gsl_matrix *QR = gsl_matrix_alloc(n, p);
  gsl_vector *tau = gsl_vector_alloc(p), *b = gsl_vector_alloc(n), *res = gsl_vector_alloc(n);
  gsl_vector_view xv = gsl_vector_view_array(x, p);
  memcpy(QR->data, A, n * p * sizeof(double));
  memcpy(b->data, y, n * sizeof(double));
  assert_int_equal(gsl_linalg_QR_decomp(QR, tau), 0);
  assert_int_equal(gsl_linalg_QR_lssolve(QR, tau, b, &xv.vector, res), 0);
  gsl_matrix_free(QR);
  gsl_vector_free(tau);
  gsl_vector_free(b);
  gsl_vector_free(res);
}

/* The linear test problem with its QR answer, ready for a backend (used in place: pb points
 * into the struct). */
typedef struct linear_fixture {
  double A[LIN_N * LIN_P], y[LIN_N], x_ref[LIN_P];
  linear_data d;
  deap_lsq_problem pb;
} linear_fixture;

static inline void linear_fixture_init(linear_fixture *f) {
  make_linear(f->A, f->y);
  qr_oracle(f->A, f->y, LIN_N, LIN_P, f->x_ref);
  f->d = (linear_data){LIN_N, LIN_P, f->A, f->y};
  f->pb = (deap_lsq_problem){.n_residuals = LIN_N, .n_params = LIN_P, .residual = linear_residual,
                             .jacobian = linear_jacobian, .user_data = &f->d};
}

/* ---- exponential decay y = a exp(-b t) + c ------------------------------------------- */

typedef struct curve_data {
  size_t n;
  const double *t, *y;
  int calls, fail_at;      /* fail_at > 0: the fail_at-th callback call returns 7 */
  int nan_residuals;       /* nonzero: residuals are NaN */
} curve_data;

static inline int count_call(curve_data *d) {
  d->calls++;
  return d->fail_at > 0 && d->calls >= d->fail_at ? 7 : 0;
}

static inline int decay_residual(const double *x, double *r, void *ud) {
  curve_data *d = ud;
  if (count_call(d)) return 7;
  for (size_t i = 0; i < d->n; i++)
    r[i] = d->nan_residuals ? NAN : x[0] * exp(-x[1] * d->t[i]) + x[2] - d->y[i];
  return 0;
}

static inline int decay_jacobian(const double *x, double *r, double *J, void *ud) {
  curve_data *d = ud;
  if (count_call(d)) return 7;
  for (size_t i = 0; i < d->n; i++) {
    double e = exp(-x[1] * d->t[i]);
    if (r) r[i] = d->nan_residuals ? NAN : x[0] * e + x[2] - d->y[i];
    J[i * 3 + 0] = e;
    J[i * 3 + 1] = -x[0] * d->t[i] * e;
    J[i * 3 + 2] = 1.0;
  }
  return 0;
}

#define DEC_N 40
static const double decay_true[3] = {2.5, 1.3, 0.5};

/* noise = 0: exact data; otherwise deterministic wobble of that amplitude. */
static inline void make_decay(double *t, double *y, double noise) {
  for (size_t i = 0; i < DEC_N; i++) {
    t[i] = 5.0 * (double)i / (DEC_N - 1);
    y[i] = decay_true[0] * exp(-decay_true[1] * t[i]) + decay_true[2] + noise * wobble(i);
  }
}

static inline deap_lsq_problem decay_problem(curve_data *d) {
  return (deap_lsq_problem){.n_residuals = d->n, .n_params = 3, .residual = decay_residual,
                            .jacobian = decay_jacobian, .user_data = d};
}

/* ---- Moré-Garbow-Hillstrom: Rosenbrock (1), Box 3-D (12), Powell singular (13) --------- */

static inline int rosen_residual(const double *x, double *r, void *ud) {
  (void)ud;
  r[0] = 10.0 * (x[1] - x[0] * x[0]);
  r[1] = 1.0 - x[0];
  return 0;
}

static inline int rosen_jacobian(const double *x, double *r, double *J, void *ud) {
  if (r) rosen_residual(x, r, ud);
  J[0] = -20.0 * x[0];
  J[1] = 10.0;
  J[2] = -1.0;
  J[3] = 0.0;
  return 0;
}

#define BOX_M 10
static inline int box_residual(const double *x, double *r, void *ud) {
  (void)ud;
  for (int i = 0; i < BOX_M; i++) {
    double t = 0.1 * (i + 1);
    r[i] = exp(-t * x[0]) - exp(-t * x[1]) - x[2] * (exp(-t) - exp(-10.0 * t));
  }
  return 0;
}

static inline int box_jacobian(const double *x, double *r, double *J, void *ud) {
  if (r) box_residual(x, r, ud);
  for (int i = 0; i < BOX_M; i++) {
    double t = 0.1 * (i + 1);
    J[i * 3 + 0] = -t * exp(-t * x[0]);
    J[i * 3 + 1] = t * exp(-t * x[1]);
    J[i * 3 + 2] = -(exp(-t) - exp(-10.0 * t));
  }
  return 0;
}

static inline int powell_residual(const double *x, double *r, void *ud) {
  (void)ud;
  r[0] = x[0] + 10.0 * x[1];
  r[1] = sqrt(5.0) * (x[2] - x[3]);
  r[2] = (x[1] - 2.0 * x[2]) * (x[1] - 2.0 * x[2]);
  r[3] = sqrt(10.0) * (x[0] - x[3]) * (x[0] - x[3]);
  return 0;
}

static inline int powell_jacobian(const double *x, double *r, double *J, void *ud) {
  if (r) powell_residual(x, r, ud);
  memset(J, 0, 16 * sizeof *J);
  J[0 * 4 + 0] = 1.0;
  J[0 * 4 + 1] = 10.0;
  J[1 * 4 + 2] = sqrt(5.0);
  J[1 * 4 + 3] = -sqrt(5.0);
  J[2 * 4 + 1] = 2.0 * (x[1] - 2.0 * x[2]);
  J[2 * 4 + 2] = -4.0 * (x[1] - 2.0 * x[2]);
  J[3 * 4 + 0] = 2.0 * sqrt(10.0) * (x[0] - x[3]);
  J[3 * 4 + 3] = -2.0 * sqrt(10.0) * (x[0] - x[3]);
  return 0;
}

/* ---- non-finite trial points are rejected steps, not failures -------------------------- */

/* r1 = ln x + ln 100, r2 = 0.1 (x - 0.01): minimum 0 at x = 0.01. From x = 1 the Gauss-Newton
 * step lands at x = 1 - ln 100 < 0, where ln x is NaN. */
static inline int log_residual(const double *x, double *r, void *ud) {
  (void)ud;
  r[0] = log(x[0]) + log(100.0);
  r[1] = 0.1 * (x[0] - 0.01);
  return 0;
}

static inline int log_jacobian(const double *x, double *r, double *J, void *ud) {
  if (r) log_residual(x, r, ud);
  J[0] = 1.0 / x[0];
  J[1] = 0.1;
  return 0;
}

#endif
