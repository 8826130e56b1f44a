/* Benchmark of the uncertainty propagation: 1000 Monte Carlo samples on the default scene with
 * the bundled synthetic truth (target < 1 s on 2 cores), and the whole main command on the
 * bundled sample data (target < 2 s). Usage: bench_uq [THREADS [RTOL [qs]]] (RTOL and qs: experiments
 * with the simulator's tolerance and a quasi-static cycle). */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/deapfit.h"
#include "deapfit/uncertainty.h"
#include "uq_result_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv) {
  const char *truth = DEAP_SOURCE_DIR_BENCH "/datasets/vhb4910-synthetic/truth-params.json";
  deap_param_dist *d = malloc(sizeof *d);
  deap_uq_result *r = malloc(sizeof *r);
  deap_error err;
  if (!d || !r || deap_uq_dist_read(truth, d, &err)) return 1;
  /* 2 % relative sd on every parameter, independent */
  const double v[7] = {d->material.C10, fabs(d->material.C20), d->material.C30, d->material.g[0],
                       d->material.tau[0], d->material.g[1], d->material.tau[1]};
  for (size_t i = 0; i < d->n && i < 7; i++) d->covariance[i * DEAP_UQ_MAX_P + i] = pow(0.02 * v[i], 2);
  for (size_t i = 7; i < d->n; i++) d->covariance[i * DEAP_UQ_MAX_P + i] = pow(0.02 * (i % 2 ? d->material.g[2] : d->material.tau[2]), 2);
  deap_scene s;
  deap_scene_default(&s);
  deap_uq_options o = deap_uq_default_options();
  o.threads = argc > 1 ? atoi(argv[1]) : 0;
  if (argc > 2) o.sim.rtol = atof(argv[2]);
  if (argc > 3) o.sim.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  const double t0 = now();
  if (deap_uq_propagate(d, &s, &o, r, &err)) return 1;
  const double t1 = now();
  printf("monte carlo quasi-static %d, shift %.3g sd\n", r->mc_quasi_static, r->mc_reduction_shift);
  printf("1000 MC samples + %zu delta simulations, default scene, threads %d: %.3f s "
         "(energy %.4g mJ, sd %.3g mJ)\n", 2 * d->n + 1, o.threads, t1 - t0,
         r->out[DEAP_UQ_ENERGY_HARVESTED].value * 1e3, r->out[DEAP_UQ_ENERGY_HARVESTED].sd_mc * 1e3);
  char cmd[2048];
  snprintf(cmd, sizeof cmd, "%s %s/datasets/vhb4910-synthetic/tensile.csv "
           "%s/datasets/vhb4910-synthetic/relax.csv > /dev/null", DEAP_CLI_BENCH,
           DEAP_SOURCE_DIR_BENCH, DEAP_SOURCE_DIR_BENCH);
  const double t2 = now();
  const int rc = system(cmd);
  printf("main command on the bundled sample data (fit, simulation, uncertainty, check): %.3f s "
         "(exit %d)\n", now() - t2, rc);
  free(d);
  free(r);
  return 0;
}
