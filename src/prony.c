/* Prony-series identification helpers: the window of resolvable relaxation times, and
 * Lawson-Hanson non-negative least squares (the bounded linear solve for g_k at fixed tau_k). */
#include "prony.h"
#include "internal.h"

#include <float.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_vector.h>
#include <math.h>
#include <stdlib.h>

/* ---------------------------------------------------------------------------------------------
 * Window.
 *
 * Lower bound. Relaxation that happens before the observation starts cleanly cannot be resolved:
 * during a ramp of length t_r a term with tau << t_r is relaxed as fast as it is loaded, so it only
 * adds a rate-proportional stress of amplitude g tau dPe/dt ~ g Pe_peak (tau / t_r): g and tau
 * enter as the product g tau and trade off (the real VHB 4910 fit that drove tau_1 to 2 ms with
 * g_1 = 0.99 after a 2 s ramp). At tau = t_r / 3 a term still carries
 * (tau / t_r)(1 - exp(-t_r / tau)) = 32% of its share of the peak stress, and decays over the hold
 * through samples a fit can see, so the bound is t_r / 3. For a record without stretch (ideal step
 * at t = 0) the unseen time is time[0]: a term with tau < time[0] / 3 has lost 95% of its amplitude
 * before the first sample and trades off with the instantaneous stress. Independently, a decay
 * must span at least two sampling steps per e-fold to be seen by more than one or two samples,
 * so tau_min >= 2 dt, with dt the median of the first steps where the fastest decay is observed
 * (after the peak stretch, or from the start of a step record; the median ignores one odd step).
 *
 * Upper bound. A term with tau >> D (D the record's duration since the start of loading) is a
 * nearly linear drift over the record, confounded with g_inf. At tau = 2 D it still decays by
 * 1 - exp(-1/2) = 39% of its amplitude over the record, with visible curvature; beyond that the
 * data only fix g / tau. So tau_max = 2 D, for both kinds of record.
 *
 * A record that does not allow a window (no time column, fewer than 2 rows) gets NAN for both;
 * tau_min >= tau_max means the record resolves no relaxation time (e.g. no hold after the ramp). */
#define DEAP_WINDOW_HIDDEN_FRACTION (1.0 / 3.0)
#define DEAP_WINDOW_STEPS_PER_TAU 2.0
#define DEAP_WINDOW_DURATION_FACTOR 2.0
#define DEAP_WINDOW_MEDIAN_STEPS 9

static double median_step(const double *time, size_t n, size_t from) {
  double d[DEAP_WINDOW_MEDIAN_STEPS];
  size_t m = 0;
  for (size_t i = from; i + 1 < n && m < DEAP_WINDOW_MEDIAN_STEPS; i++) {
    const double v = time[i + 1] - time[i];
    size_t j = m++;
    for (; j > 0 && d[j - 1] > v; j--) d[j] = d[j - 1]; /* insertion sort */
    d[j] = v;
  }
  return m % 2 ? d[m / 2] : 0.5 * (d[m / 2 - 1] + d[m / 2]);
}

void deap__prony_window(const deap_record *rec, double *tau_min, double *tau_max) {
  double lo = NAN, hi = NAN;
  if (rec && rec->time && rec->n >= 2) {
    const double *t = rec->time;
    const size_t n = rec->n;
    double hidden, duration;
    size_t observe_from;
    if (rec->stretch) {
      const size_t peak = rec->peak_index < n ? rec->peak_index : n - 1;
      hidden = t[peak] - t[0];
      duration = t[n - 1] - t[0];
      observe_from = peak + 1 < n ? peak : n - 2;
    } else {
      hidden = t[0] > 0.0 ? t[0] : 0.0;
      duration = t[n - 1];
      observe_from = 0;
    }
    const double dt = median_step(t, n, observe_from);
    lo = fmax(DEAP_WINDOW_HIDDEN_FRACTION * hidden, DEAP_WINDOW_STEPS_PER_TAU * dt);
    hi = DEAP_WINDOW_DURATION_FACTOR * duration;
  }
  if (tau_min) *tau_min = lo;
  if (tau_max) *tau_max = hi;
}

/* ---------------------------------------------------------------------------------------------
 * Lawson-Hanson NNLS (Lawson & Hanson, Solving Least Squares Problems, 1974, ch. 23).
 *
 * The unconstrained subproblem on the passive set P is solved by Householder QR of A_P (never the
 * normal equations, which square the condition number of exponential bases). Safeguards for
 * ill-conditioned bases, where roundoff can make the textbook loop cycle:
 * - a column whose component orthogonal to the current passive columns is below
 *   DEAP_NNLS_RANK_RTOL of its norm is not admitted (it adds nothing but noise);
 * - a column whose trial coefficient comes out <= 0 right after admission (the dual w_j > 0 was
 *   roundoff) is excluded until the next primal update, as in the original algorithm;
 * - the index that limits the step is always removed, so each inner iteration shrinks P. */
#define DEAP_NNLS_RANK_RTOL 1e-12

typedef struct nnls_work {
  const double *A;
  size_t m, n;
  gsl_matrix *qr;  /* m x n, the first p columns hold A_P and then its QR */
  gsl_vector *tau; /* n */
  gsl_vector *rhs; /* m */
  gsl_vector *res; /* m */
  double *colnorm; /* n */
  size_t *idx;     /* passive indices, p of them */
} nnls_work;

/* Least squares on the passive columns idx[0..p): z[q] for column idx[q]. Returns 0, or 1 when
 * the last column is (numerically) dependent on the others. */
static int nnls_solve_passive(nnls_work *w, size_t p, const double *b, double *z) {
  for (size_t q = 0; q < p; q++)
    for (size_t i = 0; i < w->m; i++) gsl_matrix_set(w->qr, i, q, w->A[i * w->n + w->idx[q]]);
  gsl_matrix_view Ap = gsl_matrix_submatrix(w->qr, 0, 0, w->m, p);
  gsl_vector_view tp = gsl_vector_subvector(w->tau, 0, p);
  if (gsl_linalg_QR_decomp(&Ap.matrix, &tp.vector) != GSL_SUCCESS) return 1;
  for (size_t q = 0; q < p; q++) {
    const double rqq = fabs(gsl_matrix_get(&Ap.matrix, q, q));
    if (!(rqq > DEAP_NNLS_RANK_RTOL * w->colnorm[w->idx[q]])) return 1;
  }
  for (size_t i = 0; i < w->m; i++) gsl_vector_set(w->rhs, i, b[i]);
  gsl_vector_view zv = gsl_vector_view_array(z, p);
  if (gsl_linalg_QR_lssolve(&Ap.matrix, &tp.vector, w->rhs, &zv.vector, w->res) != GSL_SUCCESS)
    return 1;
  for (size_t q = 0; q < p; q++)
    if (!isfinite(z[q])) return 1;
  return 0;
}

/* r = b - A x, dual = A^T r; returns ||r||_2. */
static double nnls_residual(const nnls_work *w, const double *b, const double *x, double *r,
                            double *dual) {
  double rr = 0.0;
  for (size_t i = 0; i < w->m; i++) {
    const double *row = w->A + i * w->n;
    double s = b[i];
    for (size_t j = 0; j < w->n; j++) s -= row[j] * x[j];
    r[i] = s;
    rr += s * s;
  }
  if (dual) {
    for (size_t j = 0; j < w->n; j++) dual[j] = 0.0;
    for (size_t i = 0; i < w->m; i++) {
      const double *row = w->A + i * w->n;
      for (size_t j = 0; j < w->n; j++) dual[j] += row[j] * r[i];
    }
  }
  return sqrt(rr);
}

/* Admits the most promising column whose trial coefficient is positive (its dual above dual_tol):
 * appends it to idx, marks it passive and leaves the trial solution in z. Returns whether one
 * was admitted (none: the solution is optimal). */
static int nnls_admit(nnls_work *w, const double *b, const double *dual, double dual_tol,
                      unsigned char *passive, unsigned char *excluded, size_t *p, double *z) {
  const size_t n = w->n, p_max = w->m < w->n ? w->m : w->n;
  for (size_t j = 0; j < n; j++) excluded[j] = 0;
  while (*p < p_max) {
    size_t t = n;
    double best = dual_tol;
    for (size_t j = 0; j < n; j++)
      if (!passive[j] && !excluded[j] && dual[j] > best) {
        best = dual[j];
        t = j;
      }
    if (t == n) break;
    w->idx[*p] = t;
    if (nnls_solve_passive(w, *p + 1, b, z) == 0 && z[*p] > 0.0) {
      passive[t] = 1;
      (*p)++;
      return 1;
    } else {
      excluded[t] = 1;
    }
  }
  return 0;
}

/* Inner loop: steps x back towards z until every passive coefficient is positive, dropping the
 * passive columns that reach 0. Returns 0, or 1 when a passive solve fails. */
static int nnls_step_back(nnls_work *w, const double *b, unsigned char *passive, size_t *p,
                          double *z, double *x) {
  for (;;) {
    size_t limit = *p;
    double alpha = INFINITY;
    for (size_t q = 0; q < *p; q++)
      if (z[q] <= 0.0) {
        const double xq = x[w->idx[q]];
        const double a = xq / (xq - z[q]);
        if (a < alpha) {
          alpha = a;
          limit = q;
        }
      }
    if (limit == *p) return 0;
    for (size_t q = 0; q < *p; q++) {
      double *xq = &x[w->idx[q]];
      *xq += alpha * (z[q] - *xq);
    }
    x[w->idx[limit]] = 0.0;
    size_t kept = 0;
    for (size_t q = 0; q < *p; q++) {
      const size_t j = w->idx[q];
      if (q == limit || x[j] <= 0.0) {
        x[j] = 0.0;
        passive[j] = 0;
      } else {
        w->idx[kept++] = j;
      }
    }
    *p = kept;
    if (*p == 0) return 0;
    /* A subset of a full-rank passive set stays full rank. */
    if (nnls_solve_passive(w, *p, b, z) != 0) return 1;
  }
}

/* Column norms of A into colnorm, and the roundoff level of the dual A^T r: below it a positive
 * w_j is not evidence of descent. */
static double nnls_dual_tol(nnls_work *w, const double *b) {
  const double *A = w->A;
  const size_t m = w->m, n = w->n;
  double amax = 0.0, bnorm = 0.0;
  for (size_t j = 0; j < n; j++) {
    double s = 0.0;
    for (size_t i = 0; i < m; i++) s += A[i * n + j] * A[i * n + j];
    w->colnorm[j] = sqrt(s);
    if (w->colnorm[j] > amax) amax = w->colnorm[j];
  }
  for (size_t i = 0; i < m; i++) bnorm += b[i] * b[i];
  bnorm = sqrt(bnorm);
  return 10.0 * DBL_EPSILON * (double)(m > n ? m : n) * amax * bnorm;
}

int deap__nnls(const double *A, size_t m, size_t n, const double *b, double *x, double *rnorm) {
  if ((!A && m * n > 0) || (!b && m > 0) || (!x && n > 0)) return DEAP_EINVAL;
  deap__gsl_quiet();
  for (size_t j = 0; j < n; j++) x[j] = 0.0;
  if (m == 0 || n == 0) {
    double bb = 0.0;
    for (size_t i = 0; i < m; i++) bb += b[i] * b[i];
    if (rnorm) *rnorm = sqrt(bb);
    return DEAP_OK;
  }

  int status = DEAP_ENOMEM;
  nnls_work w = {.A = A, .m = m, .n = n};
  double *r = malloc(m * sizeof *r);
  double *dual = malloc(n * sizeof *dual);
  double *z = malloc(n * sizeof *z);
  unsigned char *passive = calloc(n, 1), *excluded = calloc(n, 1);
  w.colnorm = malloc(n * sizeof *w.colnorm);
  w.idx = malloc(n * sizeof *w.idx);
  w.qr = gsl_matrix_alloc(m, n);
  w.tau = gsl_vector_alloc(n);
  w.rhs = gsl_vector_alloc(m);
  w.res = gsl_vector_alloc(m);
  if (!r || !dual || !z || !passive || !excluded || !w.colnorm || !w.idx || !w.qr || !w.tau ||
      !w.rhs || !w.res)
    goto done;

  const double dual_tol = nnls_dual_tol(&w, b);
  size_t p = 0;

  nnls_residual(&w, b, x, r, dual);
  status = DEAP_ENOCONV;
  for (size_t outer = 0; outer < 3 * n; outer++) {
    if (!nnls_admit(&w, b, dual, dual_tol, passive, excluded, &p, z)) {
      status = DEAP_OK;
      break;
    }
    if (nnls_step_back(&w, b, passive, &p, z, x)) {
      status = DEAP_ESOLVER;
      goto done;
    }
    for (size_t q = 0; q < p; q++) x[w.idx[q]] = z[q];
    nnls_residual(&w, b, x, r, dual);
  }

done:
  if (status == DEAP_OK || status == DEAP_ENOCONV) {
    const double rn = nnls_residual(&w, b, x, r, NULL);
    if (rnorm) *rnorm = rn;
  }
  free(r);
  free(dual);
  free(z);
  free(passive);
  free(excluded);
  free(w.colnorm);
  free(w.idx);
  gsl_matrix_free(w.qr);
  gsl_vector_free(w.tau);
  gsl_vector_free(w.rhs);
  gsl_vector_free(w.res);
  return status;
}
