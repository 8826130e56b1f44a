/* Joint viscoelastic fit benchmark behind issue 3: the 5 single-step relaxation files and 3
 * uniaxial loading-unloading files of ../shared/data/vhb4910-zhao (read in place, never copied),
 * fitted together by deap_fit with 3 Prony terms and with auto term selection, at several
 * downsampling settings; for each, the error the downsampling causes, measured on the full data.
 * Not a test; tools/bench_fit.sh runs it (and tools/bench_joint_scipy.py on the selection below).
 *
 *   build/bench_joint SHARED_DATA_DIR OUT_DIR [REPEATS] [BACKEND] [3|all]
 *
 * (the last argument "3" skips the auto term selection, which takes minutes on the full data)
 * Timing: min of REPEATS (default 3) deap_fit calls from already-read records (read time
 * reported separately). Error of a setting: the fitted material evaluated with deap_qlv_stress
 * over every full record, per-file RMS residual as % of the file's peak stress, compared with the
 * full-data fit (max_rows_per_file = 0), plus the largest relative parameter difference.
 * Scipy selection: OUT_DIR/joint_<i>.csv hold each file reduced to at most SCIPY_ROWS rows (every
 * row of the ramp up to the peak stretch thinned to half of them by a stride, the rest by a
 * uniform stride, last row kept); deap_fit is timed on exactly those rows (as records built with
 * deap_record_from_arrays, no further downsampling) and prints "selection" lines for the scipy
 * script. */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/deapfit.h"
#include "prony.h"
#include "params_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define N_FILES 8
#define SCIPY_ROWS 1000
static const char *const files[N_FILES] = {
    "single-step-relaxation/1d5.csv",          "single-step-relaxation/2d0.csv",
    "single-step-relaxation/3d0.csv",          "single-step-relaxation/4d0.csv",
    "single-step-relaxation/6d0.csv",          "uniaxial-loading-unloading/0d01_2d0.csv",
    "uniaxial-loading-unloading/0d03_2d5.csv", "uniaxial-loading-unloading/0d05_1d5_1.csv"};
#define N_RELAX 5

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Per-file RMS residual of mat over the full records, % of peak stress; returns the mean. */
static double full_data_error(const deap_material *mat, deap_record *const *recs, double *pct) {
  double mean = 0;
  for (int f = 0; f < N_FILES; f++) {
    const deap_record *r = recs[f];
    double *P = malloc(r->n * sizeof *P);
    if (!P || deap_qlv_stress(mat, r->mode, r->time, r->stretch, r->n, P, NULL)) {
      free(P);
      pct[f] = NAN;
      continue;
    }
    double ss = 0, peak = 0;
    for (size_t i = 0; i < r->n; i++) {
      ss += (P[i] - r->stress[i]) * (P[i] - r->stress[i]);
      if (r->stress[i] > peak) peak = r->stress[i];
    }
    pct[f] = 100.0 * sqrt(ss / (double)r->n) / peak;
    mean += pct[f] / N_FILES;
    free(P);
  }
  return mean;
}

/* Largest relative difference of C, g and tau between two materials with the same term count. */
static double max_param_diff(const deap_material *a, const deap_material *b) {
  if (a->n_prony != b->n_prony) return NAN;
  double d = 0;
  const double ca[3] = {a->C10, a->C20, a->C30}, cb[3] = {b->C10, b->C20, b->C30};
  for (int j = 0; j < 3; j++) d = fmax(d, fabs(ca[j] - cb[j]) / fmax(fabs(cb[j]), 1e-300));
  for (int k = 0; k < a->n_prony; k++) {
    d = fmax(d, fabs(a->g[k] - b->g[k]) / fmax(fabs(b->g[k]), 1e-300));
    d = fmax(d, fabs(a->tau[k] - b->tau[k]) / b->tau[k]);
  }
  return d;
}

static void print_material(const char *tag, const deap_params *p) {
  const deap_material *m = &p->material;
  printf("%s C10=%.6g C20=%.6g C30=%.6g g_inf=%.4g", tag, m->C10, m->C20, m->C30,
         deap_material_g_inf(m));
  for (int k = 0; k < m->n_prony; k++) printf(" g%d=%.4g tau%d=%.4g", k + 1, m->g[k], k + 1, m->tau[k]);
  printf("\n");
}

/* Rows of rec kept for the scipy comparison: see the header comment. */
static size_t select_rows(const deap_record *rec, size_t *idx) {
  const size_t n = rec->n, head = rec->peak_index + 1;
  if (n <= SCIPY_ROWS) {
    for (size_t i = 0; i < n; i++) idx[i] = i;
    return n;
  }
  size_t count = 0;
  const size_t head_stride = head > SCIPY_ROWS / 2 ? (head + SCIPY_ROWS / 2 - 1) / (SCIPY_ROWS / 2) : 1;
  for (size_t i = 0; i < head; i += head_stride) idx[count++] = i;
  if (idx[count - 1] != head - 1) idx[count++] = head - 1;
  const size_t left = SCIPY_ROWS - count, tail = n - head;
  const size_t stride = tail > left ? (tail + left - 1) / left : 1;
  for (size_t i = head + stride - 1; i < n; i += stride) idx[count++] = i;
  if (idx[count - 1] != n - 1) idx[count++] = n - 1;
  return count;
}

/* The command line: bench_joint SHARED_DATA_DIR OUT_DIR [REPEATS] [BACKEND] [3|all]. */
typedef struct bench_cfg {
  const char *data, *out_dir, *backend;
  int reps;            /* timed repeats of each downsampled fit (the full fit runs once) */
  int n_term_settings; /* 1: 3 terms only, 2: 3 terms and DEAP_PRONY_AUTO */
} bench_cfg;

/* Reads the N_FILES shared files into recs; returns 0 or 1. */
static int read_files(const bench_cfg *c, deap_record **recs) {
  deap_error err;
  double t_read = now();
  for (int f = 0; f < N_FILES; f++) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", c->data, files[f]);
    deap_read_options ro = deap_read_default_options();
    ro.kind = f < N_RELAX ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE;
    ro.gauge_length_m = 0.080; /* --gauge-length 80 (mm) */
    ro.area_m2 = 22e-6;        /* --area 22 (mm^2) */
    if (deap_record_read(path, &ro, &recs[f], &err)) {
      fprintf(stderr, "bench_joint: %s\n", err.message);
      return 1;
    }
    printf("file %d %s rows=%zu\n", f, files[f], recs[f]->n);
  }
  t_read = now() - t_read;
  printf("read 8 files: %.1f ms\n", 1e3 * t_read);
  return 0;
}

/* The joint fits at each term setting and row limit (row limit 0, the full fit, into full; the
 * others into par), each compared with the full fit on all rows. Returns 0 or 1. */
static int fit_sweep(const bench_cfg *c, deap_record **recs, deap_params *full,
                     deap_params *par) {
  const deap_record *const *rc = (const deap_record *const *)recs;
  deap_error err;
  const int term_settings[2] = {3, DEAP_PRONY_AUTO};
  const size_t row_settings[5] = {0, 8000, 4000, 2000, 1000};
  for (int ts = 0; ts < c->n_term_settings; ts++) {
    for (int rs = 0; rs < 5; rs++) {
      deap_fit_options fo = deap_fit_default_options();
      fo.backend = c->backend;
      fo.prony_terms = term_settings[ts];
      fo.max_rows_per_file = row_settings[rs];
      double best = INFINITY;
      int status = 0;
      deap_params *dst = rs == 0 ? full : par;
      for (int rep = 0; rep < (rs == 0 ? 1 : c->reps); rep++) {
        const double t0 = now();
        status = deap_fit(rc, N_FILES, &fo, dst, &err);
        const double dt = now() - t0;
        if (status && status != DEAP_ENOCONV) {
          fprintf(stderr, "bench_joint: %s\n", err.message);
          return 1;
        }
        best = fmin(best, dt);
      }
      size_t used = 0;
      for (size_t f = 0; f < dst->n_inputs; f++) used += dst->inputs[f].rows_used;
      double pct[N_FILES], pct_full[N_FILES];
      const double mean = full_data_error(&dst->material, recs, pct);
      const double mean_full = full_data_error(&full->material, recs, pct_full);
      printf("joint backend=%s terms=%s K=%d max_rows=%zu rows_used=%zu min_ms=%.1f%s "
             "iterations=%d converged=%d full_rms_pct_mean=%.4f (full fit %.4f, ratio %.4f) "
             "max_param_reldiff=%.2e\n",
             c->backend, term_settings[ts] == DEAP_PRONY_AUTO ? "auto" : "3",
             dst->material.n_prony, row_settings[rs], used, 1e3 * best,
             rs == 0 ? " (1 run)" : "", dst->iterations, dst->converged, mean, mean_full,
             mean / mean_full, max_param_diff(&dst->material, &full->material));
      printf("  per-file RMS %% of peak on the full data:");
      for (int f = 0; f < N_FILES; f++) printf(" %.3f", pct[f]);
      printf("\n");
      print_material("  params", dst);
      if (dst->prony_selection[0]) printf("  selection: %s\n", dst->prony_selection);
      fflush(stdout);
    }
  }
  return 0;
}

/* The scipy selection of file f: written to OUT_DIR/joint_f.csv and read back into *sel.
 * Returns 0 or 1. */
static int write_selection(const bench_cfg *c, int f, const deap_record *r, deap_record **sel) {
  deap_error err;
  /* calloc, not malloc: GCC's -Wmaybe-uninitialized misreads select_rows once inlined here */
  size_t *idx = calloc(r->n, sizeof *idx);
  double *t = malloc(r->n * sizeof *t), *l = malloc(r->n * sizeof *l);
  double *s = malloc(r->n * sizeof *s);
  if (!idx || !t || !l || !s) return 1;
  const size_t m = select_rows(r, idx);
  char path[4096];
  snprintf(path, sizeof path, "%s/joint_%d.csv", c->out_dir, f);
  FILE *fp = fopen(path, "w");
  if (!fp) return 1;
  fprintf(fp, "time_s,stretch,stress_Pa\n");
  for (size_t i = 0; i < m; i++) {
    t[i] = r->time[idx[i]];
    l[i] = r->stretch[idx[i]];
    s[i] = r->stress[idx[i]];
    fprintf(fp, "%.17g,%.17g,%.17g\n", t[i], l[i], s[i]);
  }
  fclose(fp);
  if (deap_record_from_arrays(path, r->kind, r->mode, m, t, l, s, sel, &err)) {
    fprintf(stderr, "bench_joint: selection %d: %s\n", f, err.message);
    return 1;
  }
  double lo, hi; /* the window deap_fit derives from these rows */
  deap__prony_window(*sel, &lo, &hi);
  printf("selection_file %d path=%s rows=%zu tau_window=%.6g,%.6g\n", f, path, m, lo, hi);
  free(idx), free(t), free(l), free(s);
  return 0;
}

/* Times deap_fit (3 terms) on exactly the selected rows, into par. Returns 0 or 1. */
static int selection_fit(const bench_cfg *c, deap_record **sel, deap_params *par) {
  deap_error err;
  deap_fit_options fo = deap_fit_default_options();
  fo.backend = c->backend;
  fo.prony_terms = 3;
  double best = INFINITY;
  for (int rep = 0; rep < c->reps; rep++) {
    const double t0 = now();
    int status = deap_fit((const deap_record *const *)sel, N_FILES, &fo, par, &err);
    best = fmin(best, now() - t0);
    if (status && status != DEAP_ENOCONV) {
      fprintf(stderr, "bench_joint: selection fit: %s\n", err.message);
      return 1;
    }
  }
  printf("selection_fit backend=%s min_ms=%.2f cost=%.17g rms_Pa=%.6g iterations=%d\n",
         c->backend, 1e3 * best, par->cost, par->rms_Pa, par->iterations);
  print_material("  selection_params", par);
  printf("selection_start C10=%.17g C20=%.17g C30=%.17g\n", par->material.C10, par->material.C20,
         par->material.C30);
  return 0;
}

int main(int argc, char **argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: bench_joint SHARED_DATA_DIR OUT_DIR [REPEATS] [BACKEND] [3|all]\n");
    return 2;
  }
  const bench_cfg c = {.data = argv[1], .out_dir = argv[2],
                       .reps = argc > 3 ? atoi(argv[3]) : 3,
                       .backend = argc > 4 ? argv[4] : "lm",
                       .n_term_settings = argc > 5 && strcmp(argv[5], "3") == 0 ? 1 : 2};
  if (c.reps < 1) return 2;
  deap_record *recs[N_FILES];
  if (read_files(&c, recs)) return 1;
  deap_params *full = malloc(sizeof *full), *par = malloc(sizeof *par);
  if (!full || !par) return 1;
  if (fit_sweep(&c, recs, full, par)) return 1;
  /* the scipy selection: write it, and time deap_fit (3 terms) on exactly those rows */
  deap_record *sel[N_FILES];
  for (int f = 0; f < N_FILES; f++)
    if (write_selection(&c, f, recs[f], &sel[f])) return 1;
  if (selection_fit(&c, sel, par)) return 1;
  for (int f = 0; f < N_FILES; f++) {
    deap_record_free(sel[f]);
    deap_record_free(recs[f]);
  }
  free(full);
  free(par);
  return 0;
}
