/* Speed against error (issue 11): deap_fit per backend (lm, gsl, ceres) x Jacobian kind
 * (analytic, forward and central differences; deap_lsq_options.jacobian) x problem x size, with
 * the error of each answer against the known truth (synthetic data) or the all-rows optimum (the
 * shared VHB 4910 files), the Pareto list of each problem (the fastest configuration at each
 * accuracy) and the floor (one residual-plus-Jacobian pass times the iterations taken). Not a
 * test; tools/bench_all.sh runs it and pastes its Markdown output into BENCHMARKS.md.
 *
 *   build/bench_speed_error OUT_DIR [--data DIR] [--repeats N] [--cap S] [--budget S]
 *                           [--max-rows N] [--problems yeoh,prony,joint,real]
 *
 * Problems (synthetic truth: Yeoh C = 25, -0.3, 0.012 kPa; Prony g = 0.35, 0.2, 0.15 at
 * tau = 3, 30, 200 s; slack film; noise 0.5 % of each record's peak stress, Gaussian, fixed seeds):
 *   yeoh   one tensile ramp to stretch 6, purely hyperelastic fit (0 Prony terms);
 *   prony  three single-step relaxations (stretch 2, 3, 4; 2 s ramp, 600 s hold), 3 terms;
 *   joint  two loading-unloading cycles (to 3 at 0.05/s, to 4 at 0.3/s) and two relaxations
 *          (stretch 2 and 4), 3 terms: the joint QLV fit;
 *   real   the 8 shared files of bench_all.sh's joint fit (5 relaxations, 3 loading-unloading,
 *          --gauge-length 80 --area 22), 3 terms, at 1000, 4000, 16000 rows per file and every row.
 * Sizes of the synthetic problems: 1e2 .. 1e6 rows in all (split evenly over the records, at most
 * --max-rows, default 1e6).
 * Error: "curve" is the RMS of (fitted - reference) stress over every row of every reference
 * record, % of that record's peak, averaged over the records; the reference is the noise-free
 * data of the truth (synthetic) or the all-rows gsl fit's prediction (real). "C10" is the
 * relative error of C10 against the same reference.
 * Timing: deap_fit from records already in memory (reading the real files is timed apart; one
 * untimed fit first at each size up to 1e5 rows, so the first configuration pays no cold start),
 * CLOCK_MONOTONIC wall and CLOCK_PROCESS_CPUTIME_ID CPU seconds; up to --repeats runs (default 3)
 * while the runs so far took under --cap seconds (default 2); a configuration whose time, scaled
 * from its previous size by the row ratio, would exceed --budget seconds (default 20) is skipped
 * and listed as such.
 * Evaluations: the tool is linked with -Wl,--wrap=deap_qlv_stress (CMakeLists.txt), so every QLV
 * history the fit simulates (the start's linear solves, trial steps, Jacobians) is counted and
 * timed: "J/r passes" are rows simulated with/without the Jacobian divided by the problem's rows.
 * The purely hyperelastic fit simulates no history: it folds the rows once into a QR factor.
 * Writes OUT_DIR/yeoh_<n>.csv and OUT_DIR/prony_<n>_<i>.csv (the synthetic data, for
 * tools/bench_peers.py) and OUT_DIR/runs.txt (one "key=value" line per configuration). */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/deapfit.h"
#include "fit_internal.h"
#include "prony.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define MAX_RECS 8
#define MAX_RUNS 512
#define N_BACKENDS 3
#define N_JACS 3
static const char *const backends[N_BACKENDS] = {"lm", "gsl", "ceres"};
static const char *const jac_names[N_JACS] = {"analytic", "forward", "central"};

/* ---- wrapped library functions: where a fit's time goes --------------------------------- */
/* Phases timed by wrapping the private functions deap_fit calls across translation units
 * (-Wl,--wrap, CMakeLists.txt): the build of the problem (rows compacted, weights, for a purely
 * hyperelastic fit the fold of every row into the QR factor), the Prony start (variable
 * projection over tau and the linear solves for g), the statistics of the answer (covariance,
 * identifiability, per-file statistics). A phase called inside another counts for the outer one;
 * QLV histories (deap_qlv_stress) outside every phase are the solve's evaluations. */
enum { PH_BUILD, PH_START, PH_FINISH, N_PHASES };
static double g_phase_s[N_PHASES], g_model_s;
static size_t g_rows_jac, g_rows_res;
static int g_depth;

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double cpu_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The phases are timed in this thread's CPU seconds: the machine is shared, and wall time then
 * measures the load as much as the work. */
static double thread_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void counters_reset(void) {
  memset(g_phase_s, 0, sizeof g_phase_s);
  g_model_s = 0;
  g_rows_jac = g_rows_res = 0;
}

#define TIMED(phase, call)                      \
  do {                                          \
    const int outer_ = g_depth++ == 0;          \
    const double t0_ = thread_now();            \
    rc = call;                                  \
    if (outer_) g_phase_s[phase] += thread_now() - t0_; \
    g_depth--;                                  \
  } while (0)

int __real_deap_qlv_stress(const deap_material *mat, deap_mode mode, const double *time,
                           const double *stretch, size_t n, double *stress, double *jac);
int __wrap_deap_qlv_stress(const deap_material *mat, deap_mode mode, const double *time,
                           const double *stretch, size_t n, double *stress, double *jac);
int __wrap_deap_qlv_stress(const deap_material *mat, deap_mode mode, const double *time,
                           const double *stretch, size_t n, double *stress, double *jac) {
  if (g_depth) return __real_deap_qlv_stress(mat, mode, time, stretch, n, stress, jac);
  const double t0 = thread_now();
  const int rc = __real_deap_qlv_stress(mat, mode, time, stretch, n, stress, jac);
  g_model_s += thread_now() - t0;
  if (jac) g_rows_jac += n;
  else g_rows_res += n;
  return rc;
}

int __real_deap__problem_build(const deap_record *const *recs, size_t n_recs,
                               const deap_fit_options *opt, int K, int compress, problem *pb,
                               deap_error *err);
int __wrap_deap__problem_build(const deap_record *const *recs, size_t n_recs,
                               const deap_fit_options *opt, int K, int compress, problem *pb,
                               deap_error *err);
int __wrap_deap__problem_build(const deap_record *const *recs, size_t n_recs,
                               const deap_fit_options *opt, int K, int compress, problem *pb,
                               deap_error *err) {
  int rc;
  TIMED(PH_BUILD, __real_deap__problem_build(recs, n_recs, opt, K, compress, pb, err));
  return rc;
}

int __real_deap__varpro_taus(problem *pb, const deap_material *shape, double *tau, int max_evals);
int __wrap_deap__varpro_taus(problem *pb, const deap_material *shape, double *tau, int max_evals);
int __wrap_deap__varpro_taus(problem *pb, const deap_material *shape, double *tau, int max_evals) {
  int rc;
  TIMED(PH_START, __real_deap__varpro_taus(pb, shape, tau, max_evals));
  return rc;
}

int __real_deap__prony_linear_start(problem *pb, const deap_material *shape, const double *tau,
                                    double *cost2, deap_material *mat, double *sigma0);
int __wrap_deap__prony_linear_start(problem *pb, const deap_material *shape, const double *tau,
                                    double *cost2, deap_material *mat, double *sigma0);
int __wrap_deap__prony_linear_start(problem *pb, const deap_material *shape, const double *tau,
                                    double *cost2, deap_material *mat, double *sigma0) {
  int rc;
  TIMED(PH_START, __real_deap__prony_linear_start(pb, shape, tau, cost2, mat, sigma0));
  return rc;
}

int __real_deap__fit_finish(problem *pb, const deap_fit_options *opt, candidate *c,
                            deap_params *out, deap_error *err);
int __wrap_deap__fit_finish(problem *pb, const deap_fit_options *opt, candidate *c,
                            deap_params *out, deap_error *err);
int __wrap_deap__fit_finish(problem *pb, const deap_fit_options *opt, candidate *c,
                            deap_params *out, deap_error *err) {
  int rc;
  TIMED(PH_FINISH, __real_deap__fit_finish(pb, opt, c, out, err));
  return rc;
}

/* ---- one problem: records to fit, reference records to score against --------------------- */
typedef struct bench_problem {
  const char *name;
  int K;
  size_t size;                 /* rows in all (synthetic) or the row cap per file (real; 0 = all) */
  size_t rows;                 /* rows the fit uses */
  deap_record *recs[MAX_RECS]; /* what is fitted */
  deap_record *refs[MAX_RECS]; /* the reference curves (same time and stretch) */
  size_t n_recs;
  double ref_C10;              /* Pa */
} bench_problem;

static void problem_clear(bench_problem *p) {
  for (size_t i = 0; i < p->n_recs; i++) {
    deap_record_free(p->recs[i]);
    deap_record_free(p->refs[i]);
  }
  p->n_recs = 0;
}

static deap_material truth(int K) {
  deap_material m = {.C10 = 2.5e4, .C20 = -300.0, .C30 = 12.0, .n_prony = K,
                     .slack = DEAP_SLACK_FILM};
  const double g[3] = {0.35, 0.2, 0.15}, tau[3] = {3.0, 30.0, 200.0};
  for (int k = 0; k < K; k++) {
    m.g[k] = g[k];
    m.tau[k] = tau[k];
  }
  return m;
}

/* One synthetic record and its noise-free twin into the problem. */
static int add_synth(bench_problem *p, const deap_synth_options *so) {
  const deap_material m = truth(p->K);
  deap_synth_options clean = *so;
  clean.noise_rel = 0.0;
  deap_error err;
  if (deap_synth(&m, so, &p->recs[p->n_recs], &err) ||
      deap_synth(&m, &clean, &p->refs[p->n_recs], &err)) {
    fprintf(stderr, "bench_speed_error: synth: %s\n", err.message);
    return 1;
  }
  p->rows += p->recs[p->n_recs]->n;
  p->n_recs++;
  return 0;
}

static int build_synthetic(bench_problem *p, const char *name, size_t n) {
  memset(p, 0, sizeof *p);
  p->name = name;
  p->size = n;
  p->ref_C10 = truth(0).C10;
  deap_synth_options so = deap_synth_default_options();
  so.noise_rel = 0.005;
  so.ramp_time = 2.0;
  so.hold_time = 600.0;
  int rc = 0;
  if (!strcmp(name, "yeoh")) {
    so.protocol = DEAP_PROTO_TENSILE;
    so.stretch_max = 6.0;
    so.n_points = n;
    so.seed = 11;
    return add_synth(p, &so);
  }
  p->K = 3;
  const double relax_l[3] = {2.0, 3.0, 4.0}, joint_l[2] = {2.0, 4.0};
  const int n_relax = !strcmp(name, "prony") ? 3 : 2;
  const size_t per = n / (size_t)(n_relax + (n_relax == 2 ? 2 : 0));
  so.n_points = per;
  so.protocol = DEAP_PROTO_RELAXATION;
  for (int i = 0; i < n_relax && !rc; i++) {
    so.stretch_max = n_relax == 3 ? relax_l[i] : joint_l[i];
    so.seed = 21 + (unsigned long)i;
    rc = add_synth(p, &so);
  }
  if (n_relax == 2) {
    so.protocol = DEAP_PROTO_CYCLIC;
    const double lmax[2] = {3.0, 4.0}, rate[2] = {0.05, 0.3};
    for (int i = 0; i < 2 && !rc; i++) {
      so.stretch_max = lmax[i];
      so.rate = rate[i];
      so.seed = 31 + (unsigned long)i;
      rc = add_synth(p, &so);
    }
  }
  return rc;
}

/* ---- error of an answer against the problem's reference ---------------------------------- */
static void score(const bench_problem *p, const deap_material *m, double *curve_pct,
                  double *c10_rel) {
  double sum = 0;
  for (size_t i = 0; i < p->n_recs; i++) {
    double pct = NAN;
    if (deap_predict_record(m, p->refs[i], NULL, NULL, &pct)) pct = NAN;
    sum += pct;
  }
  *curve_pct = sum / (double)p->n_recs;
  *c10_rel = fabs(m->C10 - p->ref_C10) / fabs(p->ref_C10);
}

/* ---- one configuration, repeated ---------------------------------------------------------- */
typedef struct run {
  char problem[16], backend[8], jac[12];
  size_t size, rows;
  int n_runs, iterations, converged, skipped;
  double t_min, t_med, t_max, cpu_min; /* s */
  double jac_passes, res_passes, model_s, cost, curve_pct, c10_rel, floor_s;
  double est_s;                        /* skipped: the estimated time */
  double phase_s[N_PHASES];            /* build, start, statistics (last run) */
  double pass_s, fold_s;               /* one r+J pass, and its part outside the model */
} run;

typedef struct bench_cfg {
  const char *out_dir, *data;
  int repeats;
  double cap, budget;
  size_t max_rows;
  char problems[64];
} bench_cfg;

static int cmp_double(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static deap_fit_options fit_options(const bench_problem *p, int b, int j) {
  deap_fit_options fo = deap_fit_default_options();
  fo.backend = backends[b];
  fo.lsq.jacobian = (deap_jacobian_kind)j;
  fo.prony_terms = p->K;
  fo.prediction_error = 0;
  fo.threads = 1;
  fo.max_rows_per_file = strcmp(p->name, "real") ? 0 : p->size;
  return fo;
}

static int time_config(const bench_cfg *c, const bench_problem *p, int b, int j, deap_params *par,
                       run *r) {
  const deap_fit_options fo = fit_options(p, b, j);
  double t[64], cpu = INFINITY, spent = 0, t_best = INFINITY;
  int n = 0;
  deap_error err;
  while (n < c->repeats && n < 64 && (n == 0 || spent < c->cap)) {
    counters_reset();
    const double c0 = cpu_now(), t0 = now();
    const int rc = deap_fit((const deap_record *const *)p->recs, p->n_recs, &fo, par, &err);
    t[n] = now() - t0;
    const double dc = cpu_now() - c0;
    cpu = dc < cpu ? dc : cpu;
    if (n == 0 || t[n] < t_best) { /* the breakdown of the fastest run */
      t_best = t[n];
      r->model_s = g_model_s;
      memcpy(r->phase_s, g_phase_s, sizeof g_phase_s);
      r->jac_passes = (double)g_rows_jac;
      r->res_passes = (double)g_rows_res;
    }
    spent += t[n++];
    if (rc && rc != DEAP_ENOCONV) {
      fprintf(stderr, "bench_speed_error: %s %s %s %zu: %s\n", p->name, backends[b], jac_names[j],
              p->size, err.message);
      return 1;
    }
  }
  qsort(t, (size_t)n, sizeof *t, cmp_double);
  r->n_runs = n;
  r->t_min = t[0];
  r->t_med = n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);
  r->t_max = t[n - 1];
  r->cpu_min = cpu;
  r->iterations = par->iterations;
  r->converged = par->converged;
  r->cost = par->cost;
  r->rows = par->rows.final_used;
  r->jac_passes /= (double)r->rows;
  r->res_passes /= (double)r->rows;
  score(p, &par->material, &r->curve_pct, &r->c10_rel);
  return 0;
}

/* One residual-plus-Jacobian pass over the problem's rows at the material m (CPU s, min of 3): the
 * streamed factor of a QLV fit (deap__eval_factor), or for the purely hyperelastic fit the
 * build of the problem, which folds every row into the QR factor once. */
static double pass_time(const bench_problem *p, const deap_material *m, double *fold_s) {
  const deap_fit_options fo = fit_options(p, 0, 0);
  double best = INFINITY;
  *fold_s = NAN;
  for (int rep = 0; rep < 3; rep++) {
    problem pb;
    memset(&pb, 0, sizeof pb);
    deap_error err;
    double t0 = thread_now();
    if (deap__problem_build((const deap_record *const *)p->recs, p->n_recs, &fo, p->K, 1, &pb, &err)) {
      deap__problem_free(&pb);
      return NAN;
    }
    double dt = thread_now() - t0;
    if (p->K > 0) {
      double sigma0[DEAP_MAX_INPUTS] = {0}, ss[DEAP_MAX_INPUTS];
      const double m0 = g_model_s;
      t0 = thread_now();
      if (deap__eval_factor(&pb, m, sigma0, pb.fac, ss)) dt = NAN;
      else dt = thread_now() - t0;
      if (dt < best) *fold_s = dt - (g_model_s - m0);
    } else if (dt < best) {
      *fold_s = dt;
    }
    deap__problem_free(&pb);
    best = dt < best ? dt : best;
  }
  return best;
}

/* ---- the shared VHB 4910 files and their all-rows reference ------------------------------ */
#define N_REAL 8
static const char *const real_files[N_REAL] = {
    "single-step-relaxation/1d5.csv",        "single-step-relaxation/2d0.csv",
    "single-step-relaxation/3d0.csv",        "single-step-relaxation/4d0.csv",
    "single-step-relaxation/6d0.csv",        "uniaxial-loading-unloading/0d01_2d0.csv",
    "uniaxial-loading-unloading/0d03_2d5.csv", "uniaxial-loading-unloading/0d05_2d0.csv"};

/* Reads the files (timed: *read_s, min of 3) and fits the reference (gsl, analytic, every row);
 * the reference records are its prediction on every row. Returns 0, 1 (error) or 2 (no data). */
static int build_real(bench_problem *p, const bench_cfg *c, deap_params *par, double *read_s,
                      double *write_s) {
  memset(p, 0, sizeof *p);
  p->name = "real";
  p->K = 3;
  deap_error err;
  *read_s = INFINITY;
  for (int rep = 0; rep < 3; rep++) {
    problem_clear(p);
    const double t0 = now();
    for (int f = 0; f < N_REAL; f++) {
      char path[4096];
      snprintf(path, sizeof path, "%s/%s", c->data, real_files[f]);
      deap_read_options ro = deap_read_default_options();
      ro.kind = f < 5 ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE;
      ro.gauge_length_m = 0.080; /* --gauge-length 80 (mm) */
      ro.area_m2 = 22e-6;        /* --area 22 (mm^2) */
      if (deap_record_read(path, &ro, &p->recs[f], &err)) {
        fprintf(stderr, "bench_speed_error: %s: %s (the real problem is skipped)\n", err.file, err.message);
        problem_clear(p);
        return 2;
      }
      p->n_recs++;
    }
    const double dt = now() - t0;
    *read_s = dt < *read_s ? dt : *read_s;
  }
  deap_fit_options fo = fit_options(p, 1, 0);
  if (deap_fit((const deap_record *const *)p->recs, p->n_recs, &fo, par, &err) &&
      !par->converged) {
    fprintf(stderr, "bench_speed_error: real reference fit: %s\n", err.message);
    return 1;
  }
  char out[4096];
  snprintf(out, sizeof out, "%s/real_reference.json", c->out_dir);
  *write_s = INFINITY;
  for (int rep = 0; rep < 3; rep++) {
    const double t0 = now();
    if (deap_params_write(out, par, 1, &err)) return 1;
    const double dt = now() - t0;
    *write_s = dt < *write_s ? dt : *write_s;
  }
  p->ref_C10 = par->material.C10;
  for (size_t f = 0; f < p->n_recs; f++) {
    const deap_record *r = p->recs[f];
    double *pred = malloc(r->n * sizeof *pred);
    if (!pred || deap_predict_record(&par->material, r, pred, NULL, NULL) ||
        deap_record_from_arrays(r->path, r->kind, r->mode, r->n, r->time, r->stretch, pred,
                                &p->refs[f], &err)) {
      free(pred);
      fprintf(stderr, "bench_speed_error: reference prediction of %s failed\n", r->path);
      return 1;
    }
    free(pred);
  }
  printf("Reference (real): gsl, analytic Jacobian, every row (%zu): C10 = %.6g Pa, cost %.10g, "
         "%d iterations, converged %d.\n\n", par->rows.final_used, par->material.C10, par->cost,
         par->iterations, par->converged);
  return 0;
}

/* ---- data for the peers ------------------------------------------------------------------ */
static void write_peer_data(const bench_cfg *c, const bench_problem *p, FILE *runs) {
  if (strcmp(p->name, "yeoh") && strcmp(p->name, "prony")) return;
  if (p->size > 100000) return;
  double lo = INFINITY, hi = 0;
  for (size_t i = 0; i < p->n_recs; i++) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s_%zu_%zu.csv", c->out_dir, p->name, p->size, i);
    deap_error err;
    if (deap_record_write_csv(path, p->recs[i], 1, &err)) {
      fprintf(stderr, "bench_speed_error: %s\n", err.message);
      return;
    }
    fprintf(runs, "data problem=%s size=%zu file=%s\n", p->name, p->size, path);
    if (p->K > 0) {
      double a, z;
      deap__prony_window(p->recs[i], &a, &z);
      lo = a < lo ? a : lo;
      hi = z > hi ? z : hi;
    }
  }
  if (p->K > 0) fprintf(runs, "window problem=%s size=%zu lo=%.17g hi=%.17g\n", p->name, p->size, lo, hi);
}

/* ---- the sweep --------------------------------------------------------------------------- */
typedef struct sweep {
  run runs[MAX_RUNS];
  size_t n;
} sweep;

/* Every backend x Jacobian kind on one problem at one size; prev_t[b][j] carries the last
 * time of that configuration (for the budget) and its rows. */
static int sweep_problem(const bench_cfg *c, const bench_problem *p, deap_params *par, sweep *s,
                         double prev_t[N_BACKENDS][N_JACS], size_t prev_rows[N_BACKENDS][N_JACS],
                         FILE *runs) {
  double t_pass = NAN, t_fold = NAN;
  if (p->rows <= 100000) { /* one untimed fit first: the first call pays for cold caches */
    const deap_fit_options fo = fit_options(p, 0, 0);
    deap_error err;
    (void)deap_fit((const deap_record *const *)p->recs, p->n_recs, &fo, par, &err);
  }
  for (int b = 0; b < N_BACKENDS; b++)
    for (int j = 0; j < N_JACS; j++) {
      if (s->n >= MAX_RUNS) return 1;
      run *r = &s->runs[s->n++];
      memset(r, 0, sizeof *r);
      snprintf(r->problem, sizeof r->problem, "%s", p->name);
      snprintf(r->backend, sizeof r->backend, "%s", backends[b]);
      snprintf(r->jac, sizeof r->jac, "%s", jac_names[j]);
      r->size = p->size;
      r->rows = p->rows;
      const double est = prev_rows[b][j] ? prev_t[b][j] * (double)p->rows / (double)prev_rows[b][j] : 0;
      if (est > c->budget) {
        r->skipped = 1;
        r->est_s = est;
        prev_t[b][j] = est;
        prev_rows[b][j] = p->rows;
        continue;
      }
      if (time_config(c, p, b, j, par, r)) return 1;
      prev_t[b][j] = r->t_min;
      prev_rows[b][j] = r->rows;
      if (isnan(t_pass)) t_pass = pass_time(p, &par->material, &t_fold);
      r->pass_s = t_pass;
      r->fold_s = t_fold;
      r->floor_s = t_pass * (p->K > 0 ? (double)(r->iterations > 0 ? r->iterations : 1) : 1.0);
      fprintf(runs, "run problem=%s size=%zu rows=%zu backend=%s jac=%s runs=%d min_s=%.6g "
              "median_s=%.6g max_s=%.6g cpu_min_s=%.6g iterations=%d jac_passes=%.3f "
              "res_passes=%.3f model_s=%.6g pass_s=%.6g cost=%.17g curve_pct=%.6g c10_rel=%.6g "
              "converged=%d\n", p->name, p->size, r->rows, r->backend, r->jac, r->n_runs, r->t_min,
              r->t_med, r->t_max, r->cpu_min, r->iterations, r->jac_passes, r->res_passes,
              r->model_s, t_pass, r->cost, r->curve_pct, r->c10_rel, r->converged);
      fflush(runs);
    }
  return 0;
}

/* ---- the report -------------------------------------------------------------------------- */
static void print_table(const sweep *s, const char *name) {
  printf("| rows | backend | Jacobian | wall s min / median / max (runs) | CPU s (min) | iterations "
         "| J / r passes | model s | x floor | final cost | curve err %% | C10 err |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (size_t i = 0; i < s->n; i++) {
    const run *r = &s->runs[i];
    if (strcmp(r->problem, name)) continue;
    if (r->skipped) {
      printf("| %zu | %s | %s | skipped: about %.0f s from the previous size (budget) | | | | | | | | |\n",
             r->rows, r->backend, r->jac, r->est_s);
      continue;
    }
    printf("| %zu | %s | %s | %.4g / %.4g / %.4g (%d) | %.4g | %d%s | %.1f / %.1f | %.3g | %.1f | "
           "%.10g | %.3g | %.2e |\n",
           r->rows, r->backend, r->jac, r->t_min, r->t_med, r->t_max, r->n_runs, r->cpu_min,
           r->iterations, r->converged ? "" : " (not converged)", r->jac_passes, r->res_passes,
           r->model_s, r->cpu_min / r->floor_s, r->cost, r->curve_pct, r->c10_rel);
  }
  printf("\n");
}

static const run *g_sort_runs;
static int cmp_time(const void *a, const void *b) {
  const run *x = &g_sort_runs[*(const size_t *)a], *y = &g_sort_runs[*(const size_t *)b];
  return (x->cpu_min > y->cpu_min) - (x->cpu_min < y->cpu_min);
}

/* The fastest configuration at each accuracy: runs by time, each kept when its curve error is
 * below that of every faster run (by more than 0.1 %: equal optima are one accuracy). */
static void print_pareto(const sweep *s, const char *name) {
  size_t idx[MAX_RUNS], n = 0;
  for (size_t i = 0; i < s->n; i++)
    if (!strcmp(s->runs[i].problem, name) && !s->runs[i].skipped) idx[n++] = i;
  g_sort_runs = s->runs;
  qsort(idx, n, sizeof *idx, cmp_time);
  printf("Pareto list (fastest configuration at each accuracy, by CPU seconds, the load-robust "
         "figure):\n\n| CPU s | wall s (min) | curve err %% | C10 err | rows | backend | Jacobian |\n"
         "|---|---|---|---|---|---|---|\n");
  double best = INFINITY;
  for (size_t k = 0; k < n; k++) {
    const run *r = &s->runs[idx[k]];
    if (!(r->curve_pct < best * 0.999)) continue;
    best = r->curve_pct;
    printf("| %.4g | %.4g | %.4g | %.2e | %zu | %s | %s |\n", r->cpu_min, r->t_min, r->curve_pct, r->c10_rel, r->rows,
           r->backend, r->jac);
  }
  printf("\n");
}

/* Floor at the largest size each problem ran with the analytic Jacobian. */
static void print_floor(const sweep *s, const char *name) {
  size_t big = 0;
  for (size_t i = 0; i < s->n; i++) {
    const run *r = &s->runs[i];
    if (!strcmp(r->problem, name) && !r->skipped && !strcmp(r->jac, "analytic") && r->rows > big)
      big = r->rows;
  }
  if (!big) return;
  printf("Floor at %zu rows (analytic Jacobian), CPU seconds of the fit's thread: one "
         "residual-plus-Jacobian pass x iterations%s. "
         "Where the total goes: the problem's build, the Prony start (variable projection), the "
         "QLV histories of the solve, the QR folds of its passes (passes x the fold part of one "
         "pass), the statistics of the answer, and the rest (the backend's linear algebra and "
         "bookkeeping).\n\n"
         "| backend | one pass | iterations | floor | total (CPU min) | total / floor | build | start "
         "| histories | QR folds | statistics | rest |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|\n", big,
         strcmp(name, "yeoh") ? "" : " (the purely hyperelastic fit passes over the rows once, in "
                                     "the build: floor = one pass, the fold into the QR factor)");
  for (size_t i = 0; i < s->n; i++) {
    const run *r = &s->runs[i];
    if (strcmp(r->problem, name) || r->skipped || strcmp(r->jac, "analytic") || r->rows != big) continue;
    const double folds = strcmp(name, "yeoh") ? r->jac_passes * r->fold_s : 0.0;
    const double rest = r->cpu_min - r->phase_s[PH_BUILD] - r->phase_s[PH_START] - r->model_s - folds -
                        r->phase_s[PH_FINISH];
    printf("| %s | %.4g | %d | %.4g | %.4g | %.1f | %.4g | %.4g | %.4g | %.4g | %.4g | %.4g |\n",
           r->backend, r->pass_s, r->iterations, r->floor_s, r->cpu_min, r->cpu_min / r->floor_s,
           r->phase_s[PH_BUILD], r->phase_s[PH_START], r->model_s, folds, r->phase_s[PH_FINISH], rest);
  }
  printf("\n");
}

static int parse_args(int argc, char **argv, bench_cfg *c) {
  if (argc < 2) return 1;
  *c = (bench_cfg){.out_dir = argv[1], .data = "../shared/data/vhb4910-zhao", .repeats = 3,
                   .cap = 2.0, .budget = 20.0, .max_rows = 1000000};
  snprintf(c->problems, sizeof c->problems, "yeoh,prony,joint,real");
  for (int i = 2; i < argc; i++) {
    if (i + 1 >= argc) return 1;
    const char *k = argv[i], *v = argv[++i];
    if (!strcmp(k, "--data")) c->data = v;
    else if (!strcmp(k, "--repeats")) c->repeats = atoi(v);
    else if (!strcmp(k, "--cap")) c->cap = atof(v);
    else if (!strcmp(k, "--budget")) c->budget = atof(v);
    else if (!strcmp(k, "--max-rows")) c->max_rows = (size_t)atof(v);
    else if (!strcmp(k, "--problems")) snprintf(c->problems, sizeof c->problems, "%s", v);
    else return 1;
  }
  return c->repeats < 1 || c->repeats > 64;
}

static void describe(const char *name) {
  if (!strcmp(name, "yeoh"))
    printf("#### yeoh: one synthetic tensile ramp to stretch 6, purely hyperelastic fit\n\n");
  else if (!strcmp(name, "prony"))
    printf("#### prony: three synthetic single-step relaxations (stretch 2, 3, 4), 3 Prony terms\n\n");
  else if (!strcmp(name, "joint"))
    printf("#### joint: two synthetic loading-unloading cycles + two relaxations, 3 Prony terms\n\n");
  else
    printf("#### real: the 8 shared VHB 4910 files, 3 Prony terms, rows per file 1000, 4000, "
           "16000, all (`--gauge-length 80 --area 22`); error against the all-rows optimum\n\n");
}

/* Sizes of one problem: every row count of the synthetic ones up to max_rows; the row caps of
 * the real one (0 = every row, last). */
static int run_problem(const bench_cfg *c, const char *name, deap_params *par, sweep *s, FILE *runs) {
  double prev_t[N_BACKENDS][N_JACS] = {{0}};
  size_t prev_rows[N_BACKENDS][N_JACS] = {{0}};
  bench_problem p;
  describe(name);
  if (!strcmp(name, "real")) {
    double read_s, write_s;
    const int rc = build_real(&p, c, par, &read_s, &write_s);
    if (rc == 2) {
      printf("(skipped: %s is absent)\n\n", c->data);
      return 0;
    }
    if (rc) return 1;
    printf("Outside the fit (min of 3): reading the 8 files %.4g s, writing the parameter file "
           "%.4g s.\n\n", read_s, write_s);
    const size_t caps[4] = {1000, 4000, 16000, 0};
    for (int k = 0; k < 4; k++) {
      p.size = caps[k];
      p.rows = 0;
      for (size_t f = 0; f < p.n_recs; f++) p.rows += caps[k] && p.recs[f]->n > caps[k] ? caps[k] : p.recs[f]->n;
      if (sweep_problem(c, &p, par, s, prev_t, prev_rows, runs)) return 1;
    }
    problem_clear(&p);
  } else {
    for (size_t n = 100; n <= c->max_rows; n *= 10) {
      if (build_synthetic(&p, name, n)) return 1;
      write_peer_data(c, &p, runs);
      const int rc = sweep_problem(c, &p, par, s, prev_t, prev_rows, runs);
      problem_clear(&p);
      if (rc) return 1;
    }
  }
  print_table(s, name);
  print_pareto(s, name);
  print_floor(s, name);
  fflush(stdout);
  return 0;
}

int main(int argc, char **argv) {
  bench_cfg c;
  if (parse_args(argc, argv, &c)) {
    fprintf(stderr, "usage: bench_speed_error OUT_DIR [--data DIR] [--repeats N] [--cap S] "
                    "[--budget S] [--max-rows N] [--problems yeoh,prony,joint,real]\n");
    return 2;
  }
  char path[4096];
  snprintf(path, sizeof path, "%s/runs.txt", c.out_dir);
  FILE *runs = fopen(path, "w");
  static sweep s;
  deap_params *par = malloc(sizeof *par);
  if (!runs || !par) {
    fprintf(stderr, "bench_speed_error: cannot write %s\n", path);
    return 1;
  }
  printf("Times: deap_fit from records in memory, wall s min / median / max of up to %d runs "
         "(fewer once %.3g s were spent), CPU s the least of them; a configuration whose time "
         "scaled from its previous size exceeds %.3g s is skipped. Passes: rows of QLV history "
         "simulated with / without the Jacobian, over the rows fitted. x floor: CPU over one "
         "residual-plus-Jacobian pass x iterations, both in CPU seconds. Model s: CPU seconds in the "
         "QLV histories of the solve.\n\n", c.repeats, c.cap, c.budget);
  const char *names[4] = {"yeoh", "prony", "joint", "real"};
  int rc = 0;
  for (int k = 0; k < 4 && !rc; k++)
    if (strstr(c.problems, names[k])) rc = run_problem(&c, names[k], par, &s, runs);
  fclose(runs);
  free(par);
  return rc;
}
