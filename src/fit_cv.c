/* Cross-validation by file: each record left out in turn, the others refitted from the full
 * fit's values, the left-out one predicted; and the term count chosen by that error
 * (--criterion cv). Folds are independent (own problem, read-only records), so they run on
 * threads and the result does not depend on the thread count. */
#define _POSIX_C_SOURCE 200809L /* sysconf */
#include "fit_cv.h"
#include "fit_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>
#include <time.h>
#include <unistd.h>

int deap_predict_record(const deap_material *mat, const deap_record *rec, double *pred,
                        double *rms_Pa, double *rms_pct) {
  if (!mat || !rec || rec->n == 0) return DEAP_EINVAL;
  if (!rec->stretch || (mat->n_prony > 0 && !rec->time)) return DEAP_EDATA;
  double *P = pred ? pred : malloc(rec->n * sizeof *P);
  if (!P) return DEAP_ENOMEM;
  int rc = DEAP_OK;
  if (rec->time) {
    rc = deap_qlv_stress(mat, rec->mode, rec->time, rec->stretch, rec->n, P, NULL);
  } else { /* a purely hyperelastic material over stretch only: a film still cannot compress */
    const double C[3] = {mat->C10, mat->C20, mat->C30};
    for (size_t i = 0; i < rec->n; i++) {
      P[i] = deap_yeoh_stress(rec->mode, C, rec->stretch[i], NULL, NULL);
      if (mat->slack != DEAP_SLACK_NONE && P[i] < 0) P[i] = 0.0;
    }
  }
  if (!rc) {
    double ss = 0, peak = 0;
    for (size_t i = 0; i < rec->n; i++) {
      const double e = P[i] - rec->stress[i];
      ss += e * e;
      peak = fmax(peak, fabs(rec->stress[i]));
    }
    const double rms = sqrt(ss / (double)rec->n);
    if (rms_Pa) *rms_Pa = rms;
    if (rms_pct) *rms_pct = peak > 0 ? 100 * rms / peak : NAN;
  }
  if (!pred) free(P);
  return rc;
}

/* One fold: every record but `left`, refitted from the fitted values, then `left` predicted. */
typedef struct fold {
  const deap_record *const *records;
  size_t n_records, left;
  const deap_fit_options *opt;
  const deap_params *fitted;
  int rc;
  deap_error err;
  deap_file_prediction result;
} fold;

/* The fitted step stress of original record b (parameter "sigma0_<b+1>"), or 0. */
static double fitted_sigma0(const deap_params *p, size_t b) {
  char name[DEAP_NAME_LEN];
  snprintf(name, sizeof name, "sigma0_%zu", b + 1);
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (!strcmp(p->names[i], name)) return p->value[i];
  return 0.0;
}

static int run_fold(void *arg) {
  fold *f = arg;
  const deap_record *sub[DEAP_MAX_INPUTS];
  size_t orig[DEAP_MAX_INPUTS], m = 0;
  int has_stretch = 0;
  for (size_t b = 0; b < f->n_records; b++)
    if (b != f->left) {
      orig[m] = b;
      sub[m++] = f->records[b];
      has_stretch |= f->records[b]->stretch != NULL;
    }
  const deap_record *rec = f->records[f->left];
  deap__strlcpy(f->result.path, rec->path, sizeof f->result.path);
  f->result.rms_Pa = f->result.rms_pct = NAN;
  f->result.converged = 1; /* nothing to refit unless a fold runs */
  deap_error_clear(&f->err);
  f->rc = DEAP_OK;
  if (!rec->stretch || !has_stretch) return 0; /* not predictable: NAN */
  problem pb;
  f->rc = deap__problem_build(sub, m, f->opt, f->fitted->material.n_prony, 1, &pb, &f->err);
  if (!f->rc) {
    deap__problem_scale(&pb);
    double sigma0[DEAP_MAX_INPUTS] = {0}, u[MAX_P];
    for (size_t b = 0; b < m; b++) sigma0[b] = fitted_sigma0(f->fitted, orig[b]);
    deap__phys_to_u(&pb, &f->fitted->material, sigma0, u, 1); /* the warm start */
    deap_lsq_summary sum;
    f->rc = deap__solve_from(&pb, f->opt, u, &sum, &f->err);
    f->result.converged = !f->rc && sum.converged;
    f->result.iterations = f->rc ? 0 : sum.iterations;
    f->result.passes = pb.passes;
    f->result.cost = f->rc ? NAN : sum.final_cost;
    deap__strlcpy(f->result.termination, f->rc ? "" : sum.termination, sizeof f->result.termination);
    if (!f->rc) {
      deap_material mat;
      deap__u_to_phys(&pb, u, &mat, sigma0);
      f->rc = deap_predict_record(&mat, rec, NULL, &f->result.rms_Pa, &f->result.rms_pct);
    }
  }
  deap__problem_free(&pb);
  return 0;
}

static int cpu_count(void) {
  const long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n < 1 ? 1 : n > 64 ? 64 : (int)n;
}

static double wall_seconds(void) {
  struct timespec ts;
  timespec_get(&ts, TIME_UTC);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int deap__fit_prediction_error(const deap_record *const *records, size_t n_records,
                              const deap_fit_options *opt_in, const deap_params *fitted,
                              deap_prediction_error *out, deap_error *err) {
  if (!records || !fitted || !out) return DEAP_FAIL(err, DEAP_EINVAL, "NULL argument");
  if (n_records < 2 || n_records > DEAP_MAX_INPUTS)
    return DEAP_FAIL(err, DEAP_EINVAL, "leave-one-file-out needs 2 to %d files (got %zu)",
                     DEAP_MAX_INPUTS, n_records);
  deap__gsl_quiet();
  deap_fit_options opt = opt_in ? *opt_in : deap_fit_default_options();
  const int K = fitted->material.n_prony;
  if (!opt.backend) opt.backend = K == 0 ? "lm" : "gsl";
  /* every row by default, each fold warm-started from the full fit (deap__row_cap) */
  opt.max_rows_per_file = deap__row_cap(&opt, 0);
  opt.slack = fitted->material.slack;
  opt.formulation = fitted->material.formulation;
  opt.log = NULL;
  opt.progress = NULL;
  /* A prediction error is wanted to a few digits, not the optimum to 14: the fold stops once
   * the cost changes by less than 1e-9 of itself (the parameters are then within ~3e-5 of their
   * optimum relative to their errors, the prediction far closer than the 1 % the tests ask). */
  opt.lsq.ftol = fmax(opt.lsq.ftol, 1e-9);
  opt.lsq.xtol = fmax(opt.lsq.xtol, 1e-9);
  const double t0 = wall_seconds();
  fold folds[DEAP_MAX_INPUTS];
  for (size_t i = 0; i < n_records; i++)
    folds[i] = (fold){.records = records, .n_records = n_records, .left = i, .opt = &opt,
                      .fitted = fitted};
  /* batches of `threads` folds, the calling thread running the first of each */
  const size_t threads = (size_t)(opt.threads > 0 ? opt.threads : cpu_count());
  for (size_t s = 0; s < n_records; s += threads) {
    const size_t e = s + threads < n_records ? s + threads : n_records;
    thrd_t tid[DEAP_MAX_INPUTS];
    int started[DEAP_MAX_INPUTS] = {0};
    for (size_t i = s + 1; i < e; i++) started[i] = thrd_create(&tid[i], run_fold, &folds[i]) == thrd_success;
    run_fold(&folds[s]);
    for (size_t i = s + 1; i < e; i++) {
      if (started[i]) thrd_join(tid[i], NULL);
      else run_fold(&folds[i]);
    }
  }
  memset(out, 0, sizeof *out);
  deap__strlcpy(out->method, "leave-one-file-out", sizeof out->method);
  out->n_files = n_records;
  out->worst_pct = NAN;
  for (size_t i = 0; i < n_records; i++) {
    if (folds[i].rc) {
      return deap__fail(err, folds[i].rc, records[i]->path, 0, 0, NULL,
                       "refit without this file failed: %s", folds[i].err.message[0] ? folds[i].err.message : deap_strerror(folds[i].rc));
    }
    out->per_file[i] = folds[i].result;
    const double v = folds[i].result.rms_pct;
    if (isfinite(v) && !(v <= out->worst_pct)) out->worst_pct = v;
  }
  out->seconds = wall_seconds() - t0;
  return DEAP_OK;
}

/* --criterion cv: the term count whose fit has the lowest worst leave-one-file-out error, with
 * the same stopping rule as the information criteria (two term counts in a row that do not
 * improve end the search), each count's AICc beside it, and whether AICc would choose the same. */
int deap__fit_by_cv(const deap_record *const *records, size_t n_records,
                    const deap_fit_options *opt, int kmin, int kmax, deap_params *out,
                    deap_error *err) {
  if (n_records < 2)
    return DEAP_FAIL(err, DEAP_EINVAL, "--criterion cv needs two files or more (each is predicted "
                                       "from a fit of the others)");
  deap_params *p = malloc(sizeof *p);
  if (!p) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  char sel[sizeof out->prony_selection] = "";
  size_t len = 0;
  double best_cv = INFINITY, best_aicc = INFINITY;
  int best_K = -1, aicc_K = -1, worse = 0, rc = DEAP_OK;
  /* the candidates on the search's rows (deap__row_cap), the chosen count's fit on every row */
  const size_t search_cap = deap__row_cap(opt, 1);
  size_t search_used = 0;
  for (int K = kmin; K <= kmax && worse < 2; K++) {
    deap_fit_options o = *opt;
    o.prony_terms = K;
    o.max_rows_per_file = search_cap;
    o.criterion = DEAP_CRIT_AICC;
    o.prediction_error = 1;
    deap_error e;
    const int r = deap_fit(records, n_records, &o, p, &e);
    if (r && r != DEAP_ENOCONV) {
      if (best_K < 0) {
        if (err) *err = e;
        rc = r;
        break;
      }
      len += (size_t)snprintf(sel + len, sizeof sel - len, ", K=%d failed", K);
      break;
    }
    const double cv = p->prediction_error.worst_pct;
    search_used = p->rows.final_used;
    const double aicc = deap__criterion_score(DEAP_CRIT_AICC, p->cost, p->n_observations, p->n_fit_params);
    if (len + 80 < sizeof sel)
      len += (size_t)snprintf(sel + len, sizeof sel - len, "%sK=%d CV worst %.3g%% (AICc=%.6g)",
                              len ? ", " : "", K, cv, aicc);
    if (aicc < best_aicc) best_aicc = aicc, aicc_K = K;
    if (r == DEAP_OK && cv < best_cv) {
      best_cv = cv;
      best_K = K;
      worse = 0;
    } else {
      worse++;
    }
  }
  if (!rc && best_K < 0) rc = DEAP_FAIL(err, DEAP_ESOLVER, "no term count could be fitted");
  if (!rc) {
    deap_fit_options o = *opt;
    o.prony_terms = best_K;
    o.criterion = DEAP_CRIT_AICC;
    o.prediction_error = 1;
    rc = deap_fit(records, n_records, &o, out, err);
    if (search_used) {
      out->rows.search_used = search_used;
      out->rows.search_cap = search_cap;
    }
    if (len + 160 < sizeof sel)
      snprintf(sel + len, sizeof sel - len, "; chose K=%d (lowest worst CV error)%s", best_K,
               aicc_K == best_K ? "; AICc agrees" : "");
    if (aicc_K != best_K && len + 160 < sizeof sel)
      snprintf(sel + strlen(sel), sizeof sel - strlen(sel),
               "; AICc would choose K=%d: the criteria disagree", aicc_K);
    memcpy(out->prony_selection, sel, sizeof sel);
  }
  free(p);
  return rc;
}
