/* Per-solve time of each least-squares backend on a Yeoh-like 3-parameter uniaxial fit at
 * 1e3, 1e4 and 1e5 residuals (the shape of deapfit's hot use). Not a test; run by hand:
 *   build/bench_lsq [min_seconds_per_case]
 * The comparison against scipy.optimize.least_squares lives in the lead's benchmark. */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/lsq.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct yeoh_data {
  size_t n;
  const double *stretch;
  const double *stress; /* Pa */
} yeoh_data;

/* Uniaxial Yeoh: P = 2 (l - l^-2) (C10 + 2 C20 (I1-3) + 3 C30 (I1-3)^2), I1 = l^2 + 2/l. */
static int yeoh_jacobian(const double *C, double *r, double *J, void *ud) {
  const yeoh_data *d = ud;
  for (size_t i = 0; i < d->n; i++) {
    const double l = d->stretch[i], x = l * l + 2.0 / l - 3.0;
    const double g = 2.0 * (l - 1.0 / (l * l));
    const double j0 = g, j1 = 2.0 * g * x, j2 = 3.0 * g * x * x;
    if (r) r[i] = C[0] * j0 + C[1] * j1 + C[2] * j2 - d->stress[i];
    if (J) {
      J[3 * i + 0] = j0;
      J[3 * i + 1] = j1;
      J[3 * i + 2] = j2;
    }
  }
  return 0;
}

static int yeoh_residual(const double *C, double *r, void *ud) {
  return yeoh_jacobian(C, r, NULL, ud);
}

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv) {
  const double min_seconds = argc > 1 ? atof(argv[1]) : 0.5;
  const double C_true[3] = {2.5e4, -300.0, 12.0}; /* Pa */
  const size_t sizes[3] = {1000, 10000, 100000};
  printf("%-7s %8s %12s %12s %12s %6s %6s %s\n", "backend", "n", "ms(mean)", "ms(min)",
         "ms(first)", "iter",
         "conv", "final cost");
  for (int k = 0; k < 3; k++) {
    const size_t n = sizes[k];
    double *stretch = malloc(n * sizeof *stretch), *stress = malloc(n * sizeof *stress);
    if (!stretch || !stress) return 1;
    unsigned long long seed = 12345;
    for (size_t i = 0; i < n; i++) {
      stretch[i] = 1.0 + 5.0 * (double)(i + 1) / (double)n;
      yeoh_data one = {1, &stretch[i], &(double){0.0}};
      double p;
      yeoh_residual(C_true, &p, &one);
      seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
      double u = (double)(seed >> 11) / 9007199254740992.0 - 0.5; /* uniform(-1/2, 1/2) */
      stress[i] = p * (1.0 + 0.01 * u);                            /* 0.3% rms noise */
    }
    yeoh_data d = {n, stretch, stress};
    deap_lsq_problem pb = {.n_residuals = n, .n_params = 3, .residual = yeoh_residual,
                           .jacobian = yeoh_jacobian, .user_data = &d};
    /* Yardstick: one residual+Jacobian pass of the model, the work no backend can avoid. */
    double *r = malloc(n * sizeof *r), *J = malloc(3 * n * sizeof *J), pass = 1e300;
    if (!r || !J) return 1;
    for (int rep = 0; rep < 200; rep++) {
      double t0 = now();
      yeoh_jacobian(C_true, r, J, &d);
      double dt = now() - t0;
      if (dt < pass) pass = dt;
    }
    printf("model  %9zu  one residual+Jacobian pass: %.4f ms (min of 200)\n", n, 1e3 * pass);
    free(r);
    free(J);
    for (size_t b = 0; deap_lsq_backend_at(b); b++) {
      for (int variant = 0; variant < 3; variant++) {
        const deap_lsq_backend *be = deap_lsq_backend_at(b);
        const int geodesic = variant == 1, cholesky = variant == 2;
        if (geodesic && strcmp(be->name, "gsl") != 0) continue;
        deap_lsq_options opt = deap_lsq_default_options();
        opt.geodesic = geodesic;
        opt.linear_solver = cholesky ? DEAP_LSQ_CHOLESKY : DEAP_LSQ_QR;
        deap_lsq_summary s;
        deap_error err;
        double first = 0.0, total = 0.0, best = 1e300;
        int reps = 0;
        double C[3];
        while (total < min_seconds || reps < 3) {
          C[0] = 1e4;
          C[1] = 0.0;
          C[2] = 0.0;
          double t0 = now();
          int rc = be->solve(&pb, &opt, C, &s, &err);
          double dt = now() - t0;
          if (rc) {
            fprintf(stderr, "%s: %s\n", be->name, err.message);
            return 1;
          }
          if (reps == 0) first = dt;
          else {
            total += dt;
            if (dt < best) best = dt; /* the minimum resists other load on the machine */
          }
          reps++;
        }
        printf("%-7s %8zu %12.4f %12.4f %12.4f %6d %6d %.12e  C = %.10g %.10g %.10g\n",
               geodesic ? "gsl+g" : cholesky ? (b ? "ceres+c" : "gsl+c") : be->name, n, 1e3 * total / (reps - 1), 1e3 * best, 1e3 * first,
               s.iterations, s.converged, s.final_cost, C[0], C[1], C[2]);
      }
    }
    free(stretch);
    free(stress);
  }
  return 0;
}
