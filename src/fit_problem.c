/* The fit's problem: the rows of each record that enter the fit (all, or a subsample under a
 * row cap), their stress moments and weights, and, for a purely hyperelastic fit, their QR factor
 * instead of the rows. */
#include "fit_internal.h"
#include "prony.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void deap__problem_free(problem *pb) {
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
  free(pb->fac);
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
  if (!(ratio > 1.0)) { /* one row after the peak (span = dt_min), or span/dt_min rounds to 1 */
    for (size_t i = head; i < end; i++) idx[count++] = i;
    return count;
  }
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
void deap__merge_moments(double *n_a, double *mean_a, double *m2_a, double n_b, double mean_b,
                          double m2_b) {
  const double n = *n_a + n_b, d = mean_b - *mean_a;
  if (n_b == 0) return;
  *mean_a += d * n_b / n;
  *m2_a += m2_b + d * d * *n_a * n_b / n;
  *n_a = n;
}

static void stress_stats(const double *y, size_t m, block *bk) {
  deap__chunk_moments(y, m, &bk->ymin, &bk->ymax, &bk->ymean, &bk->m2);
}

/* One pass over the rows of a purely hyperelastic fit: each row's stretch and stress go into a
 * fold (fit_fold.h), a chunk at a time into its QR factor of [basis | y] (unweighted: the weight
 * scales the factor later) and its stress statistics. No copy of the rows is kept. */
static void compress_rows(const deap_record *rec, const size_t *idx, size_t m, deap__fold *f) {
  deap__fold_init(f, rec->mode);
  for (size_t i = 0; i < m; i++) {
    const size_t k = idx ? idx[i] : i;
    deap__fold_push(f, rec->stretch[k], rec->stress[k]);
  }
}

/* The block of a fold: its factor and stress moments. */
static void block_from_fold(deap__fold *f, block *bk) {
  deap__fold_flush(f);
  *bk->qr = f->qr;
  bk->ymin = f->lo, bk->ymax = f->hi, bk->ymean = f->mean, bk->m2 = f->m2;
}

/* One record's block: its rows (all up to the branch's end, or a subsample under the row cap),
 * copied or compressed into its QR factor, its stress moments and its weight. */
static int load_block(problem *pb, block *bk, const deap_record *rec, deap__folded *fd,
                      const deap_fit_options *opt, deap_branch branch, int weighted, deap_error *err) {
  bk->rec = rec;
  bk->step = !fd && rec->stretch == NULL; /* a streamed file (fd) has stretch, no arrays */
  if (!bk->step) pb->use_C = 1;
  if (bk->step && !pb->qlv)
    return deap__fail(err, DEAP_EINVAL, rec->path, 0, 0, NULL,
                     "a relaxation file without a stretch column needs Prony terms "
                     "(option prony_terms: N >= 1 or DEAP_PRONY_AUTO)");
  if (pb->qlv && !rec->time)
    return deap__fail(err, DEAP_EDATA, rec->path, 0, 0, NULL,
                     "a viscoelastic (Prony) fit needs a time column in every file");
  size_t end = rec->n;
  if (!bk->step && branch == DEAP_BRANCH_LOADING) end = rec->peak_index + 1;
  /* rows used: all up to end, or a subsample (pick_rows) when a cap applies */
  size_t *idx = NULL, m = fd ? deap__fold_rows(&fd->fold) : end;
  if (!fd && opt->max_rows_per_file > 0 && end > opt->max_rows_per_file && rec->time) {
    idx = malloc(end * sizeof *idx);
    if (!idx) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    m = pick_rows(rec, end, opt->max_rows_per_file, idx);
  }
  bk->n_hist = bk->n_res = m;
  bk->n_avail = end;
  if (pb->linear) {
    bk->qr = malloc(sizeof *bk->qr);
    if (!bk->qr) {
      free(idx);
      return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    }
    deap__fold local, *f = fd ? &fd->fold : &local;
    if (!fd) compress_rows(rec, idx, m, f);
    block_from_fold(f, bk);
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
  if (fd) bk->shape = fd->shape;
  else deap__shape_of_record(rec, &bk->shape);
  const double ymin = bk->ymin, ymax = bk->ymax;
  const double range = ymax - ymin;
  const double ymag = fmax(fabs(ymax), fabs(ymin));
  if (!(ymag > 1e-6) || ymag > 1e12) {
    return deap__fail(err, DEAP_EDATA, rec->path, 0, 0, NULL,
                     "stress magnitude %.3g Pa over the rows used is %s: check the stress or "
                     "force units (and the read option area_m2)", ymag, ymag > 1e12 ? "beyond 1 TPa" : "zero or below 1 uPa");
  }
  if (weighted && !(range > 0))
    return deap__fail(err, DEAP_EDATA, rec->path, 0, 0, NULL,
                     "stress is constant over the rows used: cannot weight by its range");
  bk->weight = weighted ? 1.0 / range : 1.0;
  if (!pb->qlv && !pb->linear) { /* deap_fit_yeoh_linear */
    bk->basis = malloc(3 * m * sizeof *bk->basis);
    if (!bk->basis) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    const double C0[3] = {0, 0, 0};
    for (size_t i = 0; i < m; i++) deap_yeoh_stress(rec->mode, C0, bk->l[i], bk->basis + 3 * i, NULL);
  }
  return DEAP_OK;
}

/* The rows of one record as the fit sees them. compress: a purely hyperelastic problem (K = 0)
 * is linear in C and is kept only as QR factors (the solver sees LINEAR_ROWS rows); without it
 * the rows and their Yeoh basis are stored (deap_fit_yeoh_linear). */
static int problem_build(const deap_record *const *recs, deap__folded *folded, size_t n_recs,
                         const deap_fit_options *opt, int K, int compress, problem *pb,
                         deap_error *err) {
  memset(pb, 0, sizeof *pb);
  if (n_recs == 0) return DEAP_FAIL(err, DEAP_EINVAL, "no input records");
  if (opt->max_rows_per_file > 0 && opt->max_rows_per_file < DEAP_MIN_ROWS_PER_FILE)
    return DEAP_FAIL(err, DEAP_EINVAL,
                     "max_rows_per_file = %zu cannot be honoured: the row selection keeps the first "
                     "row, the peak and rows after it, so the smallest cap is %d (0 keeps every row)",
                     opt->max_rows_per_file, DEAP_MIN_ROWS_PER_FILE);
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
    deap__rowqr_init(pb->lin, LINEAR_COLS);
  }
  const deap_branch branch =
      opt->branch == DEAP_BRANCH_AUTO ? (pb->qlv ? DEAP_BRANCH_ALL : DEAP_BRANCH_LOADING) : opt->branch;
  int weighted = opt->weighting == DEAP_WEIGHT_RANGE || (opt->weighting == DEAP_WEIGHT_AUTO && n_recs > 1);
  int n_step = 0;
  for (size_t b = 0; b < n_recs; b++) {
    block *bk = &pb->blocks[b];
    int rc = load_block(pb, bk, recs[b], folded ? &folded[b] : NULL, opt, branch, weighted, err);
    if (rc) return rc;
    bk->res_offset = pb->n_res;
    pb->n_res += bk->n_res;
    if (bk->n_hist > pb->max_hist) pb->max_hist = bk->n_hist;
    if (bk->step) n_step++;
  }
  pb->has_step = n_step > 0;
  pb->slack = opt->slack;
  pb->formulation = opt->formulation;
  pb->n_p = (size_t)((pb->use_C ? 3 : 0) + 2 * K + n_step);
  if (pb->n_p > MAX_P) return DEAP_FAIL(err, DEAP_EINVAL, "too many parameters (%zu)", pb->n_p);
  int next = (pb->use_C ? 3 : 0) + 2 * K;
  for (size_t b = 0; b < n_recs; b++)
    if (pb->blocks[b].step) pb->blocks[b].sigma_index = next++;
  if (pb->n_res <= pb->n_p) {
    /* which file gave how many rows, and why fewer than it holds (the loading branch ends at
     * the peak stretch: a constant or falling stretch leaves one row) */
    char files[512] = "";
    size_t used = 0;
    for (size_t b = 0; b < n_recs && used + 1 < sizeof files; b++) {
      const block *bk = &pb->blocks[b];
      const int cut = !bk->step && branch == DEAP_BRANCH_LOADING && bk->n_avail < bk->rec->n;
      const int w = snprintf(files + used, sizeof files - used, "%s%s: %zu of %zu rows%s",
                             b ? "; " : " (", bk->rec->path ? bk->rec->path : "?", bk->n_res,
                             bk->rec->n, cut ? ", the loading branch up to the peak stretch (the "
                             "stretch never rises after it)" : "");
      if (w > 0) used += (size_t)w;
    }
    if (used > 0 && used + 1 < sizeof files) strcat(files, ")");
    return DEAP_FAIL(err, DEAP_EDATA,
                     "%zu data rows for %zu parameters: a fit needs more rows than parameters%s%s",
                     pb->n_res, pb->n_p, files,
                     opt->max_rows_per_file > 0 ? " (a row cap max_rows_per_file applies)" : "");
  }
  double wy2 = 0; /* sum (w y)^2 */
  for (size_t b = 0; b < n_recs; b++) {
    const block *bk = &pb->blocks[b];
    wy2 += bk->weight * bk->weight * (bk->m2 + (double)bk->n_res * bk->ymean * bk->ymean);
  }
  if (pb->linear)
    for (size_t b = 0; b < n_recs; b++) deap__rowqr_merge(pb->lin, pb->blocks[b].qr, pb->blocks[b].weight);
  pb->res_scale = wy2 > 0 ? 1.0 / sqrt(wy2 / (double)pb->n_res) : 1.0;
  /* tau window: the union of what the records resolve */
  if (K > 0) {
    double lo = INFINITY, hi = 0;
    for (size_t b = 0; b < n_recs; b++) {
      double a, z;
      deap__prony_window(recs[b], &a, &z);
      if (a < lo) lo = a;
      if (z > hi) hi = z;
    }
    if (!(lo > 0) || !(hi > lo * 1.01))
      return DEAP_FAIL(err, DEAP_EDATA,
                       "the data resolve no relaxation time (window %.3g s to %.3g s)", lo, hi);
    pb->ln_lo = log(lo);
    pb->ln_hi = log(hi);
  }
  if (pb->qlv) { /* the factor (or the dense Jacobian) and the per-record QLV scratch */
    pb->stream = opt->lsq.jacobian == DEAP_JAC_ANALYTIC;
    pb->fac = malloc(sizeof *pb->fac);
    pb->Jphys = pb->stream ? NULL : malloc(pb->n_res * pb->n_p * sizeof *pb->Jphys);
    pb->Pblk = malloc(pb->max_hist * sizeof *pb->Pblk);
    pb->Jblk = malloc(pb->max_hist * (size_t)(3 + 2 * K) * sizeof *pb->Jblk);
    if (!pb->fac || (!pb->stream && !pb->Jphys) || !pb->Pblk || !pb->Jblk)
      return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  return DEAP_OK;
}

int deap__problem_build(const deap_record *const *recs, size_t n_recs, const deap_fit_options *opt,
                        int K, int compress, problem *pb, deap_error *err) {
  return problem_build(recs, NULL, n_recs, opt, K, compress, pb, err);
}

int deap__problem_build_folded(const deap_record *const *shells, deap__folded *folded,
                               size_t n_recs, const deap_fit_options *opt, problem *pb,
                               deap_error *err) {
  return problem_build(shells, folded, n_recs, opt, 0, 1, pb, err);
}
