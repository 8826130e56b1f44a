/* Time-temperature superposition: the free shifts by overlap of neighbouring curves, then WLF
 * and Arrhenius fitted to the shifts (generalised least squares with their covariance). */
#include "dma_internal.h"
#include "deapfit/lsq.h"
#include "internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define POLY_MAX 4 /* coefficients of a cubic */

/* A curve of one temperature: log10 f and a cubic (in the centred and scaled log f) for
 * log10 E' and log10 E''. */
typedef struct curve {
  size_t n;
  const double *f, *es, *el;
  double xmin, xmax, xc, xs;
  int ncoef;
  double cs[POLY_MAX], cl[POLY_MAX];
  double vs, vl; /* variance of log10 E', log10 E'' about the polynomials (decades^2) */
} curve;

/* Least-squares polynomial of ncoef coefficients by the normal equations in the scaled
 * variable (|t| <= 1 keeps them well conditioned for a cubic). */
static void poly_fit(const curve *c, int which, double *coef) {
  double A[POLY_MAX][POLY_MAX + 1] = {{0}};
  const int m = c->ncoef;
  for (size_t i = 0; i < c->n; ++i) {
    const double t = (log10(c->f[i]) - c->xc) / c->xs;
    const double y = log10(which ? c->el[i] : c->es[i]);
    double p[POLY_MAX];
    p[0] = 1;
    for (int k = 1; k < m; ++k) p[k] = p[k - 1] * t;
    for (int a = 0; a < m; ++a) {
      for (int b = 0; b < m; ++b) A[a][b] += p[a] * p[b];
      A[a][m] += p[a] * y;
    }
  }
  for (int col = 0; col < m; ++col) { /* Gauss-Jordan, symmetric positive definite */
    for (int row = 0; row < m; ++row) {
      if (row == col) continue;
      const double q = A[row][col] / A[col][col];
      for (int k = col; k <= m; ++k) A[row][k] -= q * A[col][k];
    }
  }
  for (int k = 0; k < m; ++k) coef[k] = A[k][m] / A[k][k];
}

/* The polynomial and its derivative in x (log10 f). */
static double poly_eval(const curve *c, const double *coef, double x, double *dydx) {
  const double t = (x - c->xc) / c->xs;
  double y = 0, d = 0;
  for (int k = c->ncoef - 1; k >= 0; --k) {
    d = d * t + y;
    y = y * t + coef[k];
  }
  if (dydx) *dydx = d / c->xs;
  return y;
}

static void curve_init(curve *c, const deap_dma_sweep *s, size_t g) {
  const size_t a = s->group_start[g];
  c->n = s->group_start[g + 1] - a;
  c->f = s->frequency_hz + a, c->es = s->storage_pa + a, c->el = s->loss_pa + a;
  c->xmin = INFINITY, c->xmax = -INFINITY;
  for (size_t i = 0; i < c->n; ++i) {
    const double x = log10(c->f[i]);
    c->xmin = fmin(c->xmin, x), c->xmax = fmax(c->xmax, x);
  }
  c->xc = 0.5 * (c->xmin + c->xmax);
  c->xs = c->xmax > c->xmin ? 0.5 * (c->xmax - c->xmin) : 1;
  c->ncoef = c->n >= 6 ? 4 : 3; /* a cubic from 6 points on, a parabola below */
  poly_fit(c, 0, c->cs);
  poly_fit(c, 1, c->cl);
  double ss = 0, sl = 0;
  for (size_t i = 0; i < c->n; ++i) {
    const double x = log10(c->f[i]);
    const double rs = log10(c->es[i]) - poly_eval(c, c->cs, x, NULL);
    const double rl = log10(c->el[i]) - poly_eval(c, c->cl, x, NULL);
    ss += rs * rs, sl += rl * rl;
  }
  /* floor: 1e-4 decades (0.02 %), below any DMA's repeatability, keeps the weights finite */
  const double dof = c->n > (size_t)c->ncoef ? (double)(c->n - (size_t)c->ncoef) : 1;
  c->vs = fmax(ss / dof, 1e-8), c->vl = fmax(sl / dof, 1e-8);
}

/* Mismatch of b shifted by s onto a: b's points at log f + s against a's polynomials and a's
 * points at log f - s against b's, where inside the other curve's range, each modulus weighted
 * by the inverse of its scatter about the two curves' polynomials (so a flat, smooth E' counts
 * as much as a noisy E'' with an instrument resonance at its top frequency). Returns the mean
 * weighted square (INFINITY with fewer than min_pts points in the overlap); *npts the points compared;
 * jj (may be NULL) the sum of squared derivatives of the residuals with respect to s. */
static double mismatch(const curve *a, const curve *b, double s, size_t min_pts, size_t *npts,
                       double *jj, double *rms) {
  double ss = 0, dd = 0, uu = 0;
  size_t m = 0;
  const double ws = 2 / (a->vs + b->vs), wl = 2 / (a->vl + b->vl);
  for (int side = 0; side < 2; ++side) {
    const curve *pts = side ? a : b, *ref = side ? b : a;
    const double sh = side ? -s : s, sign = side ? 1 : -1;
    for (size_t i = 0; i < pts->n; ++i) {
      const double x = log10(pts->f[i]) + sh;
      if (x < ref->xmin || x > ref->xmax) continue;
      double d1, d2;
      const double r1 = log10(pts->es[i]) - poly_eval(ref, ref->cs, x, &d1);
      const double r2 = log10(pts->el[i]) - poly_eval(ref, ref->cl, x, &d2);
      ss += ws * r1 * r1 + wl * r2 * r2;
      uu += r1 * r1 + r2 * r2;
      dd += ws * (sign * d1) * (sign * d1) + wl * (sign * d2) * (sign * d2);
      ++m;
    }
  }
  *npts = m;
  if (jj) *jj = dd;
  if (rms) *rms = m ? sqrt(uu / (2.0 * (double)m)) : INFINITY;
  return m >= min_pts ? ss / (double)m : INFINITY;
}

/* Mismatch of the polynomials: the mean over the overlap [max(a.min, b.min + s), min(a.max,
 * b.max + s)] of the weighted squared difference of a's and b's (shifted by s) log E' and
 * log E''. Continuous in s (a sum over the points jumps where a point enters the overlap, and
 * on a common frequency grid many enter at once); exact by 4-point Gauss-Legendre, the
 * difference of two cubics squared being of degree 6. INFINITY when the overlap is shorter
 * than min_len decades. */
static double mismatch_area(const curve *a, const curve *b, double s, double min_len) {
  const double lo = fmax(a->xmin, b->xmin + s), hi = fmin(a->xmax, b->xmax + s);
  if (!(hi - lo >= min_len)) return INFINITY;
  static const double gx[4] = {-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                               0.8611363115940526},
                      gw[4] = {0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                               0.3478548451374538};
  const double ws = 2 / (a->vs + b->vs), wl = 2 / (a->vl + b->vl);
  double acc = 0;
  for (int q = 0; q < 4; ++q) {
    const double x = 0.5 * (lo + hi) + 0.5 * (hi - lo) * gx[q];
    const double ds = poly_eval(a, a->cs, x, NULL) - poly_eval(b, b->cs, x - s, NULL);
    const double dl = poly_eval(a, a->cl, x, NULL) - poly_eval(b, b->cl, x - s, NULL);
    acc += gw[q] * (ws * ds * ds + wl * dl * dl);
  }
  return 0.5 * acc; /* the mean: the weights sum to 2 over the interval */
}

/* The shift of b onto a (log10 aT(b) - log10 aT(a)) and its variance: a scan at 0.005 decade
 * steps over every shift with an overlap of a quarter of the shorter curve's range, then
 * golden-section search around the best; the variance by Gauss-Newton on the points in the
 * overlap at the optimum. */
static int pair_shift(const curve *a, const curve *b, double *shift, double *var, double *rms) {
  const double lo = a->xmin - b->xmax, hi = a->xmax - b->xmin, step = 0.005;
  const double min_len = 0.25 * fmin(a->xmax - a->xmin, b->xmax - b->xmin);
  double best = INFINITY, s_best = NAN;
  for (double s = lo; s <= hi + 1e-12; s += step) {
    const double v = mismatch_area(a, b, s, min_len);
    if (v < best) best = v, s_best = s;
  }
  if (!isfinite(best)) return 1;
  const double gr = 0.5 * (sqrt(5.0) - 1);
  double x0 = s_best - step, x1 = s_best + step;
  double c = x1 - gr * (x1 - x0), d = x0 + gr * (x1 - x0);
  double fc = mismatch_area(a, b, c, min_len), fd = mismatch_area(a, b, d, min_len);
  for (int it = 0; it < 60; ++it) {
    if (fc < fd)
      x1 = d, d = c, fd = fc, c = x1 - gr * (x1 - x0), fc = mismatch_area(a, b, c, min_len);
    else x0 = c, c = d, fc = fd, d = x0 + gr * (x1 - x0), fd = mismatch_area(a, b, d, min_len);
  }
  double s_opt = 0.5 * (x0 + x1);
  if (!(mismatch_area(a, b, s_opt, min_len) <= best)) s_opt = s_best;
  size_t m;
  double jj;
  const double v_opt = mismatch(a, b, s_opt, 1, &m, &jj, rms);
  /* residual variance of the 2 m weighted residuals (E' and E'') with one parameter */
  const double sigma2 = isfinite(v_opt) && m > 0 ? v_opt * (double)m / (double)(2 * m - 1) : 1;
  *shift = s_opt;
  *var = jj > 0 ? sigma2 / jj : INFINITY;
  return 0;
}

int deap__dma_overlap_shifts(const deap_dma_sweep *s, const size_t *order, deap_dma_result *out,
                             double *cov, deap_error *err) {
  const size_t n = out->n_temps, ref = out->reference_index;
  double pair[DEAP_DMA_MAX_TEMPS], pvar[DEAP_DMA_MAX_TEMPS];
  char poor[512] = "";
  size_t plen = 0;
  for (size_t i = 0; i + 1 < n; ++i) {
    curve a, b;
    curve_init(&a, s, order[i]);
    curve_init(&b, s, order[i + 1]);
    double rms;
    if (pair_shift(&a, &b, &pair[i], &pvar[i], &rms)) {
      const long line = s->line[s->group_start[order[i + 1]]];
      return deap__fail(err, DEAP_EDATA, s->path, line, 0, NULL,
                        "the curves at %g C and %g C do not overlap in log E' and log E'' "
                        "by a shift of log f (an overlap of a quarter of their range needed)",
                        out->temperature_c[i], out->temperature_c[i + 1]);
    }
    /* 0.05 decades = 12 %: far above a DMA's scatter, so the curves do not superpose (a
     * vertical shift, a transition between them, an instrument artefact) */
    if (rms > 0.05 && plen + 48 < sizeof poor)
      plen +=
          (size_t)snprintf(poor + plen, sizeof poor - plen, "%s%.4g/%.4g C (%.2g)",
                           plen ? ", " : "", out->temperature_c[i], out->temperature_c[i + 1], rms);
  }
  if (plen) {
    const size_t len = strlen(out->warnings);
    snprintf(out->warnings + len, sizeof out->warnings - len,
             "%sneighbouring curves superpose poorly (RMS decades of log E', log E'' in their "
             "overlap): %s",
             len ? "; " : "", poor);
  }
  out->overlap_log10_aT[ref] = 0, out->overlap_log10_aT_se[ref] = 0;
  double var[DEAP_DMA_MAX_TEMPS];
  var[ref] = 0;
  for (size_t i = ref + 1; i < n; ++i)
    out->overlap_log10_aT[i] = out->overlap_log10_aT[i - 1] + pair[i - 1],
    var[i] = var[i - 1] + pvar[i - 1];
  for (size_t i = ref; i-- > 0;)
    out->overlap_log10_aT[i] = out->overlap_log10_aT[i + 1] - pair[i],
    var[i] = var[i + 1] + pvar[i];
  for (size_t i = 0; i < n; ++i) {
    out->overlap_log10_aT_se[i] = sqrt(var[i]);
    for (size_t j = 0; j < n; ++j) {
      const int same_side = (i > ref && j > ref) || (i < ref && j < ref);
      const size_t near = i > ref ? (i < j ? i : j) : (i > j ? i : j); /* nearer the reference */
      cov[i * n + j] = same_side || i == j ? var[near] : 0;
    }
  }
  return 0;
}

/* ---------------------------------------------------------------- WLF and Arrhenius */

/* Whitened residuals L^-1 (y - m) with cov = L L^T over the non-reference temperatures. */
typedef struct gls {
  size_t m;
  double d[DEAP_DMA_MAX_TEMPS]; /* T - Tref, K */
  double y[DEAP_DMA_MAX_TEMPS]; /* log10 aT */
  double L[DEAP_DMA_MAX_TEMPS * DEAP_DMA_MAX_TEMPS];
  double c2_min; /* K: max(Tref - T), the lowest C2 without a pole in the range */
} gls;

static void whiten(const gls *g, double *v) { /* v <- L^-1 v, forward substitution */
  for (size_t i = 0; i < g->m; ++i) {
    double acc = v[i];
    for (size_t k = 0; k < i; ++k) acc -= g->L[i * g->m + k] * v[k];
    v[i] = acc / g->L[i * g->m + i];
  }
}

/* WLF in x = (C1, u) with C2 = c2_min + exp(u): C2 stays above c2_min = max(Tref - T) over the
 * temperatures, so C2 + T - Tref never crosses the pole inside the tested range. */
static double wlf_c2(const gls *g, double u) { return g->c2_min + exp(u); }

static int wlf_jac(const double *x, double *r, double *J, void *user) {
  const gls *g = user;
  double j1[DEAP_DMA_MAX_TEMPS], j2[DEAP_DMA_MAX_TEMPS], rr[DEAP_DMA_MAX_TEMPS];
  const double c2 = wlf_c2(g, x[1]);
  for (size_t i = 0; i < g->m; ++i) {
    const double den = c2 + g->d[i];
    rr[i] = -x[0] * g->d[i] / den - g->y[i];
    j1[i] = -g->d[i] / den;
    j2[i] = x[0] * g->d[i] / (den * den) * exp(x[1]);
  }
  whiten(g, rr), whiten(g, j1), whiten(g, j2);
  for (size_t i = 0; i < g->m; ++i) {
    if (r) r[i] = rr[i];
    if (J) J[2 * i] = j1[i], J[2 * i + 1] = j2[i];
  }
  return 0;
}

static int wlf_res(const double *x, double *r, void *user) { return wlf_jac(x, r, NULL, user); }

/* Start: C2 - c2_min on a log grid from 0.1 K to 1e5 K, C1 by linear generalised least squares
 * at each; the best pair. */
static void wlf_start(const gls *g, double x[2]) {
  double best = INFINITY;
  x[0] = 17.44, x[1] = log(51.6); /* Williams, Landel, Ferry (1955), if nothing better */
  for (int q = 0; q <= 120; ++q) {
    const double u = log(0.1) + q * (log(1e5) - log(0.1)) / 120, c2 = wlf_c2(g, u);
    double h[DEAP_DMA_MAX_TEMPS], y[DEAP_DMA_MAX_TEMPS];
    for (size_t i = 0; i < g->m; ++i) h[i] = -g->d[i] / (c2 + g->d[i]), y[i] = g->y[i];
    whiten(g, h), whiten(g, y);
    double hh = 0, hy = 0, yy = 0;
    for (size_t i = 0; i < g->m; ++i) hh += h[i] * h[i], hy += h[i] * y[i], yy += y[i] * y[i];
    const double c1 = hy / hh, chi2 = yy - c1 * hy;
    if (chi2 < best) best = chi2, x[0] = c1, x[1] = u;
  }
}

/* Cholesky of the shifts' covariance without the reference row; returns 1 if not positive. */
static int gls_init(gls *g, const deap_dma_result *out, const double *cov) {
  const size_t n = out->n_temps, ref = out->reference_index;
  size_t idx[DEAP_DMA_MAX_TEMPS];
  g->m = 0;
  for (size_t i = 0; i < n; ++i)
    if (i != ref) {
      idx[g->m] = i;
      g->d[g->m] = out->temperature_c[i] - out->reference_c;
      g->y[g->m++] = out->log10_aT[i];
    }
  const size_t m = g->m;
  g->c2_min = 0;
  for (size_t i = 0; i < m; ++i) g->c2_min = fmax(g->c2_min, -g->d[i]);
  for (size_t i = 0; i < m; ++i)
    for (size_t j = 0; j <= i; ++j) {
      double acc = cov[idx[i] * n + idx[j]];
      for (size_t k = 0; k < j; ++k) acc -= g->L[i * m + k] * g->L[j * m + k];
      if (i == j) {
        if (!(acc > 0)) return 1;
        g->L[i * m + i] = sqrt(acc);
      } else {
        g->L[i * m + j] = acc / g->L[j * m + j];
      }
    }
  return 0;
}

static void shift_rms(deap_dma_result *out) {
  double sw = 0, sa = 0;
  for (size_t i = 0; i < out->n_temps; ++i) {
    const double w = out->log10_aT[i] - deap_dma_wlf(out, out->temperature_c[i]);
    const double a = out->log10_aT[i] - deap_dma_arrhenius(out, out->temperature_c[i]);
    sw += w * w, sa += a * a;
  }
  out->wlf_rms = sqrt(sw / (double)out->n_temps);
  out->arrhenius_rms = sqrt(sa / (double)out->n_temps);
}

static void arrhenius(deap_dma_result *out, const gls *g) {
  const double tref = out->reference_c + DEAP_ZERO_CELSIUS_K;
  double x[DEAP_DMA_MAX_TEMPS], y[DEAP_DMA_MAX_TEMPS];
  for (size_t i = 0; i < g->m; ++i) {
    const double t = out->reference_c + g->d[i] + DEAP_ZERO_CELSIUS_K;
    x[i] = (1 / t - 1 / tref) / (DEAP_GAS_CONSTANT * log(10.0));
    y[i] = g->y[i];
  }
  whiten(g, x), whiten(g, y);
  double xx = 0, xy = 0;
  for (size_t i = 0; i < g->m; ++i) xx += x[i] * x[i], xy += x[i] * y[i];
  const double ea = xy / xx;
  double chi2 = 0;
  for (size_t i = 0; i < g->m; ++i) chi2 += (y[i] - ea * x[i]) * (y[i] - ea * x[i]);
  const double dof = g->m > 1 ? (double)(g->m - 1) : 1;
  out->arrhenius_Ea = ea;
  out->arrhenius_chi2_dof = chi2 / dof;
  out->arrhenius_Ea_se = sqrt(fmax(1.0, chi2 / dof) / xx);
}

int deap__dma_shift_functions(deap_dma_result *out, const double *cov, deap_error *err) {
  out->wlf_C1 = out->wlf_C2 = out->wlf_C1_se = out->wlf_C2_se = NAN;
  out->arrhenius_Ea = out->arrhenius_Ea_se = NAN;
  out->wlf_rms = out->arrhenius_rms = out->wlf_chi2_dof = out->arrhenius_chi2_dof = NAN;
  if (out->n_temps < 2) return 0;
  gls *g = malloc(sizeof *g);
  if (!g) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (gls_init(g, out, cov)) {
    free(g);
    return DEAP_FAIL(err, DEAP_ESOLVER, "the shifts' covariance is not positive definite");
  }
  arrhenius(out, g);
  double x[2];
  wlf_start(g, x);
  int rc = 0;
  if (g->m >= 2) {
    double cv[4];
    deap_lsq_options lo = deap_lsq_default_options();
    lo.covariance = cv, lo.covariance_len = 4;
    deap_lsq_problem pb = {.n_residuals = g->m,
                           .n_params = 2,
                           .residual = wlf_res,
                           .jacobian = wlf_jac,
                           .user_data = g};
    deap_lsq_summary sum;
    rc = deap_lsq_solve("lm", &pb, &lo, x, &sum, err);
    if (!rc) {
      const double dof = g->m > 2 ? (double)(g->m - 2) : 1;
      const double chi2 = 2 * sum.final_cost / dof, sc = fmax(1.0, chi2);
      out->wlf_C1 = x[0], out->wlf_C2 = wlf_c2(g, x[1]), out->wlf_chi2_dof = chi2;
      if (sum.covariance_ok) /* C2 - c2_min = exp(u): se(C2) = exp(u) se(u) */
        out->wlf_C1_se = sqrt(sc * cv[0]), out->wlf_C2_se = exp(x[1]) * sqrt(sc * cv[3]);
      if (out->wlf_C2 > 1e4) {
        const size_t len = strlen(out->warnings);
        snprintf(out->warnings + len, sizeof out->warnings - len,
                 "%sWLF runs to its straight-line limit (C1, C2 -> infinity, C1/C2 = %.3g /K): "
                 "the shifts bend the other way",
                 len ? "; " : "", out->wlf_C1 / out->wlf_C2);
      }
      if (chi2 > 4) {
        const size_t len = strlen(out->warnings);
        snprintf(out->warnings + len, sizeof out->warnings - len,
                 "%sthe shifts do not follow WLF within their errors (chi2/dof %.3g): the "
                 "intervals of C1, C2 are scaled by sqrt(chi2/dof)",
                 len ? "; " : "", chi2);
      }
    }
  }
  free(g);
  if (!rc) shift_rms(out);
  return rc;
}

double deap_dma_wlf(const deap_dma_result *r, double temperature_c) {
  const double d = temperature_c - r->reference_c;
  return -r->wlf_C1 * d / (r->wlf_C2 + d);
}

double deap_dma_arrhenius(const deap_dma_result *r, double temperature_c) {
  const double t = temperature_c + DEAP_ZERO_CELSIUS_K, tref = r->reference_c + DEAP_ZERO_CELSIUS_K;
  return r->arrhenius_Ea / (DEAP_GAS_CONSTANT * log(10.0)) * (1 / t - 1 / tref);
}
