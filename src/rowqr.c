/* Streaming Householder QR of [A | y] (see rowqr.h). */
#include "rowqr.h"
#include "internal.h"

#include <math.h>
#include <string.h>

int deap__rowqr_init(deap_rowqr *q, size_t cols) {
  if (cols < 2 || cols > DEAP_ROWQR_MAX_COLS) return DEAP_EINVAL;
  q->cols = cols;
  q->fill = 0;
  q->rows = 0;
  memset(q->R, 0, sizeof q->R);
  return DEAP_OK;
}

/* Two adjacent rows at a time in one 128-bit register (SSE2 on x86-64, NEON on arm64) through
 * GCC/Clang vector extensions, so the kernel is packed at -O2 as well as -O3 (GCC vectorises the
 * plain loops only at -O3, and never the dot products without -ffast-math); a struct of two
 * doubles elsewhere. Both do the same operations in the same order, so results are identical. */
#if defined(__GNUC__)
/* the column loops have constant trip counts: unroll them fully at -O2 too */
#define UNROLL _Pragma("GCC unroll 8")
typedef double v2 __attribute__((vector_size(16)));
static inline v2 v2_load(const double *p) { v2 v; memcpy(&v, p, sizeof v); return v; }
static inline void v2_store(double *p, v2 v) { memcpy(p, &v, sizeof v); }
static inline v2 v2_zero(void) { return (v2){0.0, 0.0}; }
static inline v2 v2_muladd(v2 acc, v2 a, v2 b) { return acc + a * b; }
static inline v2 v2_mulsub(v2 y, double f, v2 x) { return y - (v2){f, f} * x; }
static inline double v2_lane(v2 v, int k) { return v[k]; }
#else
#define UNROLL
typedef struct { double e[2]; } v2;
static inline v2 v2_load(const double *p) { return (v2){{p[0], p[1]}}; }
static inline void v2_store(double *p, v2 v) { p[0] = v.e[0], p[1] = v.e[1]; }
static inline v2 v2_zero(void) { return (v2){{0.0, 0.0}}; }
static inline v2 v2_muladd(v2 acc, v2 a, v2 b) {
  return (v2){{acc.e[0] + a.e[0] * b.e[0], acc.e[1] + a.e[1] * b.e[1]}};
}
static inline v2 v2_mulsub(v2 y, double f, v2 x) { return (v2){{y.e[0] - f * x.e[0], y.e[1] - f * x.e[1]}}; }
static inline double v2_lane(v2 v, int k) { return v.e[k]; }
#endif

/* One Householder reflection for column k acts on row k of R and the m pending rows, and zeroes
 * column k of the pending rows (LAPACK's dlarfg convention: beta = -sign(alpha) ||[alpha; x]||,
 * v = [1; x / (alpha - beta)], tau = (beta - alpha) / beta). Rows of R below k have a zero in
 * column k, so they need not take part: R stays upper triangular. The last column is the
 * right-hand side; only its norm is kept (rho).
 * Two passes over the chunk: every dot product x . column j in one (four interleaved partial
 * sums per column, rows i mod 4, so the additions form independent chains), then every column
 * update in one. Always inlined with constant k and nc (see deap__rowqr_flush), so the column
 * loops unroll and the partial sums stay in registers. */
static DEAP_ALWAYS_INLINE void reflect(deap_rowqr *q, const size_t k, const size_t nc, const size_t m) {
  const double *x = q->buf[k];
  v2 a[DEAP_ROWQR_MAX_COLS], b[DEAP_ROWQR_MAX_COLS]; /* rows i, i+1 and i+2, i+3 */
  UNROLL for (size_t j = k; j < nc; j++) a[j] = b[j] = v2_zero();
  size_t i = 0;
  for (; i + 4 <= m; i += 4) {
    const v2 x0 = v2_load(x + i), x1 = v2_load(x + i + 2);
    UNROLL for (size_t j = k; j < nc; j++) {
      a[j] = v2_muladd(a[j], x0, v2_load(q->buf[j] + i));
      b[j] = v2_muladd(b[j], x1, v2_load(q->buf[j] + i + 2));
    }
  }
  double dot[DEAP_ROWQR_MAX_COLS];
  for (size_t j = k; j < nc; j++) {
    double t = v2_lane(a[j], 0);
    for (size_t r = i; r < m; r++) t += x[r] * q->buf[j][r]; /* the last m mod 4 rows */
    dot[j] = (t + v2_lane(a[j], 1)) + (v2_lane(b[j], 0) + v2_lane(b[j], 1));
  }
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
  for (i = 0; i + 2 <= m; i += 2) {
    const v2 xi = v2_load(x + i);
    UNROLL for (size_t j = k + 1; j < nc; j++) v2_store(q->buf[j] + i, v2_mulsub(v2_load(q->buf[j] + i), f[j], xi));
  }
  for (; i < m; i++)
    for (size_t j = k + 1; j < nc; j++) q->buf[j][i] -= f[j] * x[i];
}

void deap__rowqr_flush(deap_rowqr *q) {
  const size_t m = q->fill, nc = q->cols;
  if (m == 0) return;
  /* one copy of the kernel per common column count (the column loops then have constant
   * bounds): 4 for the Yeoh fit, 5 to 17 for the Prony start and the streamed QLV fits of up to
   * 7 terms (K + 2 and 3 + 2K + 1 columns) */
#define FLUSH_NC(NC) \
  case NC:                                                  \
    for (size_t k = 0; k < NC; k++) reflect(q, k, NC, m); \
    break;
  switch (nc) {
    FLUSH_NC(4) FLUSH_NC(5) FLUSH_NC(6) FLUSH_NC(7) FLUSH_NC(8) FLUSH_NC(9) FLUSH_NC(10)
    FLUSH_NC(11) FLUSH_NC(12) FLUSH_NC(13) FLUSH_NC(14) FLUSH_NC(15) FLUSH_NC(16) FLUSH_NC(17)
  default:
    for (size_t k = 0; k < nc; k++) reflect(q, k, nc, m);
  }
#undef FLUSH_NC
  q->rows += m;
  q->fill = 0;
}

void deap__rowqr_push(deap_rowqr *q, const double *row) {
  for (size_t j = 0; j < q->cols; j++) q->buf[j][q->fill] = row[j];
  if (++q->fill == DEAP_ROWQR_CHUNK) deap__rowqr_flush(q);
}

int deap__rowqr_merge(deap_rowqr *q, deap_rowqr *other, double scale) {
  if (q->cols != other->cols) return DEAP_EINVAL;
  deap__rowqr_flush(q);
  deap__rowqr_flush(other);
  const size_t nc = q->cols, folded = q->rows;
  double row[DEAP_ROWQR_MAX_COLS];
  for (size_t k = 0; k < nc; k++) {
    for (size_t j = 0; j < nc; j++) row[j] = scale * other->R[k][j];
    deap__rowqr_push(q, row);
  }
  deap__rowqr_flush(q);
  /* the merged rows stand for the other factor's rows, not for nc new ones */
  q->rows = folded + other->rows;
  return DEAP_OK;
}

double deap__rowqr_ss(const deap_rowqr *q, const double *c) {
  const size_t p = q->cols - 1;
  double ss = 0.0;
  for (size_t k = 0; k < q->cols; k++) {
    double e = -q->R[k][p];
    for (size_t j = k; j < p; j++) e += q->R[k][j] * c[j];
    ss += e * e;
  }
  return ss;
}
