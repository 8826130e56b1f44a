/* Identification of Yeoh and Prony parameters: one least-squares problem over every record,
 * solved by a backend from lsq.h, followed by covariance, identifiability and stability checks.
 * The modules are listed in fit_internal.h; this file holds the options and the public entry. */
#include "fit_cv.h"
#include "fit_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* The backends' gradient tests are absolute (GSL divides by max(cost, 1)), which stops an
 * ill-conditioned fit such as a sum of exponentials several digits short; the fit relies on the
 * step and cost-decrease tests instead. */
static deap_lsq_options deap_lsq_default_options_for_fit(void) {
  deap_lsq_options o = deap_lsq_default_options();
  o.gtol = 0.0;
  /* GSL's step from the normal equations: ~30% faster than its QR on the Prony fits (the QR
   * of the n x p Jacobian dominates), the same optima on every test and on the real joint fit
   * (BENCHMARKS.md); --linear-solver qr restores QR */
  o.linear_solver = DEAP_LSQ_CHOLESKY;
  return o;
}

deap_fit_options deap_fit_default_options(void) {
  return (deap_fit_options){
      .backend = NULL, /* auto: "lm" for a purely hyperelastic fit, "gsl" with Prony terms */
      .lsq = deap_lsq_default_options_for_fit(),
      .branch = DEAP_BRANCH_AUTO,
      .weighting = DEAP_WEIGHT_AUTO,
      .prony_terms = DEAP_PRONY_AUTO,
      .prony_terms_max = 6,
      .criterion = DEAP_CRIT_AICC,
      .max_rows_per_file = DEAP_MAX_ROWS_AUTO,
      .check_range_max = 0,
      .n_starts = 1,
      .slack = DEAP_SLACK_FILM,
      .formulation = DEAP_FORM_QLV_NOMINAL,
      .prediction_error = 1,
      .threads = 0,
      .log = NULL,
      .progress = NULL,
      .progress_data = NULL,
  };
}

size_t deap__row_cap(const deap_fit_options *opt, int search) {
  if (opt->max_rows_per_file != DEAP_MAX_ROWS_AUTO) return opt->max_rows_per_file;
  return search ? DEAP_MAX_ROWS_PRONY : 0;
}

/* The range of Prony term counts to try, and the default backend for it. */
static int term_range(const deap_record *const *records, size_t n_records, deap_fit_options *opt,
                      int *kmin, int *kmax, int *has_stretch, deap_error *err) {
  int has_relax = 0;
  *has_stretch = 0;
  for (size_t i = 0; i < n_records; i++) {
    if (records[i]->kind == DEAP_TEST_RELAXATION) has_relax = 1;
    if (records[i]->stretch) *has_stretch = 1;
  }
  if (opt->prony_terms == DEAP_PRONY_AUTO) {
    *kmin = has_relax ? 1 : 0;
    *kmax = has_relax ? opt->prony_terms_max : 0;
  } else {
    *kmin = *kmax = opt->prony_terms;
  }
  /* Default backend: the normal-equations LM is the fastest on the linear, tall hyperelastic
   * problem; GSL's trust region takes far fewer iterations once tau terms sit on bounds
   * (BENCHMARKS.md). */
  if (!opt->backend) opt->backend = *kmax == 0 ? "lm" : "gsl";
  if (*kmin < 0 || *kmax > DEAP_MAX_PRONY || *kmax < *kmin)
    return DEAP_FAIL(err, DEAP_EINVAL, "Prony terms must be 0 to %d", DEAP_MAX_PRONY);
  return DEAP_OK;
}

/* The same data given twice (identical sha256) would count as twice the evidence. */
static int check_distinct(const deap_record *const *records, size_t n_records, deap_error *err) {
  for (size_t i = 0; i < n_records; i++)
    for (size_t j = i + 1; j < n_records && records[i]->sha256[0]; j++)
      if (!strcmp(records[i]->sha256, records[j]->sha256))
        return deap__fail(err, DEAP_EINVAL, records[j]->path, 0, 0, NULL,
                         "records %zu and %zu hold the same data (sha256 %.16s...; %s): the same "
                         "file given twice would count as twice the evidence", i + 1, j + 1,
                         records[i]->sha256, records[i]->path);
  return DEAP_OK;
}

/* The purely hyperelastic problem (K = 0) of the records' stretch rows, its neo-Hookean start in
 * Cstart and in solver coordinates u. The caller frees pe, also on failure. */
static int elastic_problem(const deap_record *const *records, deap__folded *folded,
                           size_t n_records, const deap_fit_options *opt, problem *pe,
                           double Cstart[3], double *u, deap_error *err) {
  deap_fit_options eo = *opt;
  eo.prony_terms = 0;
  int rc = folded ? deap__problem_build_folded(records, folded, n_records, &eo, pe, err)
                  : deap__problem_build(records, n_records, &eo, 0, 1, pe, err);
  if (rc) return rc;
  deap__elastic_start_and_scale(pe, Cstart);
  const deap_material m0 = {.C10 = Cstart[0], .C20 = Cstart[1], .C30 = Cstart[2]};
  deap__phys_to_u(pe, &m0, NULL, u, 1);
  return DEAP_OK;
}

/* Rows of a problem's blocks: used, and available before a cap. */
static void problem_rows(const problem *pb, size_t *used, size_t *avail) {
  *used = *avail = 0;
  for (size_t b = 0; b < pb->n_blocks; b++) *used += pb->blocks[b].n_res, *avail += pb->blocks[b].n_avail;
}

/* The rows of the fit that is the answer into out->rows. */
static void final_rows(const problem *pb, const deap_fit_options *opt, deap_params *out) {
  problem_rows(pb, &out->rows.final_used, &out->rows.available);
  out->rows.final_cap = opt->max_rows_per_file;
}

/* A purely hyperelastic fit: the elastic problem solved is the fit (of the records, or of the
 * files folded as they were read). */
static int fit_hyperelastic(const deap_record *const *records, deap__folded *folded,
                            size_t n_records, const deap_fit_options *opt, deap_params *out,
                            deap_error *err) {
  problem pe;
  double Cstart[3] = {0, 0, 0}, u[MAX_P];
  candidate c = {.K = 0};
  int rc = elastic_problem(records, folded, n_records, opt, &pe, Cstart, u, err);
  if (!rc) rc = deap__solve_from(&pe, opt, u, &c.summary, err);
  if (!rc) {
    memcpy(c.u, u, sizeof u);
    rc = deap__fit_finish(&pe, opt, &c, out, err);
  }
  if (!rc || rc == DEAP_ENOCONV) final_rows(&pe, opt, out);
  deap__problem_free(&pe);
  return rc;
}

/* The Yeoh start of a viscoelastic fit: the purely hyperelastic fit of the records with a
 * stretch column (their loading branches unless opt->branch says otherwise, under the same row
 * cap); the neo-Hookean start if that solve fails. */
static int elastic_start(const deap_record *const *records, size_t n_records,
                         const deap_fit_options *opt, double Cstart[3], deap_error *err) {
  const deap_record *with_stretch[DEAP_MAX_INPUTS];
  size_t n = 0;
  for (size_t i = 0; i < n_records && n_records <= DEAP_MAX_INPUTS; i++)
    if (records[i]->stretch) with_stretch[n++] = records[i];
  if (n_records <= DEAP_MAX_INPUTS) records = with_stretch, n_records = n;
  problem pe;
  double u[MAX_P];
  int rc = elastic_problem(records, NULL, n_records, opt, &pe, Cstart, u, err);
  deap_lsq_summary s;
  deap_error e2;
  if (!rc && deap__solve_from(&pe, opt, u, &s, &e2) == 0)
    for (int j = 0; j < 3; j++) Cstart[j] = pe.c_scale[j] * u[j];
  deap__problem_free(&pe);
  return rc;
}

/* The chosen candidate of the search (solved on so's rows) as the answer on opt's rows: when
 * those are more rows, it is refitted there from the search's optimum (mapped through the
 * physical parameters, since the solver's scales depend on the rows) and that refit is the
 * answer. The search's rows go to out->rows. */
static int refit_on_final_rows(const deap_record *const *records, size_t n_records,
                               const deap_fit_options *so, const deap_fit_options *opt,
                               candidate *best, problem *pb, deap_params *out, deap_error *err) {
  problem ps;
  int rc = deap__problem_build(records, n_records, so, best->K, 1, &ps, err);
  size_t s_used = 0, s_avail = 0, f_used = 0;
  if (!rc) problem_rows(&ps, &s_used, &s_avail);
  if (!rc) problem_rows(pb, &f_used, &s_avail);
  if (!rc && f_used > s_used) {
    deap__problem_scale(&ps);
    deap_material m;
    double sigma0[DEAP_MAX_INPUTS] = {0};
    deap__u_to_phys(&ps, best->u, &m, sigma0);
    out->rows.search_C10 = m.C10;
    out->rows.search_cost = best->cost;
    deap__phys_to_u(pb, &m, sigma0, best->u, 1);
    rc = deap__solve_from(pb, opt, best->u, &best->summary, err);
    if (!rc) best->cost = best->summary.final_cost;
  }
  deap__problem_free(&ps);
  out->rows.search_used = s_used;
  out->rows.search_cap = so->max_rows_per_file;
  return rc;
}

/* The chosen term count's problem on the final rows (opt), its fit (refit_on_final_rows) and
 * statistics; the selection text gets the choice appended. */
static int finish_best(const deap_record *const *records, size_t n_records,
                       const deap_fit_options *so, const deap_fit_options *opt, int kmin,
                       int kmax, candidate *best, deap_params *out, deap_error *err) {
  char sel[sizeof out->prony_selection];
  memcpy(sel, out->prony_selection, sizeof sel);
  problem pb;
  if (opt->progress && opt->progress("fitting every row", 0.0, opt->progress_data))
    return DEAP_FAIL(err, DEAP_ECANCELED, "the fit was cancelled by its progress callback");
  int rc = deap__problem_build(records, n_records, opt, best->K, 1, &pb, err);
  if (!rc) {
    deap__problem_scale(&pb);
    if (kmin != kmax) rc = refit_on_final_rows(records, n_records, so, opt, best, &pb, out, err);
    if (!rc) rc = deap__fit_finish(&pb, opt, best, out, err);
    if (!rc || rc == DEAP_ENOCONV) final_rows(&pb, opt, out);
  }
  deap__problem_free(&pb);
  if (opt->progress) opt->progress("fitting every row", 1.0, opt->progress_data);
  if (kmin != kmax) {
    size_t l2 = strlen(sel);
    snprintf(sel + l2, sizeof sel - l2, "; chose K=%d (lowest %s of the eligible counts)", best->K,
             opt->criterion == DEAP_CRIT_BIC ? "BIC" : "AICc");
    memcpy(out->prony_selection, sel, sizeof sel);
  }
  return rc;
}

/* The leave-one-file-out prediction error of a converged fit (fit_cv.c), on by default with two
 * files or more; a fold that cannot be refitted leaves a warning, not a failed fit. */
static void add_prediction_error(const deap_record *const *records, size_t n_records,
                                 const deap_fit_options *opt, deap_params *out) {
  if (!opt->prediction_error || n_records < 2) return;
  deap_error e;
  deap_error_clear(&e);
  if (deap__fit_prediction_error(records, n_records, opt, out, &out->prediction_error, &e)) {
    out->prediction_error.method[0] = '\0';
    deap__append_warning(out, "leave-one-file-out prediction error not computed: %s", e.message);
    return;
  }
  for (size_t i = 0; i < out->prediction_error.n_files; i++)
    if (!out->prediction_error.per_file[i].converged)
      deap__append_warning(out, "the refit without file %zu did not converge (%s): its prediction "
                           "error is that of a stopped fit", i + 1,
                           out->prediction_error.per_file[i].termination);
}

/* deap_fit, and (folded not NULL) deap__fit_folded: records are then shells without arrays. */
static int fit_entry(const deap_record *const *records, deap__folded *folded, size_t n_records,
                     const deap_fit_options *opt_in, deap_params *out, deap_error *err) {
  deap__gsl_quiet();
  deap_fit_options opt = opt_in ? *opt_in : deap_fit_default_options();
  if (opt.backend && !deap_lsq_backend_find(opt.backend))
    return DEAP_FAIL(err, DEAP_EINVAL, "unknown backend '%s' (expected gsl, ceres or lm)", opt.backend);
  if (opt.n_starts > DEAP_MAX_STARTS)
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "n_starts = %d is above its ceiling DEAP_MAX_STARTS = %d (each start is a full "
                     "solve at every term count tried)", opt.n_starts, DEAP_MAX_STARTS);
  deap_params_init(out);
  int rc = check_distinct(records, n_records, err);
  if (rc) return rc;
  int kmin, kmax, has_stretch;
  rc = term_range(records, n_records, &opt, &kmin, &kmax, &has_stretch, err);
  if (folded) has_stretch = 1; /* streamed files are tensile tests: every one has stretch */
  if (rc) return rc;
  /* rows of the term-count search (at most DEAP_MAX_ROWS_PRONY per file by default) and of the
   * final fit (every row by default; a fixed term count has no search) */
  deap_fit_options so = opt, co = opt; /* co: as asked, for the CV criterion's own fits */
  so.max_rows_per_file = deap__row_cap(&opt, kmin != kmax);
  opt.max_rows_per_file = deap__row_cap(&opt, 0);
  if (folded && !(has_stretch && kmax == 0 && opt.max_rows_per_file == 0 &&
                  (n_records < 2 || !opt.prediction_error)))
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "a fit of streamed files must be purely hyperelastic, with every row, and "
                     "without the prediction error of several files (these need the records)");
  if (opt.criterion == DEAP_CRIT_CV && kmin != kmax)
    return deap__fit_by_cv(records, n_records, &co, kmin, kmax, out, err);
  double Cstart[3] = {0, 0, 0};
  if (has_stretch && kmax == 0) {
    rc = fit_hyperelastic(records, folded, n_records, &opt, out, err);
  } else {
    if (has_stretch) {
      rc = elastic_start(records, n_records, &so, Cstart, err);
      if (rc) return rc;
    } else if (kmin == 0) {
      return DEAP_FAIL(err, DEAP_EINVAL,
                       "no file has a stretch column, so only Prony terms can be fitted: "
                       "set option prony_terms to N >= 1 or DEAP_PRONY_AUTO");
    }
    candidate best;
    rc = deap__term_search(records, n_records, &so, kmin, kmax, Cstart, &best, out, err);
    if (rc) return rc;
    rc = finish_best(records, n_records, &so, &opt, kmin, kmax, &best, out, err);
  }
  if (!rc) add_prediction_error(records, n_records, &opt, out);
  return rc;
}

int deap_fit(const deap_record *const *records, size_t n_records, const deap_fit_options *opt,
             deap_params *out, deap_error *err) {
  return fit_entry(records, NULL, n_records, opt, out, err);
}

int deap__fit_folded(const deap_record *const *shells, deap__folded *folded, size_t n_files,
                     const deap_fit_options *opt, deap_params *out, deap_error *err) {
  return fit_entry(shells, folded, n_files, opt, out, err);
}
