/* Benchmark of the uncertainty propagation (issue 10's speed must-show): 1000 Monte Carlo samples
 * on the default scene with the bundled synthetic truth (target < 1 s on this 2-core machine),
 * and the whole main command on the bundled sample data (target < 2 s). Prints the machine, the
 * load average before and after, and min / median / max wall time of REPEATS runs for 1 thread
 * and for every online CPU; the energy's Monte Carlo sd is printed to 17 digits per thread count
 * (the results must be byte-identical). The machine is shared: quote the minimum and the median
 * with the load they were measured at.
 * Usage: bench_uq [REPEATS [RTOL [qs]]]   (RTOL and qs: experiments with the simulator's
 * tolerance and a quasi-static cycle; not run by the tests) */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/deapfit.h"
#include "deapfit/uncertainty.h"
#include "uq_result_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/utsname.h>
#include <time.h>
#include <unistd.h>

#define MAX_REPEATS 50

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* CPU seconds of this process (self) or of its finished children */
static double cpu(int who) {
  struct rusage u;
  getrusage(who, &u);
  return (double)u.ru_utime.tv_sec + 1e-6 * (double)u.ru_utime.tv_usec +
         (double)u.ru_stime.tv_sec + 1e-6 * (double)u.ru_stime.tv_usec;
}

static void load(const char *when) {
  char buf[128] = "?";
  FILE *f = fopen("/proc/loadavg", "r");
  if (f) {
    if (!fgets(buf, sizeof buf, f)) buf[0] = '\0';
    fclose(f);
  }
  buf[strcspn(buf, "\n")] = '\0';
  printf("load average %s: %s\n", when, buf);
}

static void machine(void) {
  struct utsname u;
  if (uname(&u) == 0) printf("machine: %s %s %s\n", u.sysname, u.release, u.machine);
  printf("cpus online: %ld\n", sysconf(_SC_NPROCESSORS_ONLN));
  FILE *f = fopen("/proc/cpuinfo", "r");
  if (!f) return;
  char line[512];
  while (fgets(line, sizeof line, f))
    if (!strncmp(line, "model name", 10)) {
      printf("cpu: %s", strchr(line, ':') ? strchr(line, ':') + 2 : line);
      break;
    }
  fclose(f);
}

static int cmp(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* wall times t and CPU times c of n repeats (sorted in place) */
static void stats(const char *what, double *t, double *c, int n) {
  qsort(t, (size_t)n, sizeof *t, cmp);
  qsort(c, (size_t)n, sizeof *c, cmp);
  printf("%s:\n  wall min %.3f s, median %.3f s, max %.3f s; CPU min %.3f s, median %.3f s "
         "(%d repeats)\n", what, t[0], t[n / 2], t[n - 1], c[0], c[n / 2], n);
}

int main(int argc, char **argv) {
  const char *truth = DEAP_SOURCE_DIR_BENCH "/datasets/vhb4910-synthetic/truth-params.json";
  int repeats = argc > 1 ? atoi(argv[1]) : 5;
  if (repeats < 1 || repeats > MAX_REPEATS) repeats = 5;
  deap_param_dist *d = malloc(sizeof *d);
  deap_uq_result *r = malloc(sizeof *r);
  deap_error err;
  if (!d || !r || deap_uq_dist_read(truth, d, &err)) return 1;
  /* 2 % relative sd on every parameter, independent */
  double v[DEAP_UQ_MAX_P] = {d->material.C10, fabs(d->material.C20), d->material.C30};
  for (int k = 0; k < d->material.n_prony; k++) {
    v[DEAP_YEOH_N + 2 * k] = d->material.g[k];
    v[DEAP_YEOH_N + 2 * k + 1] = d->material.tau[k];
  }
  for (size_t i = 0; i < d->n; i++) d->covariance[i * DEAP_UQ_MAX_P + i] = pow(0.02 * v[i], 2);
  deap_scene s;
  deap_scene_default(&s);
  deap_uq_options o = deap_uq_default_options();
  if (argc > 2) o.sim.rtol = atof(argv[2]);
  if (argc > 3) o.sim.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  machine();
  load("before");
  const long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
  const int counts[2] = {1, ncpu > 1 ? (int)ncpu : 1};
  for (int c = 0; c < (counts[1] > 1 ? 2 : 1); c++) {
    double t[MAX_REPEATS], u[MAX_REPEATS];
    o.threads = counts[c];
    for (int k = 0; k < repeats; k++) {
      const double t0 = now(), u0 = cpu(RUSAGE_SELF);
      if (deap_uq_propagate(d, &s, &o, r, &err)) return 1;
      t[k] = now() - t0;
      u[k] = cpu(RUSAGE_SELF) - u0;
    }
    char what[160];
    snprintf(what, sizeof what, "%d MC samples + %zu delta simulations, default scene, %d thread%s",
             o.n_samples, 2 * d->n + 1, o.threads, o.threads > 1 ? "s" : "");
    stats(what, t, u, repeats);
    printf("  energy harvested %.17g J, MC sd %.17g J, MC quasi-static %d\n",
           r->out[DEAP_UQ_ENERGY_HARVESTED].value, r->out[DEAP_UQ_ENERGY_HARVESTED].sd_mc,
           r->mc_quasi_static);
  }
  char cmd[2048];
  snprintf(cmd, sizeof cmd, "%s %s/datasets/vhb4910-synthetic/tensile.csv "
           "%s/datasets/vhb4910-synthetic/relax.csv > /dev/null", DEAP_CLI_BENCH,
           DEAP_SOURCE_DIR_BENCH, DEAP_SOURCE_DIR_BENCH);
  double t[MAX_REPEATS], u[MAX_REPEATS];
  int rc = 0;
  for (int k = 0; k < repeats; k++) {
    const double t0 = now(), u0 = cpu(RUSAGE_CHILDREN);
    rc |= system(cmd);
    t[k] = now() - t0;
    u[k] = cpu(RUSAGE_CHILDREN) - u0;
  }
  stats("main command on the bundled sample data (fit, simulation, uncertainty, check), "
        "all CPUs", t, u, repeats);
  printf("  exit status %d\n", rc);
  load("after");
  free(d);
  free(r);
  return 0;
}
