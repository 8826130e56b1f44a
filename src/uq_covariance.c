/* Parameter distributions for the propagation: the fit's own (noise-only) covariance, and a
 * covariance that holds for autocorrelated residuals.
 *
 * Why a bootstrap: the residuals of a real fit are model error, correlated over the whole history
 * of a file, so the iid covariance (J^T J)^-1 s^2 is far too narrow (fits of the same files with
 * all rows or 1000 rows per file differ by 20-40 % in C10 while each claims 1 %). Resampling whole
 * files and contiguous blocks of each history keeps that correlation inside a resampled unit.
 *
 * How, without refitting: with per-row weighted residuals r_i = w (y_i - P_i(theta)) and Jacobian
 * J_i at the fit, the normal-equation pieces A_b = sum_{i in b} J_i J_i^T w^2 and
 * g_b = sum_{i in b} J_i r_i w are summed per block b. A replicate draws an Exp(1) weight per file
 * and per block (a Bayesian, two-level bootstrap: weights never vanish, so every parameter stays
 * identified), and its parameter deviation is the Gauss-Newton step of the reweighted problem,
 * (sum m_b A_b)^-1 (sum m_b g_b), minus the step of the unweighted problem. That is the
 * linearised bootstrap (one Gauss-Newton step from the optimum, exact for a linear model). With
 * several files the two-level weights count the within-file spread twice (wide side); with a few
 * blocks the variance estimate itself is uncertain (about 25 % in sd for 8 blocks of one file). */
#include "params_internal.h"
#include "deapfit/uncertainty.h"
#include "internal.h"
#include "prony.h"

#include <gsl/gsl_linalg.h>
#include <jansson.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MP DEAP_UQ_MAX_P

deap_bootstrap_options deap_bootstrap_default_options(void) {
  return (deap_bootstrap_options){.n_replicates = 2000, .blocks_per_file = 8, .seed = 1};
}

static void dist_init(const deap_material *mat, deap_param_dist *d) {
  memset(d, 0, sizeof *d);
  d->material = *mat;
  d->n = deap_material_n_params(mat);
  d->tau_window_s[0] = d->tau_window_s[1] = NAN;
  for (int m = 0; m < DEAP_N_MODES; m++) d->fitted_stretch_max[m] = NAN;
}

static void note_stretch(deap_param_dist *d, deap_mode mode, double peak) {
  if (!isfinite(peak) || mode < 0 || mode >= DEAP_N_MODES) return;
  if (!(peak <= d->fitted_stretch_max[mode])) d->fitted_stretch_max[mode] = peak;
}

static void append(char *buf, size_t n, const char *text) {
  const size_t len = strlen(buf);
  if (len + 1 < n) snprintf(buf + len, n - len, "%s%s", len ? "; " : "", text);
}

/* The fit's flags (not identifiable, on a bound) of each parameter of the distribution. */
static void mark_flags(const deap_params *p, deap_param_dist *out) {
  for (size_t i = 0; i < p->n_fit_params; i++)
    for (size_t a = 0; a < out->n; a++) {
      char name[16];
      if (!strcmp(p->names[i], deap_uq_param_name(a, name, sizeof name)))
        out->flagged[a] = !p->identifiable[i] || p->at_bound[i];
    }
}

int deap_uq_noise_only(const deap_params *p, deap_param_dist *out, deap_error *err) {
  if (!isfinite(p->material.C10))
    return DEAP_FAIL(err, DEAP_EINVAL, "the parameter set has no Yeoh constants");
  dist_init(&p->material, out);
  mark_flags(p, out);
  out->method = DEAP_UQ_NOISE_ONLY;
  for (size_t f = 0; f < p->n_inputs; f++) note_stretch(out, p->inputs[f].mode, p->inputs[f].peak_stretch);
  int idx[DEAP_MAX_FIT_PARAMS];
  for (size_t i = 0; i < p->n_fit_params; i++) {
    idx[i] = -1;
    for (size_t a = 0; a < out->n; a++) {
      char name[16];
      if (!strcmp(p->names[i], deap_uq_param_name(a, name, sizeof name))) idx[i] = (int)a;
    }
  }
  char held[256] = "";
  for (size_t i = 0; i < p->n_fit_params; i++) {
    if (idx[i] < 0) continue;
    const double v = p->has_covariance ? p->covariance[i * DEAP_MAX_FIT_PARAMS + i] : NAN;
    if (!(v >= 0) || !isfinite(v) || p->at_bound[i]) {
      append(held, sizeof held, p->names[i]);
      continue;
    }
    for (size_t j = 0; j < p->n_fit_params; j++) {
      const double w = p->covariance[j * DEAP_MAX_FIT_PARAMS + j];
      if (idx[j] < 0 || !(w >= 0) || !isfinite(w) || p->at_bound[j]) continue;
      const double c = p->covariance[i * DEAP_MAX_FIT_PARAMS + j];
      out->covariance[idx[i] * MP + idx[j]] = isfinite(c) ? c : 0;
    }
  }
  if (!p->has_covariance) /* a set with standard errors only (a literature set): independent */
    for (size_t a = 0; a < out->n; a++) {
      const double se = a < DEAP_YEOH_N ? p->stderr_C[a]
                        : (a - DEAP_YEOH_N) % 2 ? p->stderr_tau[(a - DEAP_YEOH_N) / 2]
                                                : p->stderr_g[(a - DEAP_YEOH_N) / 2];
      if (isfinite(se) && se > 0) out->covariance[a * MP + a] = se * se;
    }
  if (held[0])
    snprintf(out->note, sizeof out->note, "held at their values (no usable variance): %s", held);
  if (!p->has_covariance)
    append(out->note, sizeof out->note, "no covariance in the set: its standard errors taken as independent");
  return 0;
}

/* The parameter file's "covariance_bootstrap" block into d (whose material and n are set): the
 * names must be d's parameters in order and the matrix n x n of finite numbers. */
static int read_bootstrap(json_t *blk, const char *path, deap_param_dist *d, deap_error *err) {
  const char *key = "covariance_bootstrap";
  json_t *names = json_object_get(blk, "names"), *m = json_object_get(blk, "covariance");
  const char *method = json_string_value(json_object_get(blk, "method"));
  if (!method || strcmp(method, deap_uq_method_name(DEAP_UQ_BLOCK_BOOTSTRAP)))
    return deap__fail(err, DEAP_EPARSE, path, 0, 0, key, "\"%s.method\" must be \"%s\"", key,
                      deap_uq_method_name(DEAP_UQ_BLOCK_BOOTSTRAP));
  if (!json_is_array(names) || json_array_size(names) != d->n || !json_is_array(m) ||
      json_array_size(m) != d->n)
    return deap__fail(err, DEAP_EPARSE, path, 0, 0, key, "\"%s\" must name the set's %zu "
                      "parameters and hold a %zu x %zu \"covariance\"", key, d->n, d->n, d->n);
  double cov[MP * MP];
  for (size_t i = 0; i < d->n; i++) {
    char name[16];
    const char *got = json_string_value(json_array_get(names, i));
    json_t *row = json_array_get(m, i);
    if (!got || strcmp(got, deap_uq_param_name(i, name, sizeof name)))
      return deap__fail(err, DEAP_EPARSE, path, 0, 0, key, "\"%s.names[%zu]\" must be \"%s\"",
                        key, i, name);
    for (size_t k = 0; k < d->n; k++) {
      json_t *v = json_array_get(row, k);
      if (!json_is_number(v) || !isfinite(json_number_value(v)))
        return deap__fail(err, DEAP_EPARSE, path, 0, 0, key,
                          "\"%s.covariance[%zu][%zu]\" must be a finite number", key, i, k);
      cov[i * MP + k] = json_number_value(v);
    }
  }
  char names_buf[MP][16];
  const char *np[MP];
  for (size_t i = 0; i < d->n; i++) np[i] = deap_uq_param_name(i, names_buf[i], sizeof names_buf[i]);
  int rc = deap__covariance_check(path, "covariance_bootstrap.covariance", d->n, np, cov, MP,
                                  d->material.n_prony, err);
  if (rc) return rc;
  for (size_t i = 0; i < d->n; i++)
    for (size_t k = 0; k < d->n; k++) d->covariance[i * MP + k] = cov[i * MP + k];
  d->method = DEAP_UQ_BLOCK_BOOTSTRAP;
  json_t *w = json_object_get(blk, "tau_window_s");
  d->tau_window_s[0] = d->tau_window_s[1] = NAN;
  if (json_is_number(json_array_get(w, 0)) && json_is_number(json_array_get(w, 1))) {
    d->tau_window_s[0] = json_number_value(json_array_get(w, 0));
    d->tau_window_s[1] = json_number_value(json_array_get(w, 1));
  }
  d->n_replicates = (int)json_integer_value(json_object_get(blk, "replicates"));
  d->blocks_per_file = (int)json_integer_value(json_object_get(blk, "blocks_per_file"));
  const char *note = json_string_value(json_object_get(blk, "note"));
  snprintf(d->note, sizeof d->note, "%s (stored in the parameter file)", note ? note : "");
  return 0;
}

int deap_uq_dist_read(const char *path, deap_param_dist *out, deap_error *err) {
  deap_params *p = malloc(sizeof *p);
  if (!p) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  int rc = deap_params_read(path, p, err);
  if (!rc) rc = deap_uq_noise_only(p, out, err);
  free(p);
  /* the tested range: "inputs": [{"mode", "peak_stretch"}, ...] (the reader keeps no inputs) */
  json_t *root = rc ? NULL : json_load_file(path, 0, NULL);
  json_t *in = json_object_get(root, "inputs");
  for (size_t i = 0; json_is_array(in) && i < json_array_size(in); i++) {
    json_t *e = json_array_get(in, i);
    deap_mode m;
    const char *ms = json_string_value(json_object_get(e, "mode"));
    json_t *ps = json_object_get(e, "peak_stretch");
    if (ms && json_is_number(ps) && !deap_mode_parse(ms, &m)) note_stretch(out, m, json_number_value(ps));
  }
  json_t *blk = json_object_get(root, "covariance_bootstrap");
  if (blk && !json_is_null(blk))
    rc = json_is_object(blk) ? read_bootstrap(blk, path, out, err)
                             : deap__fail(err, DEAP_EPARSE, path, 0, 0, "covariance_bootstrap",
                                          "\"covariance_bootstrap\" must be an object");
  json_decref(root);
  return rc;
}

/* ---------- block bootstrap ---------- */

typedef struct pieces {
  size_t np, n_blocks;
  int *file;   /* block -> file */
  double *A;   /* n_blocks x np x np */
  double *g;   /* n_blocks x np */
} pieces;

/* Rows, model stress and Jacobian columns of one record into the pieces of its blocks. */
static int record_pieces(const deap_params *p, const deap_record *rec, size_t f, int sigma_col,
                         int blocks, pieces *pc, size_t block0, deap_error *err) {
  const deap_material *mat = &p->material;
  const int K = mat->n_prony, nm = (int)deap_material_n_params(mat);
  const int step = rec->stretch == NULL;
  const size_t end = !step && K == 0 ? rec->peak_index + 1 : rec->n;
  const int ncol = step ? 1 + 2 * K : nm;
  double *P = malloc(end * sizeof *P), *J = malloc(end * (size_t)ncol * sizeof *J);
  int rc = !P || !J ? DEAP_FAIL(err, DEAP_ENOMEM, "out of memory") : 0;
  if (!rc && step)
    rc = deap_qlv_step_stress(mat, p->inputs[f].stress_instantaneous_Pa, rec->time, end, P, J);
  else if (!rc && K > 0)
    rc = deap_qlv_stress(mat, rec->mode, rec->time, rec->stretch, end, P, J);
  else if (!rc) {
    const double C[DEAP_YEOH_N] = {mat->C10, mat->C20, mat->C30};
    for (size_t i = 0; i < end; i++) P[i] = deap_yeoh_stress(rec->mode, C, rec->stretch[i], J + i * 3, NULL);
  }
  if (rc && rc != DEAP_ENOMEM) rc = deap__fail(err, DEAP_EINVAL, rec->path, 0, 0, NULL,
                                              "the model cannot be evaluated on this record");
  const double w = isfinite(p->inputs[f].weight) && p->inputs[f].weight > 0 ? p->inputs[f].weight : 1;
  /* the fit may have used a subsample: every row counts rows_used / end, so the file keeps its
   * total weight in the objective */
  const double mult = p->inputs[f].rows_used > 0 ? (double)p->inputs[f].rows_used / (double)end : 1;
  const size_t np = pc->np;
  for (size_t i = 0; !rc && i < end; i++) {
    const size_t b = block0 + i * (size_t)blocks / end;
    double jr[DEAP_MAX_FIT_PARAMS] = {0};
    if (step) {
      jr[sigma_col] = J[i * ncol];
      for (int q = 1; q < ncol; q++) jr[DEAP_YEOH_N + q - 1] = J[i * ncol + q];
    } else {
      for (int q = 0; q < ncol; q++) jr[q] = J[i * ncol + q];
    }
    const double r = rec->stress[i] - P[i], ww = mult * w * w;
    double *A = pc->A + b * np * np, *g = pc->g + b * np;
    for (size_t a = 0; a < np; a++) {
      if (jr[a] == 0) continue;
      g[a] += ww * jr[a] * r;
      for (size_t c = a; c < np; c++) A[a * np + c] += ww * jr[a] * jr[c];
    }
  }
  for (size_t b = block0; b < block0 + (size_t)blocks; b++) pc->file[b] = (int)f;
  free(P);
  free(J);
  return rc;
}

/* Solve (sum m_b A_b) x = sum m_b g_b with Jacobi scaling; m NULL = all ones. */
static int weighted_step(const pieces *pc, const double *m, gsl_matrix *A, gsl_vector *g,
                         double *x) {
  const size_t np = pc->np;
  gsl_matrix_set_zero(A);
  gsl_vector_set_zero(g);
  for (size_t b = 0; b < pc->n_blocks; b++) {
    const double wb = m ? m[b] : 1;
    for (size_t a = 0; a < np; a++) {
      *gsl_vector_ptr(g, a) += wb * pc->g[b * np + a];
      for (size_t c = a; c < np; c++) *gsl_matrix_ptr(A, a, c) += wb * pc->A[(b * np + a) * np + c];
    }
  }
  double d[DEAP_MAX_FIT_PARAMS];
  for (size_t a = 0; a < np; a++) {
    const double v = gsl_matrix_get(A, a, a);
    if (!(v > 0)) return DEAP_ESOLVER;
    d[a] = 1 / sqrt(v);
  }
  for (size_t a = 0; a < np; a++) {
    gsl_vector_set(g, a, gsl_vector_get(g, a) * d[a]);
    for (size_t c = a; c < np; c++) {
      const double v = gsl_matrix_get(A, a, c) * d[a] * d[c];
      gsl_matrix_set(A, a, c, v);
      gsl_matrix_set(A, c, a, v);
    }
  }
  if (gsl_linalg_cholesky_decomp1(A) || gsl_linalg_cholesky_svx(A, g)) return DEAP_ESOLVER;
  for (size_t a = 0; a < np; a++) x[a] = gsl_vector_get(g, a) * d[a];
  return 0;
}

static int replicates(const pieces *pc, const deap_bootstrap_options *o, size_t nm,
                      double *cov, int *n_ok, deap_error *err) {
  const size_t np = pc->np, nb = pc->n_blocks;
  gsl_matrix *A = gsl_matrix_alloc(np, np);
  gsl_vector *g = gsl_vector_alloc(np);
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  double *m = malloc(nb * sizeof *m);
  double x0[DEAP_MAX_FIT_PARAMS], x[DEAP_MAX_FIT_PARAMS], fw[DEAP_MAX_INPUTS];
  int rc = !A || !g || !rng || !m ? DEAP_FAIL(err, DEAP_ENOMEM, "out of memory") : 0;
  if (!rc && weighted_step(pc, NULL, A, g, x0))
    rc = DEAP_FAIL(err, DEAP_ESOLVER, "the normal equations of the fit are singular at the "
                                      "fitted parameters");
  *n_ok = 0;
  if (!rc) gsl_rng_set(rng, o->seed ? o->seed : 1);
  for (int r = 0; !rc && r < o->n_replicates; r++) {
    for (size_t f = 0; f < DEAP_MAX_INPUTS; f++) fw[f] = gsl_ran_exponential(rng, 1.0);
    for (size_t b = 0; b < nb; b++) m[b] = fw[pc->file[b]] * gsl_ran_exponential(rng, 1.0);
    if (weighted_step(pc, m, A, g, x)) continue;
    (*n_ok)++;
    for (size_t a = 0; a < nm; a++)
      for (size_t c = 0; c < nm; c++) cov[a * MP + c] += (x[a] - x0[a]) * (x[c] - x0[c]);
  }
  if (!rc && *n_ok < o->n_replicates * 9 / 10)
    rc = DEAP_FAIL(err, DEAP_ESOLVER, "%d of %d bootstrap replicates had singular normal equations",
                   o->n_replicates - *n_ok, o->n_replicates);
  for (size_t a = 0; !rc && a < nm * MP; a++) cov[a] /= *n_ok;
  free(m);
  gsl_rng_free(rng);
  gsl_vector_free(g);
  gsl_matrix_free(A);
  return rc;
}

int deap_uq_block_bootstrap(const deap_params *p, const deap_record *const *records,
                            size_t n_records, const deap_bootstrap_options *opt,
                            deap_param_dist *out, deap_error *err) {
  const deap_bootstrap_options o = opt ? *opt : deap_bootstrap_default_options();
  deap__gsl_quiet();
  if (!isfinite(p->material.C10))
    return DEAP_FAIL(err, DEAP_EINVAL, "the parameter set has no Yeoh constants");
  if (n_records != p->n_inputs || n_records == 0 || n_records > DEAP_MAX_INPUTS)
    return DEAP_FAIL(err, DEAP_EINVAL, "the bootstrap needs the %zu records of the fit, got %zu",
                     p->n_inputs, n_records);
  if (o.n_replicates < 10 || o.blocks_per_file < 1)
    return DEAP_FAIL(err, DEAP_EINVAL, "bootstrap: at least 10 replicates and 1 block per file");
  dist_init(&p->material, out);
  mark_flags(p, out);
  out->method = DEAP_UQ_BLOCK_BOOTSTRAP;
  out->blocks_per_file = o.blocks_per_file;
  const size_t nm = out->n;
  pieces pc = {.np = nm, .n_blocks = n_records * (size_t)o.blocks_per_file};
  int sigma_col[DEAP_MAX_INPUTS];
  double lo = INFINITY, hi = 0;
  for (size_t f = 0; f < n_records; f++) {
    const deap_record *rec = records[f];
    sigma_col[f] = rec->stretch ? -1 : (int)pc.np++;
    note_stretch(out, rec->mode, rec->stretch ? rec->peak_stretch : NAN);
    if (rec->kind != p->inputs[f].kind || (rec->sha256[0] && p->inputs[f].sha256[0] &&
                                           strcmp(rec->sha256, p->inputs[f].sha256)))
      return deap__fail(err, DEAP_EINVAL, rec->path, 0, 0, NULL,
                       "this record is not input %zu of the parameter set", f + 1);
    if ((p->material.n_prony > 0 || !rec->stretch) && !rec->time)
      return deap__fail(err, DEAP_EINVAL, rec->path, 0, 0, NULL, "the model needs a time column");
    double a, z;
    deap__prony_window(rec, &a, &z);
    if (a < lo) lo = a;
    if (z > hi) hi = z;
  }
  if (p->material.n_prony > 0 && lo > 0 && hi > lo) {
    out->tau_window_s[0] = lo;
    out->tau_window_s[1] = hi;
  }
  if (pc.np > DEAP_MAX_FIT_PARAMS)
    return DEAP_FAIL(err, DEAP_EINVAL, "too many parameters for the bootstrap (%zu)", pc.np);
  pc.file = calloc(pc.n_blocks, sizeof *pc.file);
  pc.A = calloc(pc.n_blocks * pc.np * pc.np, sizeof *pc.A);
  pc.g = calloc(pc.n_blocks * pc.np, sizeof *pc.g);
  int rc = !pc.file || !pc.A || !pc.g ? DEAP_FAIL(err, DEAP_ENOMEM, "out of memory") : 0;
  for (size_t f = 0; !rc && f < n_records; f++)
    rc = record_pieces(p, records[f], f, sigma_col[f], o.blocks_per_file, &pc,
                       f * (size_t)o.blocks_per_file, err);
  if (!rc) rc = replicates(&pc, &o, nm, out->covariance, &out->n_replicates, err);
  if (!rc)
    snprintf(out->note, sizeof out->note,
             "linearised two-level bootstrap: Exp(1) weights on %zu files x %d blocks of each "
             "history, %d replicates, seed %lu", n_records, o.blocks_per_file, out->n_replicates,
             o.seed);
  free(pc.file);
  free(pc.A);
  free(pc.g);
  return rc;
}
