/* The maps between solver coordinates u and physical parameters, the model's weighted residuals
 * and Jacobian, and the residual and Jacobian callbacks the least-squares backends call. */
#include "fit_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static int idx_C(int j) { return j; }


/* u -> material and sigma0 (physical). */
void deap__u_to_phys(const problem *pb, const double *u, deap_material *mat, double *sigma0) {
  memset(mat, 0, sizeof *mat);
  if (pb->use_C) {
    mat->C10 = pb->c_scale[0] * u[0];
    mat->C20 = pb->c_scale[1] * u[1];
    mat->C30 = pb->c_scale[2] * u[2];
  }
  mat->n_prony = pb->K;
  mat->slack = pb->slack;
  mat->formulation = pb->formulation;
  double rest = 1.0;
  for (int k = 0; k < pb->K; k++) {
    const double s = sin(u[deap__idx_g(pb, k)]);
    const double sk = s * s;
    mat->g[k] = rest * sk;
    rest *= 1.0 - sk;
    const double z = 0.5 * (1.0 + sin(u[deap__idx_tau(pb, k)]));
    mat->tau[k] = exp(pb->ln_lo + (pb->ln_hi - pb->ln_lo) * z);
  }
  for (size_t b = 0; b < pb->n_blocks; b++)
    if (pb->blocks[b].step) sigma0[b] = pb->sigma_scale[b] * u[pb->blocks[b].sigma_index];
}

/* Physical -> u (the inverse map). With `start` set, values are clamped strictly inside the
 * constraints so that no derivative of the map vanishes at a starting point; without it the map is
 * inverted exactly (a solution re-mapped after its terms were sorted). */
void deap__phys_to_u(const problem *pb, const deap_material *mat, const double *sigma0, double *u,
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
    u[deap__idx_g(pb, k)] = asin(sqrt(sk));
    rest *= 1.0 - sk;
    double z = (log(mat->tau[k]) - pb->ln_lo) / (pb->ln_hi - pb->ln_lo);
    if (z < z_margin) z = z_margin;
    if (z > 1 - z_margin) z = 1 - z_margin;
    u[deap__idx_tau(pb, k)] = asin(2 * z - 1);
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
    const double v = u[deap__idx_g(pb, k)];
    s[k] = sin(v) * sin(v);
    ds[k] = sin(2 * v);
  }
  for (int k = 0; k < pb->K; k++) {
    /* g_k = s_k prod_{i<k} (1 - s_i) */
    for (int j = 0; j <= k; j++) {
      double d = (j == k) ? 1.0 : -s[k];
      for (int i = 0; i < k; i++)
        if (i != j) d *= 1.0 - s[i];
      M[deap__idx_g(pb, k) * n + deap__idx_g(pb, j)] = d * ds[j];
    }
    const double v = u[deap__idx_tau(pb, k)];
    const double w = pb->ln_hi - pb->ln_lo;
    const double tau = exp(pb->ln_lo + w * 0.5 * (1 + sin(v)));
    M[deap__idx_tau(pb, k) * n + deap__idx_tau(pb, k)] = tau * w * 0.5 * cos(v);
  }
  for (size_t b = 0; b < pb->n_blocks; b++)
    if (pb->blocks[b].step) {
      const int i = pb->blocks[b].sigma_index;
      M[i * n + i] = pb->sigma_scale[b];
    }
}

/* ---------- model evaluation ---------- */

/* The model's response over block b at a physical point into pb->Pblk, and its Jacobian rows
 * into pb->Jblk when jac is set. */
static int block_eval(problem *pb, const block *bk, const deap_material *mat, double sigma0,
                      int jac) {
  if (bk->step)
    return deap_qlv_step_stress(mat, sigma0, bk->t, bk->n_res, pb->Pblk, jac ? pb->Jblk : NULL);
  /* a slack film (mat->slack) is modelled by deap_qlv_stress, Jacobian rows included */
  return deap_qlv_stress(mat, bk->rec->mode, bk->t, bk->l, bk->n_hist, pb->Pblk,
                         jac ? pb->Jblk : NULL);
}

/* Row i of block bk's weighted physical Jacobian into Ji (n_p entries). Only the block's own
 * columns are written (the C, g and tau columns, or a step record's sigma0, g and tau): the
 * caller zeroes the row once per block. */
static void block_jac_row(const problem *pb, const block *bk, size_t i, double *Ji) {
  const double w = bk->weight;
  if (bk->step) {
    const double *Jq = pb->Jblk + i * (size_t)(1 + 2 * pb->K);
    Ji[bk->sigma_index] = w * Jq[0];
    for (int k = 0; k < pb->K; k++) {
      Ji[deap__idx_g(pb, k)] = w * Jq[1 + 2 * k];
      Ji[deap__idx_tau(pb, k)] = w * Jq[2 + 2 * k];
    }
    return;
  }
  const double *Jq = pb->Jblk + i * (size_t)(3 + 2 * pb->K);
  for (int j = 0; j < 3; j++) Ji[j] = w * Jq[j];
  for (int k = 0; k < pb->K; k++) {
    Ji[deap__idx_g(pb, k)] = w * Jq[3 + 2 * k];
    Ji[deap__idx_tau(pb, k)] = w * Jq[4 + 2 * k];
  }
}

/* Weighted residuals and (if Jphys) the weighted physical Jacobian at a physical point. */
int deap__eval_phys(problem *pb, const deap_material *mat, const double *sigma0, double *r,
                     double *Jphys) {
  const size_t np = pb->n_p;
  /* step records leave the C columns and the other records' sigma0 columns untouched */
  if (Jphys && pb->has_step) memset(Jphys, 0, pb->n_res * np * sizeof *Jphys);
  for (size_t b = 0; b < pb->n_blocks; b++) {
    block *bk = &pb->blocks[b];
    double *rb = r + bk->res_offset;
    int rc = block_eval(pb, bk, mat, sigma0[b], Jphys != NULL);
    if (rc) return rc;
    for (size_t i = 0; i < bk->n_res; i++) {
      rb[i] = bk->weight * (pb->Pblk[i] - bk->y[i]);
      if (!isfinite(rb[i])) return DEAP_EDATA;
    }
    for (size_t i = 0; Jphys && i < bk->n_res; i++)
      block_jac_row(pb, bk, i, Jphys + (bk->res_offset + i) * np);
  }
  return DEAP_OK;
}

int deap__eval_factor(problem *pb, const deap_material *mat, const double *sigma0, deap_rowqr *q,
                      double *ss) {
  const size_t np = pb->n_p;
  double rr = 0; /* |r|^2, weighted */
  deap__rowqr_init(q, np + 1);
  for (size_t b = 0; b < pb->n_blocks; b++) {
    const block *bk = &pb->blocks[b];
    int rc = block_eval(pb, bk, mat, sigma0[b], 1);
    if (rc) return rc;
    double row[DEAP_ROWQR_MAX_COLS] = {0}, sb = 0;
    for (size_t i = 0; i < bk->n_res; i++) {
      const double e = pb->Pblk[i] - bk->y[i];
      if (!isfinite(bk->weight * e)) return DEAP_EDATA;
      sb += e * e;
      block_jac_row(pb, bk, i, row);
      row[np] = bk->weight * e;
      deap__rowqr_push(q, row);
    }
    ss[b] = sb;
    rr += bk->weight * bk->weight * sb;
  }
  deap__rowqr_flush(q);
  /* rho from the directly summed |r|^2 (rho^2 = |r|^2 - |z|^2): the cost the backends compare
   * between trial points then carries the rounding of one sum of squares, as on the dense path,
   * not that of the reflections across every chunk (near the optimum z -> 0, so there is no
   * cancellation) */
  double zz = 0;
  for (size_t k = 0; k < np; k++) zz += q->R[k][np] * q->R[k][np];
  q->R[np][np] = sqrt(fmax(rr - zz, 0.0));
  return DEAP_OK;
}

int deap__eval_gradients(problem *pb, const deap_material *mat, const double *sigma0, size_t skip,
                         double *g, double *A, double *ss) {
  const size_t np = pb->n_p;
  for (size_t b = 0; b < pb->n_blocks; b++) {
    if (b == skip) continue;
    const block *bk = &pb->blocks[b];
    int rc = block_eval(pb, bk, mat, sigma0[b], 1);
    if (rc) return rc;
    double row[MAX_P] = {0}, gb[MAX_P] = {0}, sb = 0;
    double *Ab = A ? A + b * np * np : NULL;
    if (Ab) memset(Ab, 0, np * np * sizeof *Ab);
    for (size_t i = 0; i < bk->n_res; i++) {
      const double e = pb->Pblk[i] - bk->y[i];
      if (!isfinite(bk->weight * e)) return DEAP_EDATA;
      sb += e * e;
      block_jac_row(pb, bk, i, row);
      const double r = bk->weight * e;
      for (size_t j = 0; j < np; j++) gb[j] += row[j] * r;
      for (size_t j = 0; Ab && j < np; j++)
        for (size_t k = j; k < np; k++) Ab[j * np + k] += row[j] * row[k];
    }
    for (size_t j = 0; Ab && j < np; j++)
      for (size_t k = 0; k < j; k++) Ab[j * np + k] = Ab[k * np + j];
    memcpy(g + b * np, gb, np * sizeof *gb);
    ss[b] = sb;
  }
  return DEAP_OK;
}

int deap__factor_at(problem *pb, const double *u) {
  if (pb->fac_ok && !memcmp(u, pb->fac_u, pb->n_p * sizeof *u)) return DEAP_OK;
  deap_material mat;
  double sigma0[DEAP_MAX_INPUTS];
  deap__u_to_phys(pb, u, &mat, sigma0);
  pb->fac_ok = 0;
  int rc = deap__eval_factor(pb, &mat, sigma0, pb->fac, pb->fac_ss);
  pb->passes++;
  if (rc) return rc;
  memcpy(pb->fac_u, u, pb->n_p * sizeof *u);
  pb->fac_ok = 1;
  double rr = 0.0;
  for (size_t k = 0; k <= pb->n_p; k++) rr += pb->fac->R[k][pb->n_p] * pb->fac->R[k][pb->n_p];
  if (0.5 * rr < pb->best_cost) {
    pb->prev_best_cost = pb->best_cost;
    pb->best_cost = 0.5 * rr;
  }
  return DEAP_OK;
}

size_t deap__solver_rows(const problem *pb) {
  return pb->linear ? LINEAR_ROWS : pb->stream ? pb->n_p + 1 : pb->n_res;
}

void deap__unpack(const problem *pb, const double *x, double *u) {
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

int deap__fit_residual(const double *x, double *r, void *user) {
  problem *pb = user;
  double u[MAX_P];
  deap__unpack(pb, x, u);
  if (pb->linear) {
    linear_eval(pb, u, r, NULL);
    return DEAP_OK;
  }
  if (pb->stream) {
    int rc = deap__factor_at(pb, u);
    for (size_t k = 0; k <= pb->n_p && !rc; k++) r[k] = pb->res_scale * pb->fac->R[k][pb->n_p];
    return rc;
  }
  deap_material mat;
  double sigma0[DEAP_MAX_INPUTS];
  deap__u_to_phys(pb, u, &mat, sigma0);
  int rc = deap__eval_phys(pb, &mat, sigma0, r, NULL);
  for (size_t i = 0; i < pb->n_res && !rc; i++) r[i] *= pb->res_scale;
  return rc;
}

int deap__fit_jacobian(const double *x, double *r, double *J, void *user) {
  problem *pb = user;
  double u[MAX_P];
  deap__unpack(pb, x, u);
  if (pb->linear) { /* no bounds on C: every parameter is free */
    linear_eval(pb, u, r, J);
    return DEAP_OK;
  }
  const double *Jrows; /* the rows J_x = J_phys M is formed from */
  size_t n_rows, stride;
  if (pb->stream) {
    int rc = deap__factor_at(pb, u);
    if (rc) return rc;
    const size_t np = pb->n_p;
    for (size_t k = 0; r && k <= np; k++) r[k] = pb->res_scale * pb->fac->R[k][np];
    memset(J + np * pb->n_free, 0, pb->n_free * sizeof *J); /* the row of rho */
    Jrows = &pb->fac->R[0][0], n_rows = np, stride = DEAP_ROWQR_MAX_COLS;
  } else {
    deap_material mat;
    double sigma0[DEAP_MAX_INPUTS];
    deap__u_to_phys(pb, u, &mat, sigma0);
    int rtmp_needed = r == NULL;
    double *rr = r;
    if (rtmp_needed) {
      rr = malloc(pb->n_res * sizeof *rr);
      if (!rr) return DEAP_ENOMEM;
    }
    int rc = deap__eval_phys(pb, &mat, sigma0, rr, pb->Jphys);
    if (!rtmp_needed)
      for (size_t i = 0; i < pb->n_res; i++) rr[i] *= pb->res_scale;
    if (rtmp_needed) free(rr);
    if (rc) return rc;
    Jrows = pb->Jphys, n_rows = pb->n_res, stride = pb->n_p;
  }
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
  for (size_t i = 0; i < n_rows; i++) {
    const double *Jp = Jrows + i * stride;
    double *Jx = J + i * nf;
    for (size_t c = 0; c < nf; c++) {
      double acc = 0;
      for (int q = 0; q < nz_n[c]; q++) acc += Jp[nz_row[c][q]] * nz_val[c][q];
      Jx[c] = acc;
    }
  }
  return DEAP_OK;
}
