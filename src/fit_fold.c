/* The rows of a purely hyperelastic fit folded one at a time into a QR factor and stress
 * moments, and the stretch history's shape (fit_fold.h). */
#include "fit_internal.h"

#include <math.h>
#include <string.h>

void deap__fold_init(deap__fold *f, deap_mode mode) {
  deap__rowqr_init(&f->qr, DEAP_YEOH_N + 1);
  f->mode = mode;
  f->n = f->mean = f->m2 = 0;
  f->lo = INFINITY;
  f->hi = -INFINITY;
}

void deap__fold_flush(deap__fold *f) {
  deap_rowqr *q = &f->qr;
  const size_t c = q->fill;
  if (c == 0) return;
  const double *y = q->buf[DEAP_YEOH_N];
  deap_yeoh_basis(f->mode, f->l, c, q->buf[0], q->buf[1], q->buf[2]);
  double cmin, cmax, cmean, cm2;
  deap__chunk_moments(y, c, &cmin, &cmax, &cmean, &cm2);
  f->lo = cmin < f->lo ? cmin : f->lo;
  f->hi = cmax > f->hi ? cmax : f->hi;
  deap__merge_moments(&f->n, &f->mean, &f->m2, (double)c, cmean, cm2);
  deap__rowqr_flush(q);
}

void deap__fold_append(deap__fold *dst, deap__fold *src) {
  if (src->qr.rows == 0) {
    for (size_t i = 0; i < src->qr.fill; i++) deap__fold_push(dst, src->l[i], src->qr.buf[DEAP_YEOH_N][i]);
  } else {
    deap__fold_flush(dst);
    deap__fold_flush(src);
    deap__rowqr_merge(&dst->qr, &src->qr, 1.0);
    dst->lo = src->lo < dst->lo ? src->lo : dst->lo;
    dst->hi = src->hi > dst->hi ? src->hi : dst->hi;
    deap__merge_moments(&dst->n, &dst->mean, &dst->m2, src->n, src->mean, src->m2);
  }
  deap__fold_init(src, src->mode);
}

/* Two passes over the chunk (it is in cache), each with four partial sums so that the additions
 * do not wait on each other. */
void deap__chunk_moments(const double *y, size_t m, double *ymin, double *ymax, double *mean,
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

void deap__shape_init(deap__shape *s) {
  memset(s, 0, sizeof *s);
  s->peak = s->lo_all = s->lo_loading = NAN;
  s->t0 = s->t_end = s->t_peak = s->t_hold_end = NAN;
}

int deap__shape_row(deap__shape *s, double t, double stretch) {
  if (s->n == 0) s->t0 = t;
  s->t_end = t;
  const int first = s->n++ == 0;
  s->lo_all = first || stretch < s->lo_all ? stretch : s->lo_all;
  if (first || stretch > s->peak) {
    s->peak = stretch;
    s->peak_index = s->n - 1;
    s->lo_loading = s->lo_all;
    s->t_peak = s->t_hold_end = t;
    s->holding = 1;
    return 1;
  }
  if (s->holding && fabs(stretch - s->peak) <= 0.01 * (s->peak - s->lo_loading)) s->t_hold_end = t;
  else s->holding = 0;
  return 0;
}

void deap__shape_of_record(const deap_record *rec, deap__shape *s) {
  deap__shape_init(s);
  for (size_t i = 0; rec->stretch && i < rec->n; i++)
    deap__shape_row(s, rec->time ? rec->time[i] : NAN, rec->stretch[i]);
}
