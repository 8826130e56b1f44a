/* Linear solves: the exact Yeoh oracle (deap_fit_yeoh_linear), the elastic start and column
 * scales, and the Prony start by variable projection over the relaxation times. */
#include "fit_internal.h"
#include "prony.h"
#include "qlv_internal.h"

#include <gsl/gsl_linalg.h>
#include <gsl/gsl_multimin.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Weighted least squares min ||A c - y|| by Householder QR; A is m x n row-major. */
static int qr_solve(const double *A, const double *y, size_t m, size_t n, double *c) {
  gsl_matrix *Q = gsl_matrix_alloc(m, n);
  gsl_vector *tau = gsl_vector_alloc(n), *b = gsl_vector_alloc(m), *x = gsl_vector_alloc(n),
             *res = gsl_vector_alloc(m);
  int rc = DEAP_ENOMEM;
  if (Q && tau && b && x && res) {
    for (size_t i = 0; i < m; i++) {
      for (size_t j = 0; j < n; j++) gsl_matrix_set(Q, i, j, A[i * n + j]);
      gsl_vector_set(b, i, y[i]);
    }
    rc = gsl_linalg_QR_decomp(Q, tau) || gsl_linalg_QR_lssolve(Q, tau, b, x, res) ? DEAP_ESOLVER : 0;
    for (size_t j = 0; j < n && !rc; j++) c[j] = gsl_vector_get(x, j);
  }
  gsl_matrix_free(Q);
  gsl_vector_free(tau);
  gsl_vector_free(b);
  gsl_vector_free(x);
  gsl_vector_free(res);
  return rc;
}

int deap_fit_yeoh_linear(const deap_record *const *records, size_t n_records,
                         const deap_fit_options *opt_in, double C[DEAP_YEOH_N], deap_error *err) {
  deap__gsl_quiet();
  const deap_fit_options defaults = deap_fit_default_options();
  deap_fit_options opt = opt_in ? *opt_in : defaults;
  opt.max_rows_per_file = deap__row_cap(&opt, 0);
  problem pb;
  int rc = deap__problem_build(records, n_records, &opt, 0, 0, &pb, err);
  if (rc) {
    deap__problem_free(&pb);
    return rc;
  }
  double *A = malloc(pb.n_res * 3 * sizeof *A), *y = malloc(pb.n_res * sizeof *y);
  if (!A || !y) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  for (size_t b = 0; b < pb.n_blocks && !rc; b++) {
    const block *bk = &pb.blocks[b];
    for (size_t i = 0; i < bk->n_res; i++) {
      for (int j = 0; j < 3; j++) A[(bk->res_offset + i) * 3 + j] = bk->weight * bk->basis[3 * i + j];
      y[bk->res_offset + i] = bk->weight * bk->y[i];
    }
  }
  if (!rc && qr_solve(A, y, pb.n_res, 3, C)) rc = DEAP_FAIL(err, DEAP_ESOLVER, "QR solve failed");
  free(A);
  free(y);
  deap__problem_free(&pb);
  return rc;
}

/* One pass over the stretch rows: the start for the Yeoh constants that does not presume the
 * answer (the best neo-Hookean fit, C10 only, C20 = C30 = 0), and the column scales of C,
 * |y| / |basis column|, that make the solver's problem well scaled. */
void deap__elastic_start_and_scale(problem *pb, double C[3]) {
  double num = 0, den = 0, yy = 0, bb[3] = {0, 0, 0};
  if (pb->linear) {
    /* the same sums from the weighted factor: R^T R = B^T W^2 B and R^T z = B^T W^2 y, so the
     * one-parameter fit is z_0 / R_00, a column norm of R is that of W B, and ||[z; rho]|| that
     * of W y */
    const deap_rowqr *q = pb->lin;
    for (size_t k = 0; k < LINEAR_COLS; k++) {
      yy += q->R[k][DEAP_YEOH_N] * q->R[k][DEAP_YEOH_N];
      for (int j = 0; j < 3; j++) bb[j] += q->R[k][j] * q->R[k][j];
    }
    num = q->R[0][0] * q->R[0][DEAP_YEOH_N];
    den = q->R[0][0] * q->R[0][0];
  }
  for (size_t b = 0; b < pb->n_blocks && !pb->linear; b++) {
    const block *bk = &pb->blocks[b];
    if (bk->step) continue;
    const double C0[3] = {0, 0, 0}, w2 = bk->weight * bk->weight;
    for (size_t i = 0; i < bk->n_res; i++) {
      double Bq[3];
      const double *B = bk->basis ? bk->basis + 3 * i : Bq;
      if (!bk->basis) deap_yeoh_stress(bk->rec->mode, C0, bk->l[i], Bq, NULL);
      num += w2 * B[0] * bk->y[i];
      den += w2 * B[0] * B[0];
      for (int j = 0; j < 3; j++) bb[j] += B[j] * B[j];
      yy += bk->y[i] * bk->y[i];
    }
  }
  if (C) {
    C[0] = den > 0 ? num / den : 1e4;
    C[1] = C[2] = 0;
  }
  for (int j = 0; j < 3; j++) {
    double sc = bb[j] > 0 ? sqrt(yy / bb[j]) : 1.0;
    pb->c_scale[j] = sc > 0 && isfinite(sc) ? sc : 1.0;
  }
}

/* Prony start for fixed relaxation times (variable projection): with the elastic shape C fixed,
 * the QLV stress is linear in (g_inf, g_1..g_K) up to the overall scale of C, so a non-negative
 * least-squares solve gives amplitudes a >= 0; then C <- C sum(a), g = a / sum(a). With several
 * records, a step record enters normalised by its first stress (its own sigma0 is a separate
 * scale). Returns the squared residual norm of that linear solve in *cost2 (may be NULL), and
 * the start in mat/sigma0 when they are not NULL. */
int deap__prony_linear_start(problem *pb, const deap_material *shape, const double *tau,
                              double *cost2, deap_material *mat, double *sigma0) {
  const int K = pb->K;
  const size_t ncol = (size_t)K + 1;
  const int normalise = pb->n_blocks > 1;
  /* One pass over the rows: each block's K + 1 responses (the elastic one and one per unit
   * term) go, weighted, with the weighted stress as a streaming QR factor of [A | y] (rowqr.h);
   * the NNLS below runs on its (K + 1)-row triangle, which has the same solution and dual
   * (R^T (z - R a) = A^T (y - A a)), and |y - A a|^2 = |z - R a|^2 + rho^2. */
  deap_rowqr *q = pb->fac;
  pb->fac_ok = 0;
  deap__rowqr_init(q, ncol + 1);
  double *cols = pb->Jblk; /* n_hist x ncol, row-major, then one history (3 + 2K >= K + 2) */
  int rc = DEAP_OK;
  for (size_t b = 0; b < pb->n_blocks && !rc; b++) {
    const block *bk = &pb->blocks[b];
    double scale = 1.0;
    if (bk->step && normalise) scale = fabs(bk->y[0]) > 0 ? 1.0 / bk->y[0] : 1.0;
    /* the elastic driver once per block, then each unit term's history from it
     * (deap_qlv_stress of the one-term material without slack, bit for bit) */
    double *drv = pb->Pblk, *P = cols + pb->max_hist * ncol;
    if (!bk->step && deap__qlv_driver_rows(shape, bk->rec->mode, bk->l, bk->n_hist, drv))
      rc = DEAP_EDATA;
    for (int c = 0; c <= K && !rc; c++) {
      deap_material one = *shape;
      one.n_prony = c == 0 ? 0 : 1;
      if (c > 0) {
        one.g[0] = 1.0;
        one.tau[0] = tau[c - 1];
      }
      if (bk->step) {
        for (size_t i = 0; i < bk->n_res; i++) P[i] = c == 0 ? 1.0 : exp(-bk->t[i] / tau[c - 1]);
      } else {
        memcpy(P, drv, bk->n_hist * sizeof *P);
        if (deap__qlv_history(&one, bk->t, bk->l, bk->n_hist, P)) {
          rc = DEAP_EDATA;
          break;
        }
      }
      for (size_t i = 0; i < bk->n_res; i++) cols[i * ncol + (size_t)c] = bk->weight * P[i];
    }
    double row[DEAP_ROWQR_MAX_COLS];
    for (size_t i = 0; i < bk->n_res && !rc; i++) {
      memcpy(row, cols + i * ncol, ncol * sizeof *row);
      row[ncol] = bk->weight * bk->y[i] * scale;
      deap__rowqr_push(q, row);
    }
  }
  double A[(DEAP_MAX_PRONY + 1) * (DEAP_MAX_PRONY + 1)], y[DEAP_MAX_PRONY + 1];
  if (!rc) {
    deap__rowqr_flush(q);
    for (size_t k = 0; k < ncol; k++) {
      for (size_t j = 0; j < ncol; j++) A[k * ncol + j] = q->R[k][j];
      y[k] = q->R[k][ncol];
    }
  }
  double a[DEAP_MAX_PRONY + 1], rnorm = NAN;
  if (!rc) rc = deap__nnls(A, ncol, ncol, y, a, &rnorm);
  if (rc) return rc;
  const double rho = q->R[ncol][ncol];
  if (cost2) *cost2 = rnorm * rnorm + rho * rho;
  if (!mat) return DEAP_OK;
  double sum = 0;
  for (size_t c = 0; c < ncol; c++) sum += a[c];
  if (!(sum > 0)) {
    for (size_t c = 0; c < ncol; c++) a[c] = 1.0;
    sum = (double)ncol;
  }
  *mat = *shape;
  mat->n_prony = K;
  for (int k = 0; k < K; k++) {
    mat->g[k] = a[k + 1] / sum;
    mat->tau[k] = tau[k];
  }
  mat->C10 *= sum;
  mat->C20 *= sum;
  mat->C30 *= sum;
  for (size_t b = 0; b < pb->n_blocks; b++)
    if (pb->blocks[b].step) sigma0[b] = (normalise ? pb->blocks[b].y[0] : 1.0) * sum;
  return DEAP_OK;
}

/* Variable projection over the relaxation times: Nelder-Mead on z in R^K, with
 * ln tau_k = lo + (hi - lo)(1 + sin z_k)/2 inside the window, of the cost of the linear solve
 * above. It finds the basin of the global optimum far more reliably than a local solver started
 * on a grid (sums of exponentials are multimodal), and the full least-squares solve polishes it. */
typedef struct varpro_ctx {
  problem *pb;
  const deap_material *shape;
  int failed;
} varpro_ctx;

static void z_to_tau(const problem *pb, const double *z, double *tau) {
  for (int k = 0; k < pb->K; k++)
    tau[k] = exp(pb->ln_lo + (pb->ln_hi - pb->ln_lo) * 0.5 * (1 + sin(z[k])));
}

static double varpro_f(const gsl_vector *zv, void *user) {
  varpro_ctx *c = user;
  double tau[DEAP_MAX_PRONY], cost2;
  z_to_tau(c->pb, zv->data, tau);
  if (deap__prony_linear_start(c->pb, c->shape, tau, &cost2, NULL, NULL)) {
    c->failed = 1;
    return GSL_POSINF;
  }
  return cost2;
}

int deap__varpro_taus(problem *pb, const deap_material *shape, double *tau, int max_evals) {
  const int K = pb->K;
  gsl_multimin_fminimizer *m = gsl_multimin_fminimizer_alloc(gsl_multimin_fminimizer_nmsimplex2, (size_t)K);
  gsl_vector *z = gsl_vector_alloc((size_t)K), *step = gsl_vector_alloc((size_t)K);
  int rc = (!m || !z || !step) ? DEAP_ENOMEM : DEAP_OK;
  if (!rc) {
    for (int k = 0; k < K; k++) {
      double q = (log(tau[k]) - pb->ln_lo) / (pb->ln_hi - pb->ln_lo);
      q = q < 0.01 ? 0.01 : q > 0.99 ? 0.99 : q;
      gsl_vector_set(z, (size_t)k, asin(2 * q - 1));
      gsl_vector_set(step, (size_t)k, 0.4);
    }
    varpro_ctx ctx = {.pb = pb, .shape = shape};
    gsl_multimin_function f = {.f = varpro_f, .n = (size_t)K, .params = &ctx};
    if (gsl_multimin_fminimizer_set(m, &f, z, step)) rc = DEAP_ESOLVER;
    for (int it = 0; !rc && it < max_evals; it++) {
      if (gsl_multimin_fminimizer_iterate(m)) break;
      if (gsl_multimin_test_size(gsl_multimin_fminimizer_size(m), 1e-3) == GSL_SUCCESS) break;
    }
    if (!rc && !ctx.failed) z_to_tau(pb, gsl_multimin_fminimizer_x(m)->data, tau);
    if (ctx.failed) rc = DEAP_EDATA;
  }
  gsl_multimin_fminimizer_free(m);
  gsl_vector_free(z);
  gsl_vector_free(step);
  return rc;
}

void deap__problem_scale(problem *pb) {
  if (pb->use_C) deap__elastic_start_and_scale(pb, NULL);
  for (size_t b = 0; b < pb->n_blocks; b++)
    pb->sigma_scale[b] = pb->blocks[b].step && pb->blocks[b].y[0] != 0 ? fabs(pb->blocks[b].y[0]) : 1.0;
}
