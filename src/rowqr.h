/* Streaming Householder QR of a tall matrix [A | y], fed a chunk of rows at a time (internal).
 *
 * A linear least-squares problem min ||A c - y|| with n >> p rows has the same solution, cost
 * and normal matrix as the (p + 1)-row problem min ||R c - z||^2 + rho^2, where
 *   Q^T [A | y] = [R z; 0 rho; 0 0]
 * is the QR factorisation of the augmented matrix. This module computes R, z and rho in one
 * pass over the rows, without storing them: rows are collected in a small column-major chunk,
 * and each full chunk is folded into the triangular factor by Householder reflections of the
 * stacked matrix [R_aug; chunk] (the "tall-skinny QR" update, as in LAPACK's xTPQRT and
 * Demmel, Grigori, Hoemmen & Langou, "Communication-optimal parallel and sequential QR and LU
 * factorizations", SIAM J. Sci. Comput. 34, 2012). Unlike the normal equations A^T A, this does
 * not square the condition number: the factor is as accurate as a Householder QR of A.
 *
 * Cost: 2 (p + 1)^2 flops per row and no allocation; the state is one struct the caller owns
 * (re-entrant, no globals). Accuracy: that of Householder QR; rho carries rounding of order
 * 30 eps ||y|| after 1e6 rows, so for exact (noise-free) data the residual it reports sits at
 * that floor rather than at the true minimum. */
#ifndef DEAPFIT_ROWQR_H
#define DEAPFIT_ROWQR_H

#include <stddef.h>

/* Columns (regressors plus the right-hand side) and rows per chunk. */
/* 41: a QLV fit's weighted [J | r] has up to DEAP_MAX_FIT_PARAMS (40) parameter columns
 * (params_internal.h) and the residual */
#define DEAP_ROWQR_MAX_COLS 41
#define DEAP_ROWQR_CHUNK 128

typedef struct deap_rowqr {
  size_t cols;  /* p + 1: the last column is the right-hand side y */
  size_t fill;  /* rows waiting in buf */
  size_t rows;  /* rows folded into R so far */
  /* Upper-triangular factor of the rows folded so far, row-major; R[p][p] = rho >= 0. */
  double R[DEAP_ROWQR_MAX_COLS][DEAP_ROWQR_MAX_COLS];
  /* Pending rows, column-major: buf[j][i] is column j of pending row i. */
  double buf[DEAP_ROWQR_MAX_COLS][DEAP_ROWQR_CHUNK];
} deap_rowqr;

/* Empty factor for `cols` columns. Returns 0, or DEAP_EINVAL unless
 * 2 <= cols <= DEAP_ROWQR_MAX_COLS. */
int deap__rowqr_init(deap_rowqr *q, size_t cols);

/* Fold the pending rows (buf[.][0..fill)) into R; fill becomes 0. */
void deap__rowqr_flush(deap_rowqr *q);

/* Append one row (cols values, the right-hand side last), folding a full chunk. */
void deap__rowqr_push(deap_rowqr *q, const double *row);

/* Fold the `cols` rows of another factor, each times `scale`, into q (both flushed first):
 * the factor of the two row sets stacked, the second one scaled. Returns 0, or DEAP_EINVAL
 * when the two have different column counts. */
int deap__rowqr_merge(deap_rowqr *q, deap_rowqr *other, double scale);

/* ||A c - y||^2 = ||R c - z||^2 + rho^2 for a flushed factor (c has cols - 1 entries). */
double deap__rowqr_ss(const deap_rowqr *q, const double *c);

#endif
