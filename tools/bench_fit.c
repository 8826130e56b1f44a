/* Fit-time benchmark behind issue 2: deap_fit of a Yeoh model to synthetic uniaxial data at
 * 1e3, 1e4 and 1e5 rows, per least-squares backend. Not a test; tools/bench_fit.sh runs it
 * together with tools/bench_fit_scipy.py (scipy.optimize.least_squares on the same CSV files) and
 * prints the ratios.
 *
 *   build/bench_fit DIR [REPEATS]
 *
 * writes DIR/yeoh_<n>.csv (stretch, nominal stress in Pa: the Yeoh constants below plus 0.5%
 * Gaussian noise from a fixed hash of the row number, so every run writes identical files),
 * reads each back with deap_record_read (timed separately), then times deap_fit from the
 * already-read record: min and median of REPEATS runs (default 20) per backend. deap_fit uses the
 * linearity of the Yeoh stress in C: one pass folds the rows into a 3 x 3 QR factor (src/rowqr.c)
 * and the backend runs on that. A second line per backend ("lsq") times the same backend on all n
 * rows instead (deap_lsq_solve, residuals and Jacobian over every row each iteration, the basis
 * precomputed, the same neo-Hookean start): what a fit that ignores the linearity costs, and what
 * the Prony fits, which are not linear, pay per iteration.
 * Output: one "key=value ..." line per measurement, parsed by bench_fit_scipy.py. */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/deapfit.h"
#include "params_internal.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* Ground truth: Yeoh constants of the order of VHB 4910's (Pa), stretch 1 < l <= 6. */
static const double C_true[3] = {2.5e4, -300.0, 12.0};
#define STRETCH_MAX 6.0
#define NOISE_REL 0.005

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* splitmix64 of the row number: a reproducible uniform in (0, 1) without any seed state. */
static double hash_uniform(uint64_t i) {
  uint64_t z = i + 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return ((double)(z >> 11) + 0.5) / 9007199254740992.0;
}

/* Standard normal deviate of row i (Box-Muller on two hashed uniforms). */
static double hash_gauss(uint64_t i) {
  const double u1 = hash_uniform(2 * i), u2 = hash_uniform(2 * i + 1);
  return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2) /* 2 pi */;
}

static int write_csv(const char *path, size_t n) {
  FILE *f = fopen(path, "w");
  if (!f) return 1;
  fprintf(f, "stretch,stress [Pa]\n");
  for (size_t i = 0; i < n; i++) {
    const double l = 1.0 + (STRETCH_MAX - 1.0) * (double)(i + 1) / (double)n;
    const double P = deap_yeoh_stress(DEAP_MODE_UNIAXIAL, C_true, l, NULL, NULL);
    fprintf(f, "%.17g,%.17g\n", l, P * (1.0 + NOISE_REL * hash_gauss(i)));
  }
  return fclose(f) != 0;
}

static int cmp_double(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double median(double *v, int n) {
  qsort(v, (size_t)n, sizeof *v, cmp_double);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static double minimum(const double *v, int n) {
  double m = v[0];
  for (int i = 1; i < n; i++) m = v[i] < m ? v[i] : m;
  return m;
}

/* The bare solver problem: r_i = B_i . C - y_i with the Yeoh basis B (n x 3, computed once, as
 * deap_fit also precomputes it), the basis as Jacobian. */
typedef struct yeoh_rows {
  size_t n;
  const double *basis;
  const double *stress;
} yeoh_rows;

static int yeoh_jacobian(const double *C, double *r, double *J, void *ud) {
  const yeoh_rows *d = ud;
  for (size_t i = 0; i < d->n; i++) {
    const double *B = d->basis + 3 * i;
    if (r) r[i] = B[0] * C[0] + B[1] * C[1] + B[2] * C[2] - d->stress[i];
    if (J) memcpy(J + 3 * i, B, 3 * sizeof *B);
  }
  return 0;
}

static int yeoh_residual(const double *C, double *r, void *ud) {
  return yeoh_jacobian(C, r, NULL, ud);
}

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: bench_fit DIR [REPEATS]\n");
    return 2;
  }
  const char *dir = argv[1];
  const int reps = argc > 2 ? atoi(argv[2]) : 20;
  if (reps < 1) return 2;
  const size_t sizes[3] = {1000, 10000, 100000};
  const char *backends[3] = {"lm", "gsl", "ceres"};
  double *times = malloc((size_t)reps * sizeof *times);
  deap_params *par = malloc(sizeof *par);
  if (!times || !par) return 1;
  for (int k = 0; k < 3; k++) {
    const size_t n = sizes[k];
    char path[4096];
    snprintf(path, sizeof path, "%s/yeoh_%zu.csv", dir, n);
    if (write_csv(path, n)) {
      fprintf(stderr, "bench_fit: cannot write %s\n", path);
      return 1;
    }
    deap_read_options ro = deap_read_default_options();
    deap_record *rec = NULL;
    deap_error err;
    for (int rep = 0; rep < reps; rep++) {
      deap_record_free(rec);
      rec = NULL;
      const double t0 = now();
      if (deap_record_read(path, &ro, &rec, &err)) {
        fprintf(stderr, "bench_fit: %s\n", err.message);
        return 1;
      }
      times[rep] = now() - t0;
    }
    printf("read n=%zu file=%s min_ms=%.4f median_ms=%.4f\n", n, path, 1e3 * minimum(times, reps),
           1e3 * median(times, reps));
    const deap_record *recs[1] = {rec};
    double *basis = malloc(3 * n * sizeof *basis);
    if (!basis) return 1;
    for (size_t i = 0; i < n; i++)
      deap_yeoh_stress(DEAP_MODE_UNIAXIAL, (const double[3]){0, 0, 0}, rec->stretch[i],
                       basis + 3 * i, NULL);
    for (int b = 0; b < 3; b++) {
      deap_fit_options fo = deap_fit_default_options();
      fo.backend = backends[b];
      fo.prony_terms = 0;
      for (int rep = 0; rep < reps; rep++) {
        const double t0 = now();
        int rc = deap_fit(recs, 1, &fo, par, &err);
        times[rep] = now() - t0;
        if (rc) {
          fprintf(stderr, "bench_fit: %s: %s\n", backends[b], err.message);
          return 1;
        }
      }
      printf("fit backend=%s n=%zu min_ms=%.4f median_ms=%.4f iterations=%d cost=%.17g "
             "C10=%.17g C20=%.17g C30=%.17g converged=%d\n",
             backends[b], n, 1e3 * minimum(times, reps), 1e3 * median(times, reps),
             par->iterations, par->cost, par->material.C10, par->material.C20,
             par->material.C30, par->converged);

      /* the solver alone, same rows, same neo-Hookean start */
      yeoh_rows rows = {n, basis, rec->stress};
      deap_lsq_problem pb = {.n_residuals = n, .n_params = 3, .residual = yeoh_residual,
                             .jacobian = yeoh_jacobian, .user_data = &rows};
      double num = 0, den = 0;
      for (size_t i = 0; i < n; i++) {
        const double f = deap_yeoh_stress(DEAP_MODE_UNIAXIAL, (const double[3]){1, 0, 0},
                                          rec->stretch[i], NULL, NULL);
        num += f * rec->stress[i];
        den += f * f;
      }
      deap_lsq_options lo = fo.lsq;
      deap_lsq_summary s;
      double C[3];
      for (int rep = 0; rep < reps; rep++) {
        C[0] = num / den;
        C[1] = C[2] = 0.0;
        const double t0 = now();
        int rc = deap_lsq_solve(backends[b], &pb, &lo, C, &s, &err);
        times[rep] = now() - t0;
        if (rc) {
          fprintf(stderr, "bench_fit: lsq %s: %s\n", backends[b], err.message);
          return 1;
        }
      }
      printf("lsq backend=%s n=%zu min_ms=%.4f median_ms=%.4f iterations=%d jacobians=%d "
             "cost=%.17g\n",
             backends[b], n, 1e3 * minimum(times, reps), 1e3 * median(times, reps),
             s.iterations, s.n_jacobian_evals, s.final_cost);
    }
    /* the QR oracle's cost, for the equal-cost check */
    double Cq[3];
    deap_fit_options fo = deap_fit_default_options();
    fo.prony_terms = 0;
    if (deap_fit_yeoh_linear(recs, 1, &fo, Cq, &err) == 0) {
      yeoh_rows rows = {n, basis, rec->stress};
      double *r = malloc(n * sizeof *r), cost = 0;
      if (!r) return 1;
      yeoh_residual(Cq, r, &rows);
      for (size_t i = 0; i < n; i++) cost += 0.5 * r[i] * r[i];
      printf("oracle n=%zu cost=%.17g C10=%.17g C20=%.17g C30=%.17g\n", n, cost, Cq[0], Cq[1],
             Cq[2]);
      free(r);
    }
    free(basis);
    deap_record_free(rec);
    fflush(stdout);
  }
  free(par);
  free(times);
  return 0;
}
