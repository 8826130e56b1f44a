/* Statistics of a fit at its optimum: covariance, standard errors, intervals, identifiability
 * flags, per-file R^2 and RMS, Drucker stability and the result's warnings. */
#include "fit_internal.h"

#include <gsl/gsl_cdf.h>
#include <gsl/gsl_eigen.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void deap__append_warning(deap_params *out, const char *fmt, ...) DEAP_PRINTF(2, 3);
void deap__append_warning(deap_params *out, const char *fmt, ...) {
  size_t len = strlen(out->warnings);
  if (len + 4 >= sizeof out->warnings) return;
  if (len) {
    memcpy(out->warnings + len, "; ", 3);
    len += 2;
  }
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(out->warnings + len, sizeof out->warnings - len, fmt, ap);
  va_end(ap);
}

void deap_stability_scan(const double C[DEAP_YEOH_N], double range_min, double range_max,
                         deap_stability out[DEAP_N_MODES]) {
  enum { steps = 400 }; /* samples per mode, then bisection to full precision */
  const double h = (range_max - range_min) / steps;
  double l_grid[steps + 1], tangent[steps + 1];
  for (int i = 0; i <= steps; i++) {
    const double l = i == steps ? range_max : range_min + h * i;
    l_grid[i] = l <= 1.0 ? 1.0 + 1e-9 : l;
  }
  for (int m = 0; m < DEAP_N_MODES; m++) {
    out[m].range_min = range_min;
    out[m].range_max = range_max;
    out[m].first_unstable_stretch = NAN;
    deap_drucker_tangents((deap_mode)m, C, l_grid, steps + 1, tangent);
    double prev = range_min;
    for (int i = 0; i <= steps; i++) {
      const double l = l_grid[i];
      if (tangent[i] <= 0) {
        /* bisect between the last stable sample and this one */
        double a = i ? prev : l, b = l;
        if (i)
          for (int it = 0; it < 60; it++) {
            double c = 0.5 * (a + b);
            if (deap_drucker_tangent((deap_mode)m, C, c) <= 0) b = c; else a = c;
          }
        out[m].first_unstable_stretch = b;
        break;
      }
      prev = l;
    }
  }
}

/* J^T J of the weighted physical Jacobian at the optimum (lower triangle, p x p row-major with
 * row length MAX_P): R^T R for a linear or streamed fit (R^T R = J^T J for the factor R of J),
 * else one pass over Jphys. */
static void normal_matrix(const problem *pb, double *JtJ) {
  const size_t p = pb->n_p;
  memset(JtJ, 0, MAX_P * MAX_P * sizeof *JtJ);
  if (pb->linear || pb->stream) {
    const deap_rowqr *q = pb->linear ? pb->lin : pb->fac;
    const size_t m = pb->linear ? DEAP_YEOH_N : p;
    for (size_t k = 0; k < m; k++)
      for (size_t a = k; a < m; a++)
        for (size_t b = k; b <= a; b++) JtJ[a * MAX_P + b] += q->R[k][a] * q->R[k][b];
    return;
  }
  for (size_t i = 0; i < pb->n_res; i++) {
    const double *Ji = pb->Jphys + i * p;
    for (size_t a = 0; a < p; a++)
      for (size_t b = 0; b <= a; b++) JtJ[a * MAX_P + b] += Ji[a] * Ji[b];
  }
}

/* Covariance, errors, intervals and flags from the weighted sum of squared residuals cost2 and
 * the weighted J^T J at the optimum (normal_matrix). Returns DEAP_ENOMEM when the eigensolver's
 * workspace cannot be allocated and DEAP_ESOLVER when it fails (no covariance then). */
static int fill_statistics(problem *pb, double cost2, const double *JtJ, deap_params *out) {
  const size_t n = pb->n_res, p = pb->n_p;
  out->cost = 0.5 * cost2;
  out->n_observations = n;
  out->dof = (int)(n - p);
  out->residual_variance = cost2 / (double)(n - p);
  /* Column-scaled normal matrix N = D^-1 J^T J D^-1 and its eigenvectors:
   * N = V S^2 V^T, so (J^T J)^-1 = D^-1 V S^-2 V^T D^-1 (S = singular values of J D^-1). The
   * p x p eigenproblem replaces an n x p SVD; it squares the conditioning, which only matters
   * where the report flags the matrix as near-singular anyway. */
  gsl_matrix *N = gsl_matrix_calloc(p, p), *V = gsl_matrix_alloc(p, p);
  gsl_vector *S = gsl_vector_alloc(p);
  gsl_eigen_symmv_workspace *ew = gsl_eigen_symmv_alloc(p);
  double D[MAX_P];
  int rc = DEAP_OK;
  if (!N || !V || !S || !ew) {
    rc = DEAP_ENOMEM;
    goto cleanup;
  }
  for (size_t j = 0; j < p; j++) D[j] = JtJ[j * MAX_P + j] > 0 ? sqrt(JtJ[j * MAX_P + j]) : 1.0;
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b <= a; b++) {
      const double v = JtJ[a * MAX_P + b] / (D[a] * D[b]);
      gsl_matrix_set(N, a, b, v);
      gsl_matrix_set(N, b, a, v);
    }
  if (gsl_eigen_symmv(N, S, V, ew)) {
    rc = DEAP_ESOLVER;
    goto cleanup;
  }
  gsl_eigen_symmv_sort(S, V, GSL_EIGEN_SORT_VAL_DESC);
  for (size_t k = 0; k < p; k++) gsl_vector_set(S, k, sqrt(fmax(gsl_vector_get(S, k), 0.0)));
  const double smax = gsl_vector_get(S, 0), smin = gsl_vector_get(S, p - 1);
  out->condition_number = smin > 0 ? (smax / smin) * (smax / smin) : INFINITY;
  const int singular = !(smin > smax * 1e-7); /* cond(J^T J) > 1e14 */
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b < p; b++) {
      double s = 0;
      for (size_t k = 0; k < p; k++) {
        double sk = gsl_vector_get(S, k);
        if (sk > smax * 1e-8) s += gsl_matrix_get(V, a, k) * gsl_matrix_get(V, b, k) / (sk * sk);
      }
      out->correlation[a * MAX_P + b] = s / (D[a] * D[b]); /* (J^T J)^-1, normalised below */
      out->covariance[a * MAX_P + b] = out->residual_variance * out->correlation[a * MAX_P + b];
    }
  out->has_covariance = 1;
  const double tq = gsl_cdf_tdist_Pinv(0.975, out->dof > 0 ? out->dof : 1);
  for (size_t a = 0; a < p; a++) {
    out->std_error[a] = sqrt(out->covariance[a * MAX_P + a]);
    out->ci95_low[a] = out->value[a] - tq * out->std_error[a];
    out->ci95_high[a] = out->value[a] + tq * out->std_error[a];
  }
  /* The correlation from (J^T J)^-1 itself rather than from the standard errors: the residual
   * variance cancels, and for exact data it is 0, which would leave 0 / 0. */
  double root_inv[MAX_P];
  for (size_t a = 0; a < p; a++) root_inv[a] = sqrt(out->correlation[a * MAX_P + a]);
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b < p; b++) {
      const double d = root_inv[a] * root_inv[b];
      out->correlation[a * MAX_P + b] = d > 0 ? out->correlation[a * MAX_P + b] / d : NAN;
    }
  for (size_t a = 0; a < p; a++) {
    for (size_t b = 0; b < p; b++)
      if (a != b && fabs(out->correlation[a * MAX_P + b]) > 0.99) {
        if (out->identifiable[a])
          deap__append_warning(out, "%s not identifiable: correlation %.4f with %s", out->names[a],
                         out->correlation[a * MAX_P + b], out->names[b]);
        out->identifiable[a] = 0;
      }
    if (out->identifiable[a] && out->ci95_low[a] <= 0 && out->ci95_high[a] >= 0) {
      /* an interval that straddles zero: the data do not even fix the sign */
      deap__append_warning(out, "%s not identifiable: its 95%% interval [%.4g, %.4g] includes 0",
                     out->names[a], out->ci95_low[a], out->ci95_high[a]);
      out->identifiable[a] = 0;
    }
    if (out->at_bound[a]) {
      if (out->identifiable[a]) deap__append_warning(out, "%s sits on its bound", out->names[a]);
      out->identifiable[a] = 0;
    }
  }
  if (singular) {
    deap__append_warning(out, "J^T J is near-singular (condition number %.3g): the data cannot identify "
                        "every parameter", out->condition_number);
    /* the parameters with weight in the null-space direction are the unidentifiable ones */
    for (size_t a = 0; a < p; a++)
      if (fabs(gsl_matrix_get(V, a, p - 1)) > 0.1) out->identifiable[a] = 0;
  }
cleanup:
  gsl_matrix_free(N);
  gsl_matrix_free(V);
  gsl_vector_free(S);
  gsl_eigen_symmv_free(ew);
  return rc;
}

static void fill_names_values(const problem *pb, const deap_material *mat, const double *sigma0,
                              const double *u, deap_params *out) {
  out->n_fit_params = pb->n_p;
  if (pb->use_C) {
    static const char *cn[3] = {"C10", "C20", "C30"};
    const double cv[3] = {mat->C10, mat->C20, mat->C30};
    for (int j = 0; j < 3; j++) {
      deap__strlcpy(out->names[j], cn[j], DEAP_NAME_LEN);
      out->value[j] = cv[j];
    }
  }
  for (int k = 0; k < pb->K; k++) {
    snprintf(out->names[deap__idx_g(pb, k)], DEAP_NAME_LEN, "g_%d", k + 1);
    snprintf(out->names[deap__idx_tau(pb, k)], DEAP_NAME_LEN, "tau_%d", k + 1);
    out->value[deap__idx_g(pb, k)] = mat->g[k];
    out->value[deap__idx_tau(pb, k)] = mat->tau[k];
    const double sg = sin(u[deap__idx_g(pb, k)]);
    out->at_bound[deap__idx_g(pb, k)] = sg * sg < 1e-6; /* g_k = 0: the term vanished */
    out->at_bound[deap__idx_tau(pb, k)] = fabs(cos(u[deap__idx_tau(pb, k)])) < 1e-3;
    if (sg * sg < 1e-6) out->at_bound[deap__idx_tau(pb, k)] = 1; /* vanished term: tau meaningless */
  }
  for (size_t b = 0; b < pb->n_blocks; b++)
    if (pb->blocks[b].step) {
      const int i = pb->blocks[b].sigma_index;
      snprintf(out->names[i], DEAP_NAME_LEN, "sigma0_%zu", b + 1);
      out->value[i] = sigma0[b];
    }
}

/* Sort Prony terms by tau (the fit's labels are arbitrary) keeping the u vector consistent. */
static void sort_terms(const problem *pb, double *u) {
  deap_material mat;
  double sigma0[DEAP_MAX_INPUTS];
  deap__u_to_phys(pb, u, &mat, sigma0);
  for (int a = 0; a < mat.n_prony; a++)
    for (int b = a + 1; b < mat.n_prony; b++)
      if (mat.tau[b] < mat.tau[a]) {
        double t = mat.tau[a]; mat.tau[a] = mat.tau[b]; mat.tau[b] = t;
        t = mat.g[a]; mat.g[a] = mat.g[b]; mat.g[b] = t;
      }
  deap__phys_to_u(pb, &mat, NULL, u, 0); /* exact inverse; sigma0 entries of u stay as they are */
}

/* Per-file and overall statistics from each block's sum of squared unweighted residuals ss[b]
 * (Pa^2) and its stress moments; r2 is against the spread about the block's (overall) mean. */
static void per_input_stats(const problem *pb, const double *sigma0, const double *ss,
                            deap_params *out) {
  double n_all = 0, mean_all = 0, m2_all = 0, ss_all = 0;
  for (size_t b = 0; b < pb->n_blocks; b++) {
    const block *bk = &pb->blocks[b];
    deap__merge_moments(&n_all, &mean_all, &m2_all, (double)bk->n_res, bk->ymean, bk->m2);
  }
  out->n_inputs = pb->n_blocks;
  for (size_t b = 0; b < pb->n_blocks; b++) {
    const block *bk = &pb->blocks[b];
    deap_input_stat *s = &out->inputs[b];
    deap__strlcpy(s->path, bk->rec->path, sizeof s->path);
    memcpy(s->sha256, bk->rec->sha256, sizeof s->sha256);
    s->kind = bk->rec->kind;
    s->mode = bk->rec->mode;
    s->rows = bk->rec->n;
    s->rows_used = bk->n_res;
    s->weight = bk->weight;
    s->peak_stretch = bk->step ? NAN : bk->rec->peak_stretch;
    s->peak_stress_Pa = bk->ymax;
    s->rms_Pa = sqrt(ss[b] / (double)bk->n_res);
    s->r2 = bk->m2 > 0 ? 1 - ss[b] / bk->m2 : NAN;
    s->stress_instantaneous_Pa = bk->step ? sigma0[b] : NAN;
    ss_all += ss[b];
  }
  out->rms_Pa = sqrt(ss_all / n_all);
  out->r2 = m2_all > 0 ? 1 - ss_all / m2_all : NAN;
}

/* Drucker stability over the fitted range and the requested check range. */
static void stability_warnings(const problem *pb, const deap_fit_options *opt,
                               const deap_material *mat, deap_params *out) {
  double C[3] = {mat->C10, mat->C20, mat->C30};
  double lmax = 1.0;
  for (size_t b = 0; b < pb->n_blocks; b++)
    if (!pb->blocks[b].step && pb->blocks[b].rec->peak_stretch > lmax)
      lmax = pb->blocks[b].rec->peak_stretch;
  deap_stability_scan(C, 1.0, lmax, out->stability);
  if (opt->check_range_max > 1) deap_stability_scan(C, 1.0, opt->check_range_max, out->stability_check);
  for (int m = 0; m < DEAP_N_MODES; m++) {
    if (isfinite(out->stability[m].first_unstable_stretch))
      deap__append_warning(out, "Drucker-unstable in %s tension from stretch %.4g (inside the fitted range)",
                           deap_mode_get((deap_mode)m)->name, out->stability[m].first_unstable_stretch);
    else if (opt->check_range_max > 1 && isfinite(out->stability_check[m].first_unstable_stretch))
      deap__append_warning(out, "Drucker-unstable in %s tension from stretch %.4g (check range up to %.4g)",
                           deap_mode_get((deap_mode)m)->name, out->stability_check[m].first_unstable_stretch,
                           opt->check_range_max);
  }
}

/* A tensile record shaped like a relaxation test: after its peak, the stretch stays within 1%
 * of its range of the peak for more than half of the test's duration (a ramp, then a hold). */
static void relaxation_shape_warnings(const problem *pb, deap_params *out) {
  for (size_t b = 0; b < pb->n_blocks; b++) {
    const deap_record *rec = pb->blocks[b].rec;
    const deap__shape *sh = &pb->blocks[b].shape;
    if (rec->kind != DEAP_TEST_TENSILE || pb->blocks[b].step || isnan(sh->t0) || sh->n < 3) continue;
    const double range = deap__shape_loading_range(sh), t0 = sh->t0, t_end = sh->t_end;
    const double held = sh->t_hold_end - sh->t_peak;
    if (range > 0 && t_end > t0 && held > 0.5 * (t_end - t0))
      deap__append_warning(out, "%s was given as a tensile test but looks like a relaxation test: its "
                                "stretch holds at its peak %.4g for %.0f%% of its duration; it was fitted "
                                "as a tensile test (give it as a relaxation record to fit its relaxation)",
                           rec->path, rec->peak_stretch, 100 * held / (t_end - t0));
  }
}

/* Whether the fit explains nothing, with the reason in why: R^2 <= 0 or undefined (constant
 * stress) over the rows used, or a record with stretch whose loading range is below
 * DEAP_MIN_STRETCH_RANGE (the Yeoh constants then scale an unresolved slope). */
static int explains_nothing(const problem *pb, const deap_params *out, char *why, size_t n) {
  for (size_t b = 0; b < pb->n_blocks && pb->use_C; b++) {
    const deap_record *rec = pb->blocks[b].rec;
    if (pb->blocks[b].step) continue;
    const double range = deap__shape_loading_range(&pb->blocks[b].shape);
    if (!(range >= DEAP_MIN_STRETCH_RANGE)) {
      snprintf(why, n, "%s: the stretch varies by %.3g over its loading branch, below %.3g", rec->path,
               range, DEAP_MIN_STRETCH_RANGE);
      return 1;
    }
  }
  if (isnan(out->r2)) {
    snprintf(why, n, "R^2 is undefined: the stress is constant over the rows used");
    return 1;
  }
  if (!(out->r2 > 0)) {
    snprintf(why, n, "R^2 = %.4g over the rows used: the model is no better than the mean stress", out->r2);
    return 1;
  }
  return 0;
}

/* A row cap that dropped rows is stated with what it did to the answer: not measured (that is a
 * second fit on every row), and the one shift that was measured (BENCHMARKS.md). */
static void downsampling_warning(const problem *pb, const deap_fit_options *opt, deap_params *out) {
  size_t used = 0, avail = 0;
  for (size_t b = 0; b < pb->n_blocks; b++) used += pb->blocks[b].n_res, avail += pb->blocks[b].n_avail;
  if (used >= avail) return;
  deap__append_warning(out, "rows downsampled to at most %zu per file (%zu of %zu rows used): how far "
                       "this moved the answer against the fit of every row was not measured (option "
                       "max_rows_per_file = 0 or --max-rows 0 fits every row, and on the 8 shared VHB "
                       "4910 files the 4000-row cap moved C10 from 48.4 to 62.8 kPa)",
                       opt->max_rows_per_file, used, avail);
}

int deap__fit_finish(problem *pb, const deap_fit_options *opt, candidate *c, deap_params *out,
                  deap_error *err) {
  sort_terms(pb, c->u);
  deap_material mat;
  double sigma0[DEAP_MAX_INPUTS] = {0};
  deap__u_to_phys(pb, c->u, &mat, sigma0);
  /* weighted sum of squared residuals, and each block's unweighted one (Pa^2) */
  double cost2 = 0, ss[DEAP_MAX_INPUTS] = {0};
  if (pb->linear) {
    const double C[3] = {mat.C10, mat.C20, mat.C30};
    cost2 = deap__rowqr_ss(pb->lin, C);
    for (size_t b = 0; b < pb->n_blocks; b++) ss[b] = deap__rowqr_ss(pb->blocks[b].qr, C);
  } else if (pb->stream) {
    int rc = deap__eval_factor(pb, &mat, sigma0, pb->fac, ss);
    if (rc) return DEAP_FAIL(err, rc, "model evaluation failed at the optimum");
    pb->fac_ok = 0; /* at the sorted terms' physical point, not at a cached u */
    for (size_t k = 0; k <= pb->n_p; k++) cost2 += pb->fac->R[k][pb->n_p] * pb->fac->R[k][pb->n_p];
  } else {
    double *r = malloc(pb->n_res * sizeof *r);
    if (!r) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    int rc = deap__eval_phys(pb, &mat, sigma0, r, pb->Jphys);
    if (rc) {
      free(r);
      return DEAP_FAIL(err, rc, "model evaluation failed at the optimum");
    }
    for (size_t b = 0; b < pb->n_blocks; b++) {
      const block *bk = &pb->blocks[b];
      for (size_t i = 0; i < bk->n_res; i++) {
        const double e = r[bk->res_offset + i];
        cost2 += e * e;
        ss[b] += (e / bk->weight) * (e / bk->weight);
      }
    }
    free(r);
  }
  out->material = mat;
  if (!pb->use_C) out->material.C10 = out->material.C20 = out->material.C30 = NAN;
  fill_names_values(pb, &mat, sigma0, c->u, out);
  double JtJ[MAX_P * MAX_P];
  normal_matrix(pb, JtJ);
  int rc = fill_statistics(pb, cost2, JtJ, out);
  if (rc)
    return DEAP_FAIL(err, rc, "%s", rc == DEAP_ENOMEM ? "out of memory for the covariance"
                                                      : "the eigensolver failed on J^T J: no covariance");
  per_input_stats(pb, sigma0, ss, out);
  downsampling_warning(pb, opt, out);
  if (pb->use_C)
    for (int j = 0; j < 3; j++) out->stderr_C[j] = out->std_error[j];
  if (pb->K > 0) {
    /* Var(g_inf) = 1^T Cov_g 1 */
    double v = 0;
    for (int a = 0; a < pb->K; a++) {
      out->stderr_g[a] = out->std_error[deap__idx_g(pb, a)];
      out->stderr_tau[a] = out->std_error[deap__idx_tau(pb, a)];
      for (int b = 0; b < pb->K; b++) v += out->covariance[deap__idx_g(pb, a) * MAX_P + deap__idx_g(pb, b)];
    }
    out->stderr_g_inf = v >= 0 ? sqrt(v) : NAN;
  }
  if (pb->K > 0 && pb->use_C && out->at_bound[deap__idx_tau(pb, 0)] &&
      fabs(log(mat.tau[0]) - pb->ln_lo) < 1e-6)
    deap__append_warning(out, "the fastest term sits on the window's lower bound (%.3g s): relaxation "
                        "faster than that is not resolved, so C10, C20, C30 are the instantaneous "
                        "response as seen at that time scale", mat.tau[0]);
  if (pb->K > 0 && deap_material_g_inf(&mat) < 1e-9)
    deap__append_warning(out, "g_inf = 0 (on its bound): the data say the material relaxes fully");
  deap__strlcpy(out->backend, opt->backend, sizeof out->backend);
  out->iterations = c->summary.iterations;
  deap__strlcpy(out->termination, c->summary.termination, sizeof out->termination);
  out->converged = c->summary.converged;
  if (pb->use_C && !(mat.C10 > 0))
    deap__append_warning(out, "C10 = %.4g Pa <= 0: the small-strain shear modulus 2 C10 is not positive, so "
                        "this is not a physical material (deapfit will not simulate or read it)", mat.C10);
  if (pb->use_C) stability_warnings(pb, opt, &mat, out);
  relaxation_shape_warnings(pb, out);
  char why[320];
  const int nothing = explains_nothing(pb, out, why, sizeof why);
  if (nothing) {
    for (size_t a = 0; a < pb->n_p; a++) out->identifiable[a] = 0;
    deap__append_warning(out, "the fit explains nothing (%s): no fitted constant is identified", why);
  }
  if (nothing) /* before convergence: it explains nothing, converged or not */
    return DEAP_FAIL(err, DEAP_ENOFIT, "the fit explains nothing (%s): every fitted constant is "
                                       "flagged not identifiable", why);
  if (!out->converged) {
    /* the limit bounds each pass of deap__solve_from (a first pass, then passes with the
     * parameters that reached a bound held there), so the total may exceed it */
    const int limit = opt->lsq.max_iterations;
    return deap__fail(err, DEAP_ENOCONV, NULL, 0, 0, NULL,
                     "the fit did not converge after %d iterations (%s)%s", out->iterations,
                     out->termination, pb->K > 0 && limit > 0 && out->iterations > limit
                         ? "; the iteration limit (max_iterations) bounds each of the solver's "
                           "passes, not their total" : "");
  }
  return DEAP_OK;
}
