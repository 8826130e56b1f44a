/* The leave-one-file-out refits of the default main command on the 8 shared VHB 4910 files
 * (issues 11 and 14): the full fit (deap_fit with its defaults: term count by AICc, every row)
 * and each fold's
 * iterations, passes over the rows, termination and prediction error, with the CPU seconds of the
 * whole call. Not a test; tools/bench_fold.sh runs it beside the baseline binary.
 *
 *   build/bench_fold SHARED_DATA_DIR */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/deapfit.h"
#include "params_internal.h"

#include <stdio.h>
#include <time.h>

#define N_FILES 8
static const char *const files[N_FILES] = {
    "uniaxial-loading-unloading/0d01_2d0.csv", "uniaxial-loading-unloading/0d03_2d5.csv",
    "uniaxial-loading-unloading/0d05_2d0.csv", "single-step-relaxation/1d5.csv",
    "single-step-relaxation/2d0.csv",          "single-step-relaxation/3d0.csv",
    "single-step-relaxation/4d0.csv",          "single-step-relaxation/6d0.csv"};

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s SHARED_DATA_DIR (../shared/data/vhb4910-zhao)\n", argv[0]);
    return 2;
  }
  deap_record *recs[N_FILES];
  deap_error err;
  for (int f = 0; f < N_FILES; f++) {
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", argv[1], files[f]);
    deap_read_options ro = deap_read_default_options();
    ro.gauge_length_m = 0.080; /* --gauge-length 80 (mm) */
    ro.area_m2 = 22e-6;        /* --area 22 (mm^2) */
    ro.kind = f < 3 ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION;
    if (deap_record_read(path, &ro, &recs[f], &err)) {
      fprintf(stderr, "%s\n", err.message);
      return 1;
    }
  }
  static deap_params p;
  deap_fit_options o = deap_fit_default_options();
  o.prony_terms = DEAP_PRONY_AUTO; /* as the CLI with relaxation files */
  const clock_t c0 = clock();
  const int rc = deap_fit((const deap_record *const *)recs, N_FILES, &o, &p, &err);
  const double cpu = (double)(clock() - c0) / CLOCKS_PER_SEC;
  if (rc && rc != DEAP_ENOCONV) {
    fprintf(stderr, "%s\n", err.message);
    return 1;
  }
  printf("main: K=%d cost %.10g C10 %.6g Pa, %d iterations, converged %d (%s); CPU %.2f s\n",
         p.material.n_prony, p.cost, p.material.C10, p.iterations, p.converged, p.termination, cpu);
  for (size_t i = 0; i < p.prediction_error.n_files; i++) {
    const deap_file_prediction *e = &p.prediction_error.per_file[i];
    printf("fold -%s: %d iterations, %ld passes, converged %d, rms %.4f%% (%s)\n", files[i],
           e->iterations, e->passes, e->converged, e->rms_pct, e->termination);
  }
  for (int f = 0; f < N_FILES; f++) deap_record_free(recs[f]);
  return 0;
}
