/* Streaming Householder QR of [A | y] (see rowqr.h). */
#include "rowqr.h"
#include "internal.h"

#include <math.h>
#include <string.h>

void deap_rowqr_init(deap_rowqr *q, size_t cols) {
  q->cols = cols < 2 ? 2 : cols > DEAP_ROWQR_MAX_COLS ? DEAP_ROWQR_MAX_COLS : cols;
  q->fill = 0;
  q->rows = 0;
  memset(q->R, 0, sizeof q->R);
}

/* One Householder reflection for column k acts on row k of R and the m pending rows, and zeroes
 * column k of the pending rows (LAPACK's dlarfg convention: beta = -sign(alpha) ||[alpha; x]||,
 * v = [1; x / (alpha - beta)], tau = (beta - alpha) / beta). Rows of R below k have a zero in
 * column k, so they need not take part: R stays upper triangular. The last column is the
 * right-hand side; only its norm is kept (rho).
 * Two passes over the chunk: every dot product x . column j in one (two rows per step, so that
 * the partial sums form independent chains), then every column update in one. static inline
 * (always inlined) with constant k and nc (see deap_rowqr_flush) lets the compiler unroll the column loops and
 * keep the partial sums in registers. */
static DEAP_ALWAYS_INLINE void reflect(deap_rowqr *q, const size_t k, const size_t nc, const size_t m) {
  const double *x = q->buf[k];
  /* d[j][.]: four interleaved partial sums of x . column j (adjacent rows in adjacent lanes, the
   * pattern the compiler's SLP vectoriser turns into packed multiply-adds) */
  double d[DEAP_ROWQR_MAX_COLS][4] = {{0}};
  size_t i = 0;
  for (; i + 4 <= m; i += 4)
    for (size_t j = k; j < nc; j++) {
      d[j][0] += x[i] * q->buf[j][i];
      d[j][1] += x[i + 1] * q->buf[j][i + 1];
      d[j][2] += x[i + 2] * q->buf[j][i + 2];
      d[j][3] += x[i + 3] * q->buf[j][i + 3];
    }
  for (; i < m; i++)
    for (size_t j = k; j < nc; j++) d[j][0] += x[i] * q->buf[j][i];
  double dot[DEAP_ROWQR_MAX_COLS];
  for (size_t j = k; j < nc; j++) dot[j] = (d[j][0] + d[j][1]) + (d[j][2] + d[j][3]);
  const double s = dot[k];
  if (s == 0.0) return; /* nothing to eliminate in this column */
  const double alpha = q->R[k][k];
  const double nrm = sqrt(alpha * alpha + s);
  if (k == nc - 1) {
    q->R[k][k] = nrm;
    return;
  }
  const double beta = alpha >= 0.0 ? -nrm : nrm;
  const double u0 = alpha - beta; /* |u0| >= nrm > 0 */
  const double tau = -u0 / beta;  /* in [1, 2] */
  double f[DEAP_ROWQR_MAX_COLS];
  for (size_t j = k + 1; j < nc; j++) {
    const double td = tau * (q->R[k][j] + dot[j] / u0);
    q->R[k][j] -= td;
    f[j] = td / u0;
  }
  q->R[k][k] = beta;
  for (i = 0; i < m; i++)
    for (size_t j = k + 1; j < nc; j++) q->buf[j][i] -= f[j] * x[i];
}

void deap_rowqr_flush(deap_rowqr *q) {
  const size_t m = q->fill, nc = q->cols;
  if (m == 0) return;
  if (nc == 4) { /* three regressors and y: the Yeoh fit */
    reflect(q, 0, 4, m);
    reflect(q, 1, 4, m);
    reflect(q, 2, 4, m);
    reflect(q, 3, 4, m);
  } else {
    for (size_t k = 0; k < nc; k++) reflect(q, k, nc, m);
  }
  q->rows += m;
  q->fill = 0;
}

void deap_rowqr_push(deap_rowqr *q, const double *row) {
  for (size_t j = 0; j < q->cols; j++) q->buf[j][q->fill] = row[j];
  if (++q->fill == DEAP_ROWQR_CHUNK) deap_rowqr_flush(q);
}

void deap_rowqr_merge(deap_rowqr *q, deap_rowqr *other, double scale) {
  deap_rowqr_flush(q);
  deap_rowqr_flush(other);
  const size_t nc = q->cols < other->cols ? q->cols : other->cols;
  double row[DEAP_ROWQR_MAX_COLS] = {0};
  for (size_t k = 0; k < nc; k++) {
    for (size_t j = 0; j < q->cols; j++) row[j] = j < nc ? scale * other->R[k][j] : 0.0;
    deap_rowqr_push(q, row);
  }
  deap_rowqr_flush(q);
  /* the merged rows stand for the other factor's rows, not for nc new ones */
  q->rows += other->rows - nc;
}

double deap_rowqr_ss(const deap_rowqr *q, const double *c) {
  const size_t p = q->cols - 1;
  double ss = 0.0;
  for (size_t k = 0; k < q->cols; k++) {
    double e = -q->R[k][p];
    for (size_t j = k; j < p; j++) e += q->R[k][j] * c[j];
    ss += e * e;
  }
  return ss;
}
