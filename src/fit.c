/* Identification of Yeoh and Prony parameters: one least-squares problem over every record,
 * solved by a backend from lsq.h, followed by covariance, identifiability and stability checks.
 *
 * Parameters live in two coordinate systems:
 *  - physical p: C10, C20, C30 (Pa), g_1, tau_1 (s), ..., g_K, tau_K, sigma0 of each step record
 *    (Pa). Covariance, standard errors and the parameter file use these.
 *  - solver u: the same count, mapped so that every constraint holds by construction and the
 *    backends see an unconstrained, well-scaled problem:
 *      C_j = s_j u_j                      (s_j makes each column of the Jacobian O(|y|))
 *      g   = stick-breaking of sin^2(u)   (g_k >= 0, sum g_k <= 1, g_inf = 0 reachable at u = pi/2)
 *      ln tau_k = lo + (hi - lo)(1 + sin u)/2   (tau inside the window the data resolve)
 *      sigma0 = s u
 *    A parameter on a constraint shows as a vanishing derivative of the map; it is reported as
 *    "at bound" and not identifiable instead of being given a confident error bar. */
#define _POSIX_C_SOURCE 200809L /* open_memstream, sysconf */
#include "deapfit/fit.h"
#include "internal.h"
#include "prony.h"
#include "rowqr.h"
#include "params_internal.h"

#include <gsl/gsl_cdf.h>
#include <gsl/gsl_eigen.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_multimin.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>
#include <unistd.h>

#define MAX_P DEAP_MAX_FIT_PARAMS
/* Rows of the compressed linear problem the solver sees (R C - z), and columns of the factor of
 * [basis | y] (rowqr.h) */
#define LINEAR_ROWS DEAP_YEOH_N
#define LINEAR_COLS (DEAP_YEOH_N + 1)
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* One record's rows as they enter the fit. */
typedef struct block {
  const deap_record *rec;
  size_t n_hist;      /* rows of history simulated (compacted) */
  size_t n_res;       /* leading rows of that history that are residuals */
  double *t, *l, *y;  /* compacted rows: time (s), stretch, measured stress (Pa) */
  double *basis;      /* deap_fit_yeoh_linear only: n_res x 3 Yeoh regression basis */
  /* linear (purely hyperelastic) fits: the rows exist only as the QR factor of the unweighted
   * [basis | y] (rowqr.h); t, l, y and basis stay NULL */
  deap_rowqr *qr;
  double ymin, ymax, ymean, m2; /* stress over the rows used: extremes, mean, sum of squared
                                   deviations from the mean (Pa, Pa, Pa, Pa^2) */
  double weight;      /* 1/Pa */
  int step;           /* relaxation record without stretch: P = sigma0 G(t) */
  int sigma_index;    /* physical index of sigma0 (step records) */
  size_t res_offset;
} block;

typedef struct problem {
  block *blocks;
  size_t n_blocks;
  size_t n_res;
  int use_C;          /* some record has stretch */
  int has_step;       /* some record is an ideal step (no stretch) */
  int tension_only;   /* QLV stress cut at 0 (a slack film carries no compression) */
  int qlv;            /* model has Prony terms (K > 0) */
  int linear;         /* purely hyperelastic, so linear in C: the solver sees the LINEAR_ROWS
                         rows of the compressed problem (factor lin) instead of n_res rows */
  deap_rowqr *lin;    /* linear fits: the weighted factor of every block's rows */
  int K;
  size_t n_p;
  double c_scale[DEAP_YEOH_N];
  double sigma_scale[DEAP_MAX_INPUTS];
  double ln_lo, ln_hi; /* log window of tau */
  /* parameters held on a constraint (see snap_to_bounds): the solver sees only the free ones */
  size_t n_free;
  int free_idx[MAX_P];
  double res_scale;     /* the solver sees res_scale * r: O(1) costs keep the backends'
                           absolute tests (GSL's gradient test) meaningful at any stress unit */
  double u_hold[MAX_P]; /* the full u vector; fixed entries keep their values here */
  /* scratch */
  double *Jphys;       /* n_res x n_p */
  double *Pblk;        /* max block history */
  double *Jblk;        /* max block history x (3 + 2K) */
  size_t max_hist;
} problem;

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
      .max_rows_per_file = 0,
      .check_range_max = 0,
      .n_starts = 1,
      .tension_only = 0,
      .threads = 0,
      .log = NULL,
      .progress = NULL,
      .progress_data = NULL,
  };
}

/* ---------- parameter maps ---------- */

static int idx_C(int j) { return j; }
static int idx_g(const problem *pb, int k) { return (pb->use_C ? 3 : 0) + 2 * k; }
static int idx_tau(const problem *pb, int k) { return idx_g(pb, k) + 1; }

/* u -> material and sigma0 (physical). */
static void u_to_phys(const problem *pb, const double *u, deap_material *mat, double *sigma0) {
  memset(mat, 0, sizeof *mat);
  if (pb->use_C) {
    mat->C10 = pb->c_scale[0] * u[0];
    mat->C20 = pb->c_scale[1] * u[1];
    mat->C30 = pb->c_scale[2] * u[2];
  }
  mat->n_prony = pb->K;
  double rest = 1.0;
  for (int k = 0; k < pb->K; k++) {
    const double s = sin(u[idx_g(pb, k)]);
    const double sk = s * s;
    mat->g[k] = rest * sk;
    rest *= 1.0 - sk;
    const double z = 0.5 * (1.0 + sin(u[idx_tau(pb, k)]));
    mat->tau[k] = exp(pb->ln_lo + (pb->ln_hi - pb->ln_lo) * z);
  }
  for (size_t b = 0; b < pb->n_blocks; b++)
    if (pb->blocks[b].step) sigma0[b] = pb->sigma_scale[b] * u[pb->blocks[b].sigma_index];
}

/* Physical -> u (the inverse map). With `start` set, values are clamped strictly inside the
 * constraints so that no derivative of the map vanishes at a starting point; without it the map is
 * inverted exactly (a solution re-mapped after its terms were sorted). */
static void phys_to_u(const problem *pb, const deap_material *mat, const double *sigma0, double *u,
                      int start) {
  const double s_margin = start ? 1e-3 : 0.0, z_margin = start ? 0.02 : 0.0;
  if (pb->use_C) {
    u[0] = mat->C10 / pb->c_scale[0];
    u[1] = mat->C20 / pb->c_scale[1];
    u[2] = mat->C30 / pb->c_scale[2];
  }
  double rest = 1.0;
  for (int k = 0; k < pb->K; k++) {
    double sk = rest > (start ? 1e-12 : 0.0) ? mat->g[k] / rest : (start ? 0.5 : 0.0);
    if (sk < s_margin) sk = s_margin;
    if (sk > 1 - s_margin) sk = 1 - s_margin;
    u[idx_g(pb, k)] = asin(sqrt(sk));
    rest *= 1.0 - sk;
    double z = (log(mat->tau[k]) - pb->ln_lo) / (pb->ln_hi - pb->ln_lo);
    if (z < z_margin) z = z_margin;
    if (z > 1 - z_margin) z = 1 - z_margin;
    u[idx_tau(pb, k)] = asin(2 * z - 1);
  }
  if (sigma0)
    for (size_t b = 0; b < pb->n_blocks; b++)
      if (pb->blocks[b].step) u[pb->blocks[b].sigma_index] = sigma0[b] / pb->sigma_scale[b];
}

/* dphys/du as a dense n_p x n_p matrix M (row = physical, column = u). */
static void map_jacobian(const problem *pb, const double *u, double *M) {
  const size_t n = pb->n_p;
  memset(M, 0, n * n * sizeof *M);
  if (pb->use_C)
    for (int j = 0; j < 3; j++) M[idx_C(j) * n + idx_C(j)] = pb->c_scale[j];
  double s[DEAP_MAX_PRONY], ds[DEAP_MAX_PRONY];
  for (int k = 0; k < pb->K; k++) {
    const double v = u[idx_g(pb, k)];
    s[k] = sin(v) * sin(v);
    ds[k] = sin(2 * v);
  }
  for (int k = 0; k < pb->K; k++) {
    /* g_k = s_k prod_{i<k} (1 - s_i) */
    for (int j = 0; j <= k; j++) {
      double d = (j == k) ? 1.0 : -s[k];
      for (int i = 0; i < k; i++)
        if (i != j) d *= 1.0 - s[i];
      M[idx_g(pb, k) * n + idx_g(pb, j)] = d * ds[j];
    }
    const double v = u[idx_tau(pb, k)];
    const double w = pb->ln_hi - pb->ln_lo;
    const double tau = exp(pb->ln_lo + w * 0.5 * (1 + sin(v)));
    M[idx_tau(pb, k) * n + idx_tau(pb, k)] = tau * w * 0.5 * cos(v);
  }
  for (size_t b = 0; b < pb->n_blocks; b++)
    if (pb->blocks[b].step) {
      const int i = pb->blocks[b].sigma_index;
      M[i * n + i] = pb->sigma_scale[b];
    }
}

/* ---------- model evaluation ---------- */

/* Weighted residuals and (if Jphys) the weighted physical Jacobian at a physical point. */
static int eval_phys(problem *pb, const deap_material *mat, const double *sigma0, double *r,
                     double *Jphys) {
  const size_t np = pb->n_p;
  /* step records leave the C columns and the other records' sigma0 columns untouched */
  if (Jphys && pb->has_step) memset(Jphys, 0, pb->n_res * np * sizeof *Jphys);
  const int nq = 3 + 2 * pb->K;
  for (size_t b = 0; b < pb->n_blocks; b++) {
    block *bk = &pb->blocks[b];
    double *rb = r + bk->res_offset;
    const double w = bk->weight;
    int rc;
    if (bk->step) {
      rc = deap_qlv_step_stress(mat, sigma0[b], bk->t, bk->n_res, pb->Pblk, Jphys ? pb->Jblk : NULL);
    } else {
      rc = deap_qlv_stress(mat, bk->rec->mode, bk->t, bk->l, bk->n_hist, pb->Pblk,
                           Jphys ? pb->Jblk : NULL);
    }
    if (rc) return rc;
    /* tension only: where the model asks for compression the film is slack and carries none */
    const int cut = pb->tension_only && !bk->step;
    for (size_t i = 0; i < bk->n_res; i++) {
      const double P = cut && pb->Pblk[i] < 0 ? 0.0 : pb->Pblk[i];
      rb[i] = w * (P - bk->y[i]);
      if (!isfinite(rb[i])) return DEAP_EDATA;
    }
    if (!Jphys) continue;
    for (size_t i = 0; i < bk->n_res; i++) {
      double *Ji = Jphys + (bk->res_offset + i) * np;
      if (cut && pb->Pblk[i] < 0) {
        for (size_t q = 0; q < np; q++) Ji[q] = 0.0;
        continue;
      }
      if (bk->step) {
        const double *Jq = pb->Jblk + i * (size_t)(1 + 2 * pb->K);
        Ji[bk->sigma_index] = w * Jq[0];
        for (int k = 0; k < pb->K; k++) {
          Ji[idx_g(pb, k)] = w * Jq[1 + 2 * k];
          Ji[idx_tau(pb, k)] = w * Jq[2 + 2 * k];
        }
      } else {
        const double *Jq = pb->Jblk + i * (size_t)nq;
        for (int j = 0; j < 3; j++) Ji[j] = w * Jq[j];
        for (int k = 0; k < pb->K; k++) {
          Ji[idx_g(pb, k)] = w * Jq[3 + 2 * k];
          Ji[idx_tau(pb, k)] = w * Jq[4 + 2 * k];
        }
      }
    }
  }
  return DEAP_OK;
}

static void unpack(const problem *pb, const double *x, double *u) {
  memcpy(u, pb->u_hold, pb->n_p * sizeof *u);
  for (size_t i = 0; i < pb->n_free; i++) u[pb->free_idx[i]] = x[i];
}

/* The linear problem's residuals and Jacobian at u: res_scale (R C - z), C = c_scale u. The
 * weighted data rows' sum of squares is theirs plus rho^2 at every C; the constant is left out
 * so that the backends' cost vanishes at the solution and step acceptance works to full
 * precision (with it, a decrease below eps rho^2 is invisible: C stops at ~sqrt(eps) accuracy),
 * and added back to the reported costs in solve_free. */
static void linear_eval(const problem *pb, const double *u, double *r, double *J) {
  const double s = pb->res_scale;
  for (size_t k = 0; k < LINEAR_ROWS; k++) {
    const double *Rk = pb->lin->R[k];
    double e = -Rk[DEAP_YEOH_N];
    for (int j = 0; j < DEAP_YEOH_N; j++) {
      const double a = Rk[j] * pb->c_scale[j];
      e += a * u[j];
      if (J) J[k * DEAP_YEOH_N + (size_t)j] = s * a;
    }
    if (r) r[k] = s * e;
  }
}

static int cb_residual(const double *x, double *r, void *user) {
  problem *pb = user;
  double u[MAX_P];
  unpack(pb, x, u);
  if (pb->linear) {
    linear_eval(pb, u, r, NULL);
    return DEAP_OK;
  }
  deap_material mat;
  double sigma0[DEAP_MAX_INPUTS];
  u_to_phys(pb, u, &mat, sigma0);
  int rc = eval_phys(pb, &mat, sigma0, r, NULL);
  for (size_t i = 0; i < pb->n_res && !rc; i++) r[i] *= pb->res_scale;
  return rc;
}

static int cb_jacobian(const double *x, double *r, double *J, void *user) {
  problem *pb = user;
  double u[MAX_P];
  unpack(pb, x, u);
  if (pb->linear) { /* no bounds on C: every parameter is free */
    linear_eval(pb, u, r, J);
    return DEAP_OK;
  }
  deap_material mat;
  double sigma0[DEAP_MAX_INPUTS];
  u_to_phys(pb, u, &mat, sigma0);
  int rtmp_needed = r == NULL;
  double *rr = r;
  if (rtmp_needed) {
    rr = malloc(pb->n_res * sizeof *rr);
    if (!rr) return DEAP_ENOMEM;
  }
  int rc = eval_phys(pb, &mat, sigma0, rr, pb->Jphys);
  if (!rtmp_needed)
    for (size_t i = 0; i < pb->n_res; i++) rr[i] *= pb->res_scale;
  if (rtmp_needed) free(rr);
  if (rc) return rc;
  const size_t np = pb->n_p, nf = pb->n_free;
  double M[MAX_P * MAX_P];
  map_jacobian(pb, u, M);
  /* J_x = (J_phys M) restricted to the free columns. M is diagonal but for the g block, so keep
   * each column's few nonzero rows. */
  int nz_row[MAX_P][DEAP_MAX_PRONY + 1], nz_n[MAX_P];
  double nz_val[MAX_P][DEAP_MAX_PRONY + 1];
  for (size_t c = 0; c < nf; c++) {
    const size_t col = (size_t)pb->free_idx[c];
    nz_n[c] = 0;
    for (size_t q = 0; q < np; q++)
      if (M[q * np + col] != 0 && nz_n[c] <= DEAP_MAX_PRONY) {
        nz_row[c][nz_n[c]] = (int)q;
        nz_val[c][nz_n[c]++] = pb->res_scale * M[q * np + col];
      }
  }
  for (size_t i = 0; i < pb->n_res; i++) {
    const double *Jp = pb->Jphys + i * np;
    double *Jx = J + i * nf;
    for (size_t c = 0; c < nf; c++) {
      double acc = 0;
      for (int q = 0; q < nz_n[c]; q++) acc += Jp[nz_row[c][q]] * nz_val[c][q];
      Jx[c] = acc;
    }
  }
  return DEAP_OK;
}

/* ---------- building the problem ---------- */

static void problem_free(problem *pb) {
  if (!pb->blocks) return;
  for (size_t b = 0; b < pb->n_blocks; b++) {
    free(pb->blocks[b].t);
    free(pb->blocks[b].l);
    free(pb->blocks[b].y);
    free(pb->blocks[b].basis);
    free(pb->blocks[b].qr);
  }
  free(pb->blocks);
  free(pb->lin);
  free(pb->Jphys);
  free(pb->Pblk);
  free(pb->Jblk);
  memset(pb, 0, sizeof *pb);
}

/* Indices of the rows kept from a record of n rows (ending at row `end`, exclusive) when at most
 * max_rows are wanted: every row of the ramp up to the peak (where the history changes fast),
 * then rows spaced geometrically in time after it (relaxation decays look alike on a log-time
 * axis). Returns the count written to idx. */
static size_t pick_rows(const deap_record *rec, size_t end, size_t max_rows, size_t *idx) {
  if (max_rows == 0 || end <= max_rows || !rec->time) {
    for (size_t i = 0; i < end; i++) idx[i] = i;
    return end;
  }
  size_t peak = rec->stretch ? rec->peak_index : 0;
  size_t count = 0;
  size_t head = peak + 1 < end ? peak + 1 : end;
  size_t stride = head > max_rows / 2 ? (head + max_rows / 2 - 1) / (max_rows / 2) : 1;
  for (size_t i = 0; i < head; i += stride) idx[count++] = i;
  if (idx[count - 1] != head - 1) idx[count++] = head - 1;
  if (head >= end) return count;
  const double t0 = rec->time[head - 1];
  const double span = rec->time[end - 1] - t0;
  const double dt_min = rec->time[head] - t0;
  const size_t left = max_rows > count ? max_rows - count : 2;
  const double ratio = pow(span / dt_min, 1.0 / (double)left);
  double next = dt_min;
  for (size_t i = head; i < end; i++) {
    if (rec->time[i] - t0 >= next * (1 - 1e-12) || i == end - 1) {
      idx[count++] = i;
      while (next <= rec->time[i] - t0) next *= ratio;
    }
  }
  return count;
}

/* Chan, Golub & LeVeque's update: merge (n_b, mean_b, m2_b) into (n_a, mean_a, m2_a). */
static void merge_moments(double *n_a, double *mean_a, double *m2_a, double n_b, double mean_b,
                          double m2_b) {
  const double n = *n_a + n_b, d = mean_b - *mean_a;
  if (n_b == 0) return;
  *mean_a += d * n_b / n;
  *m2_a += m2_b + d * d * *n_a * n_b / n;
  *n_a = n;
}

/* Extremes, mean and sum of squared deviations of m stress values: two passes (the chunk is in
 * cache), each with four partial sums so that the additions do not wait on each other. */
static void chunk_moments(const double *y, size_t m, double *ymin, double *ymax, double *mean,
                          double *m2) {
  double s[4] = {0, 0, 0, 0}, q[4] = {0, 0, 0, 0};
  double lo[4] = {INFINITY, INFINITY, INFINITY, INFINITY}, hi[4] = {-INFINITY, -INFINITY, -INFINITY, -INFINITY};
  size_t i = 0;
  for (; i + 4 <= m; i += 4)
    for (int k = 0; k < 4; k++) {
      const double v = y[i + (size_t)k];
      s[k] += v;
      lo[k] = v < lo[k] ? v : lo[k];
      hi[k] = v > hi[k] ? v : hi[k];
    }
  for (; i < m; i++) {
    s[0] += y[i];
    lo[0] = y[i] < lo[0] ? y[i] : lo[0];
    hi[0] = y[i] > hi[0] ? y[i] : hi[0];
  }
  for (int k = 1; k < 4; k++) {
    lo[0] = lo[k] < lo[0] ? lo[k] : lo[0];
    hi[0] = hi[k] > hi[0] ? hi[k] : hi[0];
  }
  const double mu = ((s[0] + s[1]) + (s[2] + s[3])) / (double)m;
  for (i = 0; i + 4 <= m; i += 4)
    for (int k = 0; k < 4; k++) q[k] += (y[i + (size_t)k] - mu) * (y[i + (size_t)k] - mu);
  for (; i < m; i++) q[0] += (y[i] - mu) * (y[i] - mu);
  *ymin = lo[0], *ymax = hi[0], *mean = mu, *m2 = (q[0] + q[1]) + (q[2] + q[3]);
}

static void stress_stats(const double *y, size_t m, block *bk) {
  chunk_moments(y, m, &bk->ymin, &bk->ymax, &bk->ymean, &bk->m2);
}

/* One pass over the rows of a purely hyperelastic fit: each chunk's Yeoh basis and stress go
 * into the block's QR factor of [basis | y] (unweighted: the weight scales the factor later) and
 * into its stress statistics. No copy of the rows is kept. */
static void compress_block(const deap_record *rec, const size_t *idx, size_t m, block *bk) {
  deap_rowqr *q = bk->qr;
  deap_rowqr_init(q, LINEAR_COLS);
  double lbuf[DEAP_ROWQR_CHUNK];
  double n = 0, mean = 0, m2 = 0, lo = INFINITY, hi = -INFINITY;
  for (size_t s = 0; s < m; s += DEAP_ROWQR_CHUNK) {
    const size_t c = m - s < DEAP_ROWQR_CHUNK ? m - s : DEAP_ROWQR_CHUNK;
    double *y = q->buf[DEAP_YEOH_N];
    const double *l = rec->stretch + s;
    if (idx) {
      for (size_t i = 0; i < c; i++) {
        lbuf[i] = rec->stretch[idx[s + i]];
        y[i] = rec->stress[idx[s + i]];
      }
      l = lbuf;
    } else {
      memcpy(y, rec->stress + s, c * sizeof *y);
    }
    deap_yeoh_basis(rec->mode, l, c, q->buf[0], q->buf[1], q->buf[2]);
    double cmin, cmax, cmean, cm2;
    chunk_moments(y, c, &cmin, &cmax, &cmean, &cm2);
    lo = cmin < lo ? cmin : lo;
    hi = cmax > hi ? cmax : hi;
    merge_moments(&n, &mean, &m2, (double)c, cmean, cm2);
    q->fill = c;
    deap_rowqr_flush(q);
  }
  bk->ymin = lo, bk->ymax = hi, bk->ymean = mean, bk->m2 = m2;
}

/* The rows of one record as the fit sees them. compress: a purely hyperelastic problem (K = 0)
 * is linear in C and is kept only as QR factors (the solver sees LINEAR_ROWS rows); without it
 * the rows and their Yeoh basis are stored (deap_fit_yeoh_linear). */
static int build_problem(const deap_record *const *recs, size_t n_recs, const deap_fit_options *opt,
                         int K, int compress, problem *pb, deap_error *err) {
  memset(pb, 0, sizeof *pb);
  if (n_recs == 0) return DEAP_FAIL(err, DEAP_EINVAL, "no input records");
  if (n_recs > DEAP_MAX_INPUTS)
    return DEAP_FAIL(err, DEAP_EINVAL, "at most %d input files can be fitted together", DEAP_MAX_INPUTS);
  pb->blocks = calloc(n_recs, sizeof *pb->blocks);
  if (!pb->blocks) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  pb->n_blocks = n_recs;
  pb->K = K;
  pb->qlv = K > 0;
  pb->linear = K == 0 && compress;
  if (pb->linear) {
    pb->lin = malloc(sizeof *pb->lin);
    if (!pb->lin) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    deap_rowqr_init(pb->lin, LINEAR_COLS);
  }
  const deap_branch branch =
      opt->branch == DEAP_BRANCH_AUTO ? (pb->qlv ? DEAP_BRANCH_ALL : DEAP_BRANCH_LOADING) : opt->branch;
  int weighted = opt->weighting == DEAP_WEIGHT_RANGE || (opt->weighting == DEAP_WEIGHT_AUTO && n_recs > 1);
  int n_step = 0;
  for (size_t b = 0; b < n_recs; b++) {
    const deap_record *rec = recs[b];
    block *bk = &pb->blocks[b];
    bk->rec = rec;
    bk->step = rec->stretch == NULL;
    if (!bk->step) pb->use_C = 1;
    if (bk->step && !pb->qlv)
      return deap_fail(err, DEAP_EINVAL, rec->path, 0, 0, NULL,
                       "a relaxation file without a stretch column needs Prony terms "
                       "(option prony_terms: N >= 1 or DEAP_PRONY_AUTO)");
    if (pb->qlv && !rec->time)
      return deap_fail(err, DEAP_EDATA, rec->path, 0, 0, NULL,
                       "a viscoelastic (Prony) fit needs a time column in every file");
    size_t end = rec->n;
    if (!bk->step && branch == DEAP_BRANCH_LOADING) end = rec->peak_index + 1;
    /* rows used: all up to end, or a subsample (pick_rows) when a cap applies */
    size_t *idx = NULL, m = end;
    if (opt->max_rows_per_file > 0 && end > opt->max_rows_per_file && rec->time) {
      idx = malloc(end * sizeof *idx);
      if (!idx) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
      m = pick_rows(rec, end, opt->max_rows_per_file, idx);
    }
    bk->n_hist = bk->n_res = m;
    if (pb->linear) {
      bk->qr = malloc(sizeof *bk->qr);
      if (!bk->qr) {
        free(idx);
        return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
      }
      compress_block(rec, idx, m, bk);
    } else {
      /* time is needed only for the QLV history */
      bk->t = pb->qlv ? malloc(m * sizeof *bk->t) : NULL;
      bk->l = malloc(m * sizeof *bk->l);
      bk->y = malloc(m * sizeof *bk->y);
      if ((pb->qlv && !bk->t) || !bk->l || !bk->y) {
        free(idx);
        return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
      }
      for (size_t i = 0; i < m; i++) {
        const size_t k = idx ? idx[i] : i;
        if (bk->t) bk->t[i] = rec->time ? rec->time[k] : (double)i;
        bk->l[i] = rec->stretch ? rec->stretch[k] : 1.0;
        bk->y[i] = rec->stress[k];
      }
      stress_stats(bk->y, m, bk);
    }
    free(idx);
    const double ymin = bk->ymin, ymax = bk->ymax;
    const double range = ymax - ymin;
    const double ymag = fmax(fabs(ymax), fabs(ymin));
    if (!(ymag > 1e-6) || ymag > 1e12) {
      return deap_fail(err, DEAP_EDATA, rec->path, 0, 0, NULL,
                       "stress magnitude %.3g Pa over the rows used is %s: check the stress or "
                       "force units (and the read option area_m2)", ymag, ymag > 1e12 ? "beyond 1 TPa" : "zero or below 1 uPa");
    }
    if (weighted && !(range > 0))
      return deap_fail(err, DEAP_EDATA, rec->path, 0, 0, NULL,
                       "stress is constant over the rows used: cannot weight by its range");
    bk->weight = weighted ? 1.0 / range : 1.0;
    if (!pb->qlv && !pb->linear) { /* deap_fit_yeoh_linear */
      bk->basis = malloc(3 * m * sizeof *bk->basis);
      if (!bk->basis) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
      const double C0[3] = {0, 0, 0};
      for (size_t i = 0; i < m; i++) deap_yeoh_stress(rec->mode, C0, bk->l[i], bk->basis + 3 * i, NULL);
    }
    bk->res_offset = pb->n_res;
    pb->n_res += bk->n_res;
    if (bk->n_hist > pb->max_hist) pb->max_hist = bk->n_hist;
    if (bk->step) n_step++;
  }
  pb->has_step = n_step > 0;
  pb->tension_only = opt->tension_only;
  pb->n_p = (size_t)((pb->use_C ? 3 : 0) + 2 * K + n_step);
  if (pb->n_p > MAX_P) return DEAP_FAIL(err, DEAP_EINVAL, "too many parameters (%zu)", pb->n_p);
  int next = (pb->use_C ? 3 : 0) + 2 * K;
  for (size_t b = 0; b < n_recs; b++)
    if (pb->blocks[b].step) pb->blocks[b].sigma_index = next++;
  if (pb->n_res <= pb->n_p)
    return DEAP_FAIL(err, DEAP_EDATA,
                     "%zu data rows for %zu parameters: a fit needs more rows than parameters",
                     pb->n_res, pb->n_p);
  double wy2 = 0; /* sum (w y)^2 */
  for (size_t b = 0; b < n_recs; b++) {
    const block *bk = &pb->blocks[b];
    wy2 += bk->weight * bk->weight * (bk->m2 + (double)bk->n_res * bk->ymean * bk->ymean);
  }
  if (pb->linear)
    for (size_t b = 0; b < n_recs; b++) deap_rowqr_merge(pb->lin, pb->blocks[b].qr, pb->blocks[b].weight);
  pb->res_scale = wy2 > 0 ? 1.0 / sqrt(wy2 / (double)pb->n_res) : 1.0;
  /* tau window: the union of what the records resolve */
  if (K > 0) {
    double lo = INFINITY, hi = 0;
    for (size_t b = 0; b < n_recs; b++) {
      double a, z;
      deap_prony_window(recs[b], &a, &z);
      if (a < lo) lo = a;
      if (z > hi) hi = z;
    }
    if (!(lo > 0) || !(hi > lo * 1.01))
      return DEAP_FAIL(err, DEAP_EDATA,
                       "the data resolve no relaxation time (window %.3g s to %.3g s)", lo, hi);
    pb->ln_lo = log(lo);
    pb->ln_hi = log(hi);
  }
  if (pb->qlv) { /* the Jacobian and the per-record QLV scratch */
    pb->Jphys = malloc(pb->n_res * pb->n_p * sizeof *pb->Jphys);
    pb->Pblk = malloc(pb->max_hist * sizeof *pb->Pblk);
    pb->Jblk = malloc(pb->max_hist * (size_t)(3 + 2 * K) * sizeof *pb->Jblk);
    if (!pb->Jphys || !pb->Pblk || !pb->Jblk) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  return DEAP_OK;
}

/* ---------- linear solves (start values and the oracle) ---------- */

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
  deap_gsl_quiet();
  const deap_fit_options defaults = deap_fit_default_options();
  const deap_fit_options *opt = opt_in ? opt_in : &defaults;
  problem pb;
  int rc = build_problem(records, n_records, opt, 0, 0, &pb, err);
  if (rc) {
    problem_free(&pb);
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
  problem_free(&pb);
  return rc;
}

/* Start for the Yeoh constants that does not presume the answer: the best neo-Hookean fit
 * (C10 only) of the rows, C20 = C30 = 0. */
/* One pass over the stretch rows: the start for the Yeoh constants that does not presume the
 * answer (the best neo-Hookean fit, C10 only, C20 = C30 = 0), and the column scales of C,
 * |y| / |basis column|, that make the solver's problem well scaled. */
static void elastic_start_and_scale(problem *pb, double C[3]) {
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
static int prony_linear_start(problem *pb, const deap_material *shape, const double *tau,
                              double *cost2, deap_material *mat, double *sigma0) {
  const int K = pb->K;
  const size_t ncol = (size_t)K + 1;
  const int normalise = pb->n_blocks > 1;
  double *A = malloc(pb->n_res * ncol * sizeof *A), *y = malloc(pb->n_res * sizeof *y);
  double *P = malloc(pb->max_hist * sizeof *P);
  int rc = (!A || !y || !P) ? DEAP_ENOMEM : DEAP_OK;
  for (size_t b = 0; b < pb->n_blocks && !rc; b++) {
    const block *bk = &pb->blocks[b];
    double scale = 1.0;
    if (bk->step && normalise) scale = fabs(bk->y[0]) > 0 ? 1.0 / bk->y[0] : 1.0;
    for (int c = 0; c <= K && !rc; c++) {
      deap_material one = *shape;
      one.n_prony = c == 0 ? 0 : 1;
      if (c > 0) {
        one.g[0] = 1.0;
        one.tau[0] = tau[c - 1];
      }
      if (bk->step) {
        for (size_t i = 0; i < bk->n_res; i++) P[i] = c == 0 ? 1.0 : exp(-bk->t[i] / tau[c - 1]);
      } else if (deap_qlv_stress(&one, bk->rec->mode, bk->t, bk->l, bk->n_hist, P, NULL)) {
        rc = DEAP_EDATA;
        break;
      }
      for (size_t i = 0; i < bk->n_res; i++) A[(bk->res_offset + i) * ncol + c] = bk->weight * P[i];
    }
    for (size_t i = 0; i < bk->n_res; i++) y[bk->res_offset + i] = bk->weight * bk->y[i] * scale;
  }
  double a[DEAP_MAX_PRONY + 1], rnorm = NAN;
  if (!rc) rc = deap_nnls(A, pb->n_res, ncol, y, a, &rnorm);
  free(A);
  free(y);
  free(P);
  if (rc) return rc;
  if (cost2) *cost2 = rnorm * rnorm;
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
  if (prony_linear_start(c->pb, c->shape, tau, &cost2, NULL, NULL)) {
    c->failed = 1;
    return GSL_POSINF;
  }
  return cost2;
}

static int varpro_taus(problem *pb, const deap_material *shape, double *tau, int max_evals) {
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

/* ---------- statistics ---------- */

static void append_warning(deap_params *out, const char *fmt, ...) DEAP_PRINTF(2, 3);
static void append_warning(deap_params *out, const char *fmt, ...) {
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
 * row length MAX_P): R^T R for a linear fit (R^T R = J^T J for the factor R of J), else one pass
 * over Jphys. */
static void normal_matrix(const problem *pb, double *JtJ) {
  const size_t p = pb->n_p;
  memset(JtJ, 0, MAX_P * MAX_P * sizeof *JtJ);
  if (pb->linear) {
    for (size_t k = 0; k < DEAP_YEOH_N; k++)
      for (size_t a = k; a < DEAP_YEOH_N; a++)
        for (size_t b = k; b <= a; b++) JtJ[a * MAX_P + b] += pb->lin->R[k][a] * pb->lin->R[k][b];
    return;
  }
  for (size_t i = 0; i < pb->n_res; i++) {
    const double *Ji = pb->Jphys + i * p;
    for (size_t a = 0; a < p; a++)
      for (size_t b = 0; b <= a; b++) JtJ[a * MAX_P + b] += Ji[a] * Ji[b];
  }
}

/* Covariance, errors, intervals and flags from the weighted sum of squared residuals cost2 and
 * the weighted J^T J at the optimum (normal_matrix). */
static void fill_statistics(problem *pb, double cost2, const double *JtJ, deap_params *out) {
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
  if (!N || !V || !S || !ew) goto cleanup;
  for (size_t j = 0; j < p; j++) D[j] = JtJ[j * MAX_P + j] > 0 ? sqrt(JtJ[j * MAX_P + j]) : 1.0;
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b <= a; b++) {
      const double v = JtJ[a * MAX_P + b] / (D[a] * D[b]);
      gsl_matrix_set(N, a, b, v);
      gsl_matrix_set(N, b, a, v);
    }
  if (gsl_eigen_symmv(N, S, V, ew)) goto cleanup;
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
      out->covariance[a * MAX_P + b] = out->residual_variance * s / (D[a] * D[b]);
    }
  out->has_covariance = 1;
  const double tq = gsl_cdf_tdist_Pinv(0.975, out->dof > 0 ? out->dof : 1);
  for (size_t a = 0; a < p; a++) {
    out->std_error[a] = sqrt(out->covariance[a * MAX_P + a]);
    out->ci95_low[a] = out->value[a] - tq * out->std_error[a];
    out->ci95_high[a] = out->value[a] + tq * out->std_error[a];
  }
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b < p; b++) {
      double d = out->std_error[a] * out->std_error[b];
      out->correlation[a * MAX_P + b] = d > 0 ? out->covariance[a * MAX_P + b] / d : NAN;
    }
  for (size_t a = 0; a < p; a++) {
    for (size_t b = 0; b < p; b++)
      if (a != b && fabs(out->correlation[a * MAX_P + b]) > 0.99) {
        if (out->identifiable[a])
          append_warning(out, "%s not identifiable: correlation %.4f with %s", out->names[a],
                         out->correlation[a * MAX_P + b], out->names[b]);
        out->identifiable[a] = 0;
      }
    if (out->identifiable[a] && out->ci95_low[a] <= 0 && out->ci95_high[a] >= 0) {
      /* an interval that straddles zero: the data do not even fix the sign */
      append_warning(out, "%s not identifiable: its 95%% interval [%.4g, %.4g] includes 0",
                     out->names[a], out->ci95_low[a], out->ci95_high[a]);
      out->identifiable[a] = 0;
    }
    if (out->at_bound[a]) {
      if (out->identifiable[a]) append_warning(out, "%s sits on its bound", out->names[a]);
      out->identifiable[a] = 0;
    }
  }
  if (singular) {
    append_warning(out, "J^T J is near-singular (condition number %.3g): the data cannot identify "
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
}

static void fill_names_values(const problem *pb, const deap_material *mat, const double *sigma0,
                              const double *u, deap_params *out) {
  out->n_fit_params = pb->n_p;
  if (pb->use_C) {
    static const char *cn[3] = {"C10", "C20", "C30"};
    const double cv[3] = {mat->C10, mat->C20, mat->C30};
    for (int j = 0; j < 3; j++) {
      deap_strlcpy(out->names[j], cn[j], DEAP_NAME_LEN);
      out->value[j] = cv[j];
    }
  }
  for (int k = 0; k < pb->K; k++) {
    snprintf(out->names[idx_g(pb, k)], DEAP_NAME_LEN, "g_%d", k + 1);
    snprintf(out->names[idx_tau(pb, k)], DEAP_NAME_LEN, "tau_%d", k + 1);
    out->value[idx_g(pb, k)] = mat->g[k];
    out->value[idx_tau(pb, k)] = mat->tau[k];
    const double sg = sin(u[idx_g(pb, k)]);
    out->at_bound[idx_g(pb, k)] = sg * sg < 1e-6; /* g_k = 0: the term vanished */
    out->at_bound[idx_tau(pb, k)] = fabs(cos(u[idx_tau(pb, k)])) < 1e-3;
    if (sg * sg < 1e-6) out->at_bound[idx_tau(pb, k)] = 1; /* vanished term: tau meaningless */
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
  u_to_phys(pb, u, &mat, sigma0);
  for (int a = 0; a < mat.n_prony; a++)
    for (int b = a + 1; b < mat.n_prony; b++)
      if (mat.tau[b] < mat.tau[a]) {
        double t = mat.tau[a]; mat.tau[a] = mat.tau[b]; mat.tau[b] = t;
        t = mat.g[a]; mat.g[a] = mat.g[b]; mat.g[b] = t;
      }
  phys_to_u(pb, &mat, NULL, u, 0); /* exact inverse; sigma0 entries of u stay as they are */
}

/* ---------- one fit at a fixed number of Prony terms ---------- */

typedef struct candidate {
  int K;
  double u[MAX_P];
  double cost;
  deap_lsq_summary summary;
  int ok;
} candidate;

/* Solve from u (full vector, refined in place) with every parameter free. */
static int solve_free(problem *pb, const deap_fit_options *opt, double *u, deap_lsq_summary *sum,
                      deap_error *err) {
  double x[MAX_P];
  memcpy(pb->u_hold, u, pb->n_p * sizeof *u);
  for (size_t i = 0; i < pb->n_free; i++) x[i] = u[pb->free_idx[i]];
  deap_lsq_problem lp = {
      .n_residuals = pb->linear ? LINEAR_ROWS : pb->n_res,
      .n_params = pb->n_free,
      .residual = cb_residual,
      .jacobian = cb_jacobian,
      .user_data = pb,
  };
  deap_lsq_options lo = opt->lsq;
  lo.covariance = NULL;
  int rc = deap_lsq_solve(opt->backend, &lp, &lo, x, sum, err);
  if (!rc && pb->linear) {
    /* The compressed rows R C - z are a square system, so its cost at the solution is rounding,
     * not the data's residual, and a backend's relative tests may not fire there (lm then stops
     * with no step lowering the cost). It is solved when |R C - z| is at the rounding level of
     * |z| (the backend's own converged verdict is kept). */
    double zz = 0.0;
    for (size_t k = 0; k < LINEAR_ROWS; k++) zz += pb->lin->R[k][DEAP_YEOH_N] * pb->lin->R[k][DEAP_YEOH_N];
    zz *= pb->res_scale * pb->res_scale;
    const double tol = 1e3 * DBL_EPSILON;
    if (!sum->converged && sum->iterations < lo.max_iterations && 2.0 * sum->final_cost <= tol * tol * zz) {
      sum->converged = 1;
      deap_strlcpy(sum->termination, "R C = z solved to rounding (the 3-row compressed problem)",
                   sizeof sum->termination);
    }
    const double r0 = pb->res_scale * pb->lin->R[DEAP_YEOH_N][DEAP_YEOH_N];
    sum->initial_cost += 0.5 * r0 * r0; /* the constant part, rho^2 / 2 */
    sum->final_cost += 0.5 * r0 * r0;
  } else if (!rc && !sum->converged && sum->iterations < lo.max_iterations &&
      sum->final_cost <= 1e-26 * (double)pb->n_res) {
    /* The solver stalled with residuals at the rounding level of the data (they are scaled to
     * O(1) here): exact data, nothing left to fit. Angle tests between r and J are meaningless
     * there, so the backend could not tell. */
    sum->converged = 1;
    deap_strlcpy(sum->termination, "residual at the rounding level of the data", sizeof sum->termination);
  }
  if (!rc) {
    unpack(pb, x, u);
    const double s2 = pb->res_scale * pb->res_scale;
    sum->initial_cost /= s2;
    sum->final_cost /= s2;
  }
  return rc;
}

static void free_all(problem *pb) {
  pb->n_free = pb->n_p;
  for (size_t i = 0; i < pb->n_p; i++) pb->free_idx[i] = (int)i;
}

/* A transformed parameter that ran onto its constraint converges only linearly (the map's
 * derivative vanishes there), so the backends' tolerances may never trigger. Put such parameters
 * exactly on the constraint, hold them there, and let the solver finish the rest. Returns the
 * number of parameters newly held. */
static int snap_to_bounds(problem *pb, double *u) {
  int held[MAX_P] = {0}, n_new = 0;
  for (size_t i = 0; i < pb->n_p; i++) held[i] = 1;
  for (size_t i = 0; i < pb->n_free; i++) held[pb->free_idx[i]] = 0;
  int dead = 0; /* an earlier stick took everything: later terms are zero */
  for (int k = 0; k < pb->K; k++) {
    const int ig = idx_g(pb, k), it = idx_tau(pb, k);
    const double sk = sin(u[ig]) * sin(u[ig]);
    if (dead || sk < 1e-6) {
      /* g_k = 0: the term vanished and its tau means nothing */
      if (!held[ig]) { u[ig] = 0; held[ig] = 1; n_new++; }
      if (!held[it]) { held[it] = 1; n_new++; }
      continue;
    }
    if (sk > 1 - 1e-6 && !held[ig]) {
      u[ig] = M_PI / 2; /* g_inf (and later terms) = 0 */
      held[ig] = 1;
      n_new++;
    }
    if (sk > 1 - 1e-6) dead = 1;
    if (fabs(cos(u[it])) < 1e-3 && !held[it]) {
      u[it] = sin(u[it]) > 0 ? M_PI / 2 : -M_PI / 2;
      held[it] = 1;
      n_new++;
    }
  }
  pb->n_free = 0;
  for (size_t i = 0; i < pb->n_p; i++)
    if (!held[i]) pb->free_idx[pb->n_free++] = (int)i;
  return n_new;
}

static int solve_from(problem *pb, const deap_fit_options *opt, double *u, deap_lsq_summary *sum,
                      deap_error *err) {
  free_all(pb);
  if (pb->K == 0) return solve_free(pb, opt, u, sum, err);
  /* A short first pass lets parameters run onto their constraints; they are then held there and
   * the solve continues with the full iteration budget. */
  deap_fit_options o1 = *opt;
  o1.lsq.max_iterations = opt->lsq.max_iterations < 30 ? opt->lsq.max_iterations : 30;
  int rc = solve_free(pb, &o1, u, sum, err);
  if (rc) return rc;
  int total_iter = sum->iterations;
  const double initial = sum->initial_cost;
  for (int pass = 0; pass < 4; pass++) {
    const int snapped = snap_to_bounds(pb, u);
    if (pass > 0 && !snapped && sum->converged) break;
    if (pb->n_free == 0 || pb->n_res <= pb->n_free) break;
    deap_lsq_summary s2;
    deap_error e2;
    if (solve_free(pb, opt, u, &s2, &e2)) break;
    total_iter += s2.iterations;
    *sum = s2;
    if (sum->converged && !snap_to_bounds(pb, u)) break;
  }
  sum->initial_cost = initial;
  sum->iterations = total_iter;
  return DEAP_OK;
}

static int fit_fixed_K(problem *pb, const deap_fit_options *opt, const double Cstart[3],
                       candidate *best, deap_error *err) {
  best->ok = 0;
  best->K = pb->K;
  best->cost = INFINITY;
  const int n_starts = pb->K > 0 ? (opt->n_starts > 0 ? opt->n_starts : 1) : 1;
  int last_rc = 0;
  deap_error last_err;
  deap_error_clear(&last_err);
  for (int s = 0; s < n_starts; s++) {
    deap_material mat = {.C10 = Cstart[0], .C20 = Cstart[1], .C30 = Cstart[2], .n_prony = 0};
    double sigma0[DEAP_MAX_INPUTS] = {0};
    if (pb->K > 0) {
      /* log-spaced taus across the window, shifted by a fraction of a spacing per start */
      double tau[DEAP_MAX_PRONY];
      const double w = pb->ln_hi - pb->ln_lo;
      for (int k = 0; k < pb->K; k++) {
        double z = (k + 0.5 + (s - (n_starts - 1) * 0.5) / (double)(n_starts + 1)) / pb->K;
        tau[k] = exp(pb->ln_lo + w * (0.05 + 0.9 * z));
      }
      const deap_material shape = mat;
      /* The first start: variable projection from the best of several shifted grids (cheap:
       * one linear solve each); further starts (--starts) are plain shifted grids. */
      if (s == 0) {
        double best_c2 = INFINITY, cand[DEAP_MAX_PRONY];
        for (int g = 0; g < 5; g++) {
          for (int k = 0; k < pb->K; k++)
            cand[k] = exp(pb->ln_lo + w * (0.05 + 0.9 * (k + 0.1 + 0.2 * g) / pb->K));
          double c2;
          if (!prony_linear_start(pb, &shape, cand, &c2, NULL, NULL) && c2 < best_c2) {
            best_c2 = c2;
            memcpy(tau, cand, sizeof cand);
          }
        }
        varpro_taus(pb, &shape, tau, 60 * pb->K);
      }
      int rc = prony_linear_start(pb, &shape, tau, NULL, &mat, sigma0);
      if (rc) return DEAP_FAIL(err, rc, "Prony start: linear solve failed (%s)", deap_strerror(rc));
    }
    double u[MAX_P];
    phys_to_u(pb, &mat, sigma0, u, 1);
    deap_lsq_summary sum;
    int rc = solve_from(pb, opt, u, &sum, &last_err);
    if (opt->log && pb->K > 0)
      fprintf(opt->log, "  K=%d start %d: cost %.6g, %d iterations, %s\n", pb->K, s + 1,
              rc ? NAN : sum.final_cost, rc ? 0 : sum.iterations, rc ? last_err.message : sum.termination);
    if (rc) {
      last_rc = rc;
      continue;
    }
    if (sum.final_cost < best->cost) {
      best->cost = sum.final_cost;
      memcpy(best->u, u, pb->n_p * sizeof *u);
      best->summary = sum;
      best->ok = 1;
    }
  }
  if (!best->ok) {
    if (err) *err = last_err;
    return last_rc ? last_rc : DEAP_ESOLVER;
  }
  return DEAP_OK;
}

static double criterion_score(deap_criterion c, double cost, size_t n, size_t k) {
  const double rss = 2 * cost;
  const double nn = (double)n, kk = (double)k;
  if (c == DEAP_CRIT_BIC) return nn * log(rss / nn) + kk * log(nn);
  return nn * log(rss / nn) + 2 * kk + (nn - kk - 1 > 0 ? 2 * kk * (kk + 1) / (nn - kk - 1) : INFINITY);
}

/* ---------- the public entry ---------- */

/* Per-file and overall statistics from each block's sum of squared unweighted residuals ss[b]
 * (Pa^2) and its stress moments; r2 is against the spread about the block's (overall) mean. */
static void per_input_stats(const problem *pb, const double *sigma0, const double *ss,
                            deap_params *out) {
  double n_all = 0, mean_all = 0, m2_all = 0, ss_all = 0;
  for (size_t b = 0; b < pb->n_blocks; b++) {
    const block *bk = &pb->blocks[b];
    merge_moments(&n_all, &mean_all, &m2_all, (double)bk->n_res, bk->ymean, bk->m2);
  }
  out->n_inputs = pb->n_blocks;
  for (size_t b = 0; b < pb->n_blocks; b++) {
    const block *bk = &pb->blocks[b];
    deap_input_stat *s = &out->inputs[b];
    deap_strlcpy(s->path, bk->rec->path, sizeof s->path);
    memcpy(s->sha256, bk->rec->sha256, sizeof s->sha256);
    s->kind = bk->rec->kind;
    s->mode = bk->rec->mode;
    s->rows = bk->rec->n;
    s->rows_used = bk->n_res;
    s->weight = bk->weight;
    s->peak_stretch = bk->rec->stretch ? bk->rec->peak_stretch : NAN;
    s->peak_stress_Pa = bk->ymax;
    s->rms_Pa = sqrt(ss[b] / (double)bk->n_res);
    s->r2 = bk->m2 > 0 ? 1 - ss[b] / bk->m2 : NAN;
    s->stress_instantaneous_Pa = bk->step ? sigma0[b] : NAN;
    ss_all += ss[b];
  }
  out->rms_Pa = sqrt(ss_all / n_all);
  out->r2 = m2_all > 0 ? 1 - ss_all / m2_all : NAN;
}

static int finish(problem *pb, const deap_fit_options *opt, candidate *c, deap_params *out,
                  deap_error *err) {
  sort_terms(pb, c->u);
  deap_material mat;
  double sigma0[DEAP_MAX_INPUTS] = {0};
  u_to_phys(pb, c->u, &mat, sigma0);
  /* weighted sum of squared residuals, and each block's unweighted one (Pa^2) */
  double cost2 = 0, ss[DEAP_MAX_INPUTS] = {0};
  if (pb->linear) {
    const double C[3] = {mat.C10, mat.C20, mat.C30};
    cost2 = deap_rowqr_ss(pb->lin, C);
    for (size_t b = 0; b < pb->n_blocks; b++) ss[b] = deap_rowqr_ss(pb->blocks[b].qr, C);
  } else {
    double *r = malloc(pb->n_res * sizeof *r);
    if (!r) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    int rc = eval_phys(pb, &mat, sigma0, r, pb->Jphys);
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
  fill_statistics(pb, cost2, JtJ, out);
  per_input_stats(pb, sigma0, ss, out);
  if (pb->use_C)
    for (int j = 0; j < 3; j++) out->stderr_C[j] = out->std_error[j];
  if (pb->K > 0) {
    /* Var(g_inf) = 1^T Cov_g 1 */
    double v = 0;
    for (int a = 0; a < pb->K; a++) {
      out->stderr_g[a] = out->std_error[idx_g(pb, a)];
      out->stderr_tau[a] = out->std_error[idx_tau(pb, a)];
      for (int b = 0; b < pb->K; b++) v += out->covariance[idx_g(pb, a) * MAX_P + idx_g(pb, b)];
    }
    out->stderr_g_inf = v >= 0 ? sqrt(v) : NAN;
  }
  if (pb->K > 0 && pb->use_C && out->at_bound[idx_tau(pb, 0)] &&
      fabs(log(mat.tau[0]) - pb->ln_lo) < 1e-6)
    append_warning(out, "the fastest term sits on the window's lower bound (%.3g s): relaxation "
                        "faster than that is not resolved, so C10, C20, C30 are the instantaneous "
                        "response as seen at that time scale", mat.tau[0]);
  if (pb->K > 0 && deap_material_g_inf(&mat) < 1e-9)
    append_warning(out, "g_inf = 0 (on its bound): the data say the material relaxes fully");
  deap_strlcpy(out->backend, opt->backend, sizeof out->backend);
  out->iterations = c->summary.iterations;
  deap_strlcpy(out->termination, c->summary.termination, sizeof out->termination);
  out->converged = c->summary.converged;
  if (pb->use_C && !(mat.C10 > 0))
    append_warning(out, "C10 = %.4g Pa <= 0: the small-strain shear modulus 2 C10 is not positive, so "
                        "this is not a physical material (deapfit will not simulate or read it)", mat.C10);
  /* Drucker stability over the fitted range and the requested check range */
  if (pb->use_C) {
    double C[3] = {mat.C10, mat.C20, mat.C30};
    double lmax = 1.0;
    for (size_t b = 0; b < pb->n_blocks; b++)
      if (!pb->blocks[b].step && pb->blocks[b].rec->peak_stretch > lmax)
        lmax = pb->blocks[b].rec->peak_stretch;
    deap_stability_scan(C, 1.0, lmax, out->stability);
    if (opt->check_range_max > 1) deap_stability_scan(C, 1.0, opt->check_range_max, out->stability_check);
    for (int m = 0; m < DEAP_N_MODES; m++) {
      if (isfinite(out->stability[m].first_unstable_stretch))
        append_warning(out, "Drucker-unstable in %s tension from stretch %.4g (inside the fitted range)",
                       deap_mode_get((deap_mode)m)->name, out->stability[m].first_unstable_stretch);
      else if (opt->check_range_max > 1 && isfinite(out->stability_check[m].first_unstable_stretch))
        append_warning(out, "Drucker-unstable in %s tension from stretch %.4g (check range up to %.4g)",
                       deap_mode_get((deap_mode)m)->name, out->stability_check[m].first_unstable_stretch,
                       opt->check_range_max);
    }
  }
  if (!out->converged) {
    return deap_fail(err, DEAP_ENOCONV, NULL, 0, 0, NULL,
                     "the fit did not converge after %d iterations (%s)", out->iterations,
                     out->termination);
  }
  return DEAP_OK;
}

/* ---------- one term count of the auto search, possibly on a worker thread ---------- */

/* Everything one candidate term count needs and gives back. A job touches only its own problem
 * and output (the records are read-only), so jobs run on threads; its log goes to a memory
 * stream that the caller prints in K order, so output does not depend on the thread count. */
typedef struct k_job {
  const deap_record *const *records;
  size_t n_records;
  const deap_fit_options *opt;
  const double *Cstart;
  int K;
  int rc;           /* 0, or the build or fit failure */
  int build_failed; /* the problem could not be built (K not possible) */
  deap_error err;
  candidate c;
  size_t n_res, n_p;
  char *log;        /* malloc'd text (opt->log set), or NULL */
  size_t log_len;
} k_job;

static int run_k_job(void *arg) {
  k_job *j = arg;
  deap_fit_options o = *j->opt;
  o.progress = NULL; /* the caller reports progress, from its own thread */
  FILE *logf = o.log ? open_memstream(&j->log, &j->log_len) : NULL;
  o.log = logf;
  deap_error_clear(&j->err);
  problem pb;
  j->rc = build_problem(j->records, j->n_records, &o, j->K, 1, &pb, &j->err);
  if (j->rc) {
    j->build_failed = 1;
  } else {
    if (pb.use_C) elastic_start_and_scale(&pb, NULL);
    for (size_t b = 0; b < pb.n_blocks; b++)
      pb.sigma_scale[b] = pb.blocks[b].step && pb.blocks[b].y[0] != 0 ? fabs(pb.blocks[b].y[0]) : 1.0;
    j->rc = fit_fixed_K(&pb, &o, j->Cstart, &j->c, &j->err);
    j->n_res = pb.n_res;
    j->n_p = pb.n_p;
  }
  problem_free(&pb);
  if (logf) fclose(logf);
  return 0;
}

/* Run jobs[0..n) on up to `threads` threads (the calling one included); 1 = in order here. */
static void run_k_jobs(k_job *jobs, int n, int threads) {
  thrd_t tid[DEAP_MAX_PRONY + 1];
  int started[DEAP_MAX_PRONY + 1] = {0};
  for (int i = 1; i < n && threads > 1; i++) started[i] = thrd_create(&tid[i], run_k_job, &jobs[i]) == thrd_success;
  run_k_job(&jobs[0]);
  for (int i = 1; i < n; i++) {
    if (started[i]) thrd_join(tid[i], NULL);
    else run_k_job(&jobs[i]); /* one thread, or a thread could not be started */
  }
}

static int default_threads(void) {
  const long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n < 1 ? 1 : n > DEAP_MAX_PRONY ? DEAP_MAX_PRONY : (int)n;
}

int deap_fit(const deap_record *const *records, size_t n_records, const deap_fit_options *opt_in,
             deap_params *out, deap_error *err) {
  deap_gsl_quiet();
  deap_fit_options opt = opt_in ? *opt_in : deap_fit_default_options();
  if (opt.backend && !deap_lsq_backend_find(opt.backend))
    return DEAP_FAIL(err, DEAP_EINVAL, "unknown backend '%s' (expected gsl, ceres or lm)", opt.backend);
  deap_params_init(out);
  int has_relax = 0, has_stretch = 0;
  for (size_t i = 0; i < n_records; i++) {
    if (records[i]->kind == DEAP_TEST_RELAXATION) has_relax = 1;
    if (records[i]->stretch) has_stretch = 1;
  }
  int kmin, kmax;
  if (opt.prony_terms == DEAP_PRONY_AUTO) {
    kmin = has_relax ? 1 : 0;
    kmax = has_relax ? opt.prony_terms_max : 0;
  } else {
    kmin = kmax = opt.prony_terms;
  }
  /* Default backend: the normal-equations LM is the fastest on the linear, tall hyperelastic
   * problem; GSL's trust region takes far fewer iterations once tau terms sit on bounds
   * (BENCHMARKS.md). */
  if (!opt.backend) opt.backend = kmax == 0 ? "lm" : "gsl";
  if (kmin < 0 || kmax > DEAP_MAX_PRONY || kmax < kmin)
    return DEAP_FAIL(err, DEAP_EINVAL, "Prony terms must be 0 to %d", DEAP_MAX_PRONY);

  /* elastic start: the neo-Hookean fit, then (for the viscoelastic case) the full elastic fit */
  double Cstart[3] = {0, 0, 0};
  if (has_stretch) {
    problem pe;
    deap_fit_options eo = opt;
    eo.prony_terms = 0;
    int rc = build_problem(records, n_records, &eo, 0, 1, &pe, err);
    if (rc) {
      problem_free(&pe);
      return rc;
    }
    elastic_start_and_scale(&pe, Cstart);
    if (kmax == 0) {
      /* purely hyperelastic: this is the fit */
      candidate c = {.K = 0};
      double u[MAX_P];
      deap_material m0 = {.C10 = Cstart[0], .C20 = Cstart[1], .C30 = Cstart[2]};
      phys_to_u(&pe, &m0, NULL, u, 1);
      rc = solve_from(&pe, &opt, u, &c.summary, err);
      if (!rc) {
        memcpy(c.u, u, sizeof u);
        rc = finish(&pe, &opt, &c, out, err);
      }
      problem_free(&pe);
      return rc;
    }
    /* viscoelastic: start the Yeoh constants from the elastic fit of every row */
    double u[MAX_P];
    deap_material m0 = {.C10 = Cstart[0], .C20 = Cstart[1], .C30 = Cstart[2]};
    phys_to_u(&pe, &m0, NULL, u, 1);
    deap_lsq_summary s;
    deap_error e2;
    if (solve_from(&pe, &opt, u, &s, &e2) == 0) {
      Cstart[0] = pe.c_scale[0] * u[0];
      Cstart[1] = pe.c_scale[1] * u[1];
      Cstart[2] = pe.c_scale[2] * u[2];
    }
    problem_free(&pe);
  } else if (kmin == 0) {
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "no file has a stretch column, so only Prony terms can be fitted: "
                     "set option prony_terms to N >= 1 or DEAP_PRONY_AUTO");
  }

  candidate best = {.ok = 0};
  double best_score = INFINITY;
  int any = 0, rc_last = 0, worse = 0;
  size_t len = 0;
  out->prony_selection[0] = '\0';
  /* Term counts are fitted `threads` at a time; results are taken in K order with the same
   * stopping rule as one at a time, so the answer and the log do not depend on the thread count
   * (a batch may fit a K the rule then never looks at). */
  int threads = opt.threads > 0 ? opt.threads : default_threads();
  if (threads > kmax - kmin + 1) threads = kmax - kmin + 1;
  int done = 0;
  for (int K0 = kmin; K0 <= kmax && !done; K0 += threads) {
    if (opt.progress && opt.progress("fitting Prony terms", (double)(K0 - kmin) / (kmax - kmin + 1),
                                     opt.progress_data))
      return DEAP_FAIL(err, DEAP_EINVAL, "cancelled");
    k_job jobs[DEAP_MAX_PRONY + 1];
    const int nj = kmax - K0 + 1 < threads ? kmax - K0 + 1 : threads;
    for (int i = 0; i < nj; i++)
      jobs[i] = (k_job){.records = records, .n_records = n_records, .opt = &opt, .Cstart = Cstart,
                        .K = K0 + i};
    run_k_jobs(jobs, nj, threads);
    for (int i = 0; i < nj; i++) {
      k_job *j = &jobs[i];
      const int K = j->K;
      if (done) continue; /* fitted ahead, not needed */
      if (j->log && opt.log) fwrite(j->log, 1, j->log_len, opt.log);
      if (j->build_failed) {
        if (!any) {
          if (err) *err = j->err;
          rc_last = j->rc;
          done = 2;
          continue;
        }
        /* more terms than the rows or the parameter table allow: the candidates end here */
        if (len + 64 < sizeof out->prony_selection)
          len += (size_t)snprintf(out->prony_selection + len, sizeof out->prony_selection - len,
                                  ", K=%d not possible (%.120s)", K, j->err.message);
        done = 1;
        continue;
      }
      if (j->rc) {
        rc_last = j->rc;
        if (err) *err = j->err;
        if (kmin == kmax) done = 2;
        continue;
      }
      const candidate *c = &j->c;
      const double score = criterion_score(opt.criterion, c->cost, j->n_res, j->n_p);
      if (kmin != kmax && len + 64 < sizeof out->prony_selection)
        len += (size_t)snprintf(out->prony_selection + len, sizeof out->prony_selection - len,
                                "%sK=%d %s=%.6g", len ? ", " : "", K,
                                opt.criterion == DEAP_CRIT_BIC ? "BIC" : "AICc", score);
      if (opt.log)
        fprintf(opt.log, "K=%d: cost %.9g, %s %.6g\n", K, c->cost,
                opt.criterion == DEAP_CRIT_BIC ? "BIC" : "AICc", score);
      if (score < best_score) {
        best_score = score;
        best = *c;
        worse = 0;
      } else {
        worse++;
      }
      any = 1;
      if (worse >= 2) {
        /* two more terms in a row did not pay for themselves: larger K will not either */
        if (len + 48 < sizeof out->prony_selection)
          len += (size_t)snprintf(out->prony_selection + len, sizeof out->prony_selection - len,
                                  ", stopped (K=%d and K=%d did not improve)", K - 1, K);
        done = 1;
      }
    }
    for (int i = 0; i < nj; i++) free(jobs[i].log);
  }
  if (done == 2) return rc_last;
  if (!any) return rc_last ? rc_last : DEAP_ESOLVER;
  char sel[sizeof out->prony_selection];
  memcpy(sel, out->prony_selection, sizeof sel);
  problem pb;
  int rc = build_problem(records, n_records, &opt, best.K, 1, &pb, err);
  if (!rc) {
    if (pb.use_C) elastic_start_and_scale(&pb, NULL);
    for (size_t b = 0; b < pb.n_blocks; b++)
      pb.sigma_scale[b] = pb.blocks[b].step && pb.blocks[b].y[0] != 0 ? fabs(pb.blocks[b].y[0]) : 1.0;
    rc = finish(&pb, &opt, &best, out, err);
  }
  problem_free(&pb);
  if (kmin != kmax) {
    size_t l2 = strlen(sel);
    snprintf(sel + l2, sizeof sel - l2, "; chose K=%d (lowest %s)", best.K,
             opt.criterion == DEAP_CRIT_BIC ? "BIC" : "AICc");
    memcpy(out->prony_selection, sel, sizeof sel);
  }
  return rc;
}
