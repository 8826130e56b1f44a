/* The Prony series of a DMA master curve: closed-form moduli, a start by NNLS on log-spaced
 * relaxation times, then least squares on log E' and log E'' (with the shifts, when refined);
 * the term count by AICc; and deap_dma_fit, which runs the steps. */
#include "dma_internal.h"
#include "deapfit/lsq.h"
#include "internal.h"
#include "prony.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void deap_prony_moduli(double e_inf, size_t n_terms, const double *e, const double *tau,
                       double omega, double *storage, double *loss) {
  double es = e_inf, el = 0;
  for (size_t k = 0; k < n_terms; ++k) {
    const double z = omega * tau[k], d = 1 + z * z;
    es += e[k] * z * z / d;
    el += e[k] * z / d;
  }
  if (storage) *storage = es;
  if (loss) *loss = el;
}

deap_dma_options deap_dma_default_options(void) {
  return (deap_dma_options){
      .reference_c = NAN, .prony_terms = 0, .max_terms = 16, .refine_shifts = 1};
}

/* The points of the master curve and the parameter layout
 * x = [ln E_inf, ln E_1, ln tau_1, ..., ln E_K, ln tau_K, log10 aT of each non-reference
 * temperature (refine only)]. */
typedef struct master {
  size_t n;            /* points */
  double *omega;       /* rad/s at the test temperature */
  double *ls, *ll;     /* ln E', ln E'' measured */
  int *slot;           /* the point's shift: x[1 + 2 K + slot], or -1 = fixed */
  double *fixed_shift; /* log10 aT of the point when fixed */
  int *temp;           /* the point's temperature (index in ascending order) */
  int K;
  size_t n_shift;
} master;

static int prony_jac(const double *x, double *r, double *J, void *user) {
  const master *m = user;
  const int K = m->K;
  const size_t np = 1 + 2 * (size_t)K + m->n_shift;
  const double einf = exp(x[0]);
  double e[DEAP_DMA_MAX_TERMS], tau[DEAP_DMA_MAX_TERMS];
  for (int k = 0; k < K; ++k) e[k] = exp(x[1 + 2 * k]), tau[k] = exp(x[2 + 2 * k]);
  for (size_t i = 0; i < m->n; ++i) {
    const size_t at = 1 + 2 * (size_t)K + (size_t)(m->slot[i] >= 0 ? m->slot[i] : 0);
    const double la = m->slot[i] >= 0 ? x[at] : m->fixed_shift[i];
    const double w = m->omega[i] * pow(10.0, la);
    double es = einf, el = 0, us[DEAP_DMA_MAX_TERMS], ul[DEAP_DMA_MAX_TERMS];
    double ts[DEAP_DMA_MAX_TERMS], tl[DEAP_DMA_MAX_TERMS];
    for (int k = 0; k < K; ++k) {
      const double z = w * tau[k], u = z * z / (1 + z * z), v = z / (1 + z * z);
      us[k] = e[k] * u, ul[k] = e[k] * v;
      ts[k] = e[k] * 2 * u * (1 - u), tl[k] = e[k] * v * (1 - 2 * u); /* d/d ln z */
      es += us[k], el += ul[k];
    }
    if (r) r[2 * i] = log(es) - m->ls[i], r[2 * i + 1] = log(el) - m->ll[i];
    if (!J) continue;
    double *js = J + 2 * i * np, *jl = js + np;
    memset(js, 0, 2 * np * sizeof *js);
    js[0] = einf / es;
    double dls = 0, dll = 0;
    for (int k = 0; k < K; ++k) {
      js[1 + 2 * k] = us[k] / es, js[2 + 2 * k] = ts[k] / es;
      jl[1 + 2 * k] = ul[k] / el, jl[2 + 2 * k] = tl[k] / el;
      dls += ts[k], dll += tl[k];
    }
    if (m->slot[i] >= 0) js[at] = log(10.0) * dls / es, jl[at] = log(10.0) * dll / el;
  }
  return 0;
}

static int prony_res(const double *x, double *r, void *user) { return prony_jac(x, r, NULL, user); }

/* Start for K terms: tau_k log-spaced over the window 1/omega, E by NNLS on the relative
 * residuals of E' and E'' at the overlap shifts. */
static int prony_start(const master *m, const double *shift0, double wmin, double wmax, int K,
                       double *x) {
  const size_t rows = 2 * m->n, cols = 1 + (size_t)K;
  double *A = malloc(rows * cols * sizeof *A), *b = malloc(rows * sizeof *b),
         c[1 + DEAP_DMA_MAX_TERMS];
  if (!A || !b) {
    free(A), free(b);
    return DEAP_ENOMEM;
  }
  double tau[DEAP_DMA_MAX_TERMS];
  for (int k = 0; k < K; ++k) {
    const double f = K > 1 ? (double)k / (K - 1) : 0.5;
    tau[k] = exp(-(log(wmax) + f * (log(wmin) - log(wmax))));
  }
  for (size_t i = 0; i < m->n; ++i) {
    const double w = m->omega[i] * pow(10.0, shift0[i]), es = exp(m->ls[i]), el = exp(m->ll[i]);
    double *as = A + 2 * i * cols, *al = as + cols;
    as[0] = 1 / es, al[0] = 0;
    for (int k = 0; k < K; ++k) {
      const double z = w * tau[k];
      as[1 + k] = z * z / (1 + z * z) / es, al[1 + k] = z / (1 + z * z) / el;
    }
    b[2 * i] = b[2 * i + 1] = 1;
  }
  int rc = deap__nnls(A, rows, cols, b, c, NULL);
  free(A), free(b);
  if (rc) return rc;
  double cmax = 0;
  for (size_t k = 0; k < cols; ++k) cmax = fmax(cmax, c[k]);
  if (!(cmax > 0)) return DEAP_ENOCONV;
  x[0] = log(fmax(c[0], 1e-6 * cmax));
  for (int k = 0; k < K; ++k)
    x[1 + 2 * k] = log(fmax(c[1 + k], 1e-4 * cmax)), x[2 + 2 * k] = log(tau[k]);
  return 0;
}

/* One start of K terms: NNLS on the window, then the least squares; *cost and cov (np^2,
 * unscaled) of the optimum in x. */
static int prony_solve_from(master *m, const double *shift0, const double *shift_x, double wmin,
                            double wmax, int K, double *x, double *cov, double *cost, int *cov_ok,
                            deap_error *err) {
  m->K = K;
  const size_t np = 1 + 2 * (size_t)K + m->n_shift;
  int rc = prony_start(m, shift0, wmin, wmax, K, x);
  if (rc) return DEAP_FAIL(err, rc, "the NNLS start of %d Prony terms failed", K);
  for (size_t j = 0; j < m->n_shift; ++j) x[1 + 2 * K + j] = shift_x[j];
  deap_lsq_options lo = deap_lsq_default_options();
  lo.max_iterations = 500;
  lo.covariance = cov, lo.covariance_len = np * np;
  deap_lsq_problem pb = {.n_residuals = 2 * m->n,
                         .n_params = np,
                         .residual = prony_res,
                         .jacobian = prony_jac,
                         .user_data = m};
  deap_lsq_summary sum;
  rc = deap_lsq_solve("lm", &pb, &lo, x, &sum, err);
  *cost = sum.final_cost;
  *cov_ok = sum.covariance_ok;
  return rc;
}

/* K terms from up to three starts, the tau grid spanning the window, then the window narrowed
 * and widened by half a grid step at each end, until one ends with a regular covariance (a
 * start can let a term die, E_k -> 0, which leaves J rank deficient). The best such one, else
 * the lowest cost, in x and cov. */
static int prony_solve(master *m, const double *shift0, const double *shift_x, double wmin,
                       double wmax, int K, double *x, double *cov, double *cost, int *cov_ok,
                       deap_error *err) {
  const double step = K > 1 ? log(wmax / wmin) / (K - 1) : 1, f[3] = {0, 0.5, -0.5};
  const size_t np = 1 + 2 * (size_t)K + m->n_shift;
  double xt[DEAP_LSQ_MAX_PARAMS], *ct = malloc(np * np * sizeof *ct);
  if (!ct) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  int rc = 0, have = 0;
  for (int v = 0; v < 3 && !(have && *cov_ok); ++v) {
    double c = 0;
    int ok = 0;
    const double g = exp(f[v] * step);
    const int r = prony_solve_from(m, shift0, shift_x, wmin * g, wmax / g, K, xt, ct, &c, &ok, err);
    if (r) {
      if (!have) rc = r;
      continue;
    }
    if (!have || (ok && !*cov_ok) || (ok == *cov_ok && c < *cost)) {
      memcpy(x, xt, np * sizeof *x), memcpy(cov, ct, np * np * sizeof *cov);
      *cost = c, *cov_ok = ok, have = 1, rc = 0;
    }
  }
  m->K = K;
  free(ct);
  return rc;
}

/* The Prony part of out from the solution x of K terms with scaled covariance cov (np^2). */
static void prony_report(const master *m, const double *shift0, const double *x, const double *cov,
                         int K, deap_dma_result *out) {
  const size_t np = 1 + 2 * (size_t)K + m->n_shift;
  out->n_terms = K;
  out->e_inf = exp(x[0]);
  out->e_inf_se = out->e_inf * sqrt(cov[0]);
  double e0 = out->e_inf;
  for (int k = 0; k < K; ++k) {
    const size_t ie = 1 + 2 * (size_t)k, it = ie + 1;
    out->e[k] = exp(x[ie]), out->tau[k] = exp(x[it]);
    out->e_se[k] = out->e[k] * sqrt(cov[ie * np + ie]);
    out->tau_se[k] = out->tau[k] * sqrt(cov[it * np + it]);
    e0 += out->e[k];
  }
  out->e0 = e0;
  /* g_k = E_k / E_0: d g_k / d ln E_j = g_k (delta_kj - g_j), j over E_inf and the E_k */
  for (int k = 0; k < K; ++k) {
    const double gk = out->e[k] / e0;
    double grad[1 + DEAP_DMA_MAX_TERMS];
    size_t idx[1 + DEAP_DMA_MAX_TERMS];
    grad[0] = -gk * out->e_inf / e0, idx[0] = 0;
    for (int j = 0; j < K; ++j)
      grad[1 + j] = gk * ((j == k) - out->e[j] / e0), idx[1 + j] = 1 + 2 * (size_t)j;
    double var = 0;
    for (int a = 0; a <= K; ++a)
      for (int b = 0; b <= K; ++b) var += grad[a] * grad[b] * cov[idx[a] * np + idx[b]];
    out->g[k] = gk, out->g_se[k] = sqrt(fmax(var, 0));
  }
  double wmin = INFINITY, wmax = 0, s2 = 0, smax = 0, l2 = 0, lmax = 0;
  for (size_t i = 0; i < m->n; ++i) {
    const double la = m->slot[i] >= 0 ? x[1 + 2 * (size_t)K + (size_t)m->slot[i]] : shift0[i];
    const double w = m->omega[i] * pow(10.0, la);
    wmin = fmin(wmin, w), wmax = fmax(wmax, w);
    double es, el;
    deap_prony_moduli(out->e_inf, (size_t)K, out->e, out->tau, w, &es, &el);
    const double ds = fabs(es / exp(m->ls[i]) - 1), dl = fabs(el / exp(m->ll[i]) - 1);
    s2 += ds * ds, l2 += dl * dl, smax = fmax(smax, ds), lmax = fmax(lmax, dl);
  }
  out->omega_min = wmin, out->omega_max = wmax;
  out->storage_rms_pct = 100 * sqrt(s2 / (double)m->n), out->storage_max_pct = 100 * smax;
  out->loss_rms_pct = 100 * sqrt(l2 / (double)m->n), out->loss_max_pct = 100 * lmax;
  int flagged = 0;
  for (int k = 0; k < K; ++k) {
    out->outside[k] = out->tau[k] < 1 / wmax || out->tau[k] > 1 / wmin;
    flagged += out->outside[k];
  }
  const size_t len = strlen(out->warnings);
  if (flagged)
    snprintf(out->warnings + len, sizeof out->warnings - len,
             "%s%d Prony term(s) with 1/tau outside the master curve's window %.3g..%.3g "
             "rad/s: not resolved by the data",
             len ? "; " : "", flagged, wmin, wmax);
}

/* Terms in increasing tau: x and cov (np^2) permuted in place. */
static void sort_terms(int K, size_t np, double *x, double *cov, double *tmp) {
  size_t perm[DEAP_LSQ_MAX_PARAMS];
  for (size_t i = 0; i < np; ++i) perm[i] = i;
  for (int a = 1; a < K; ++a) /* insertion sort of the (ln E, ln tau) pairs by ln tau */
    for (int b = a; b > 0 && x[perm[2 + 2 * b]] < x[perm[2 * b]]; --b) {
      const size_t e = perm[1 + 2 * b], t = perm[2 + 2 * b];
      perm[1 + 2 * b] = perm[2 * b - 1], perm[2 + 2 * b] = perm[2 * b];
      perm[2 * b - 1] = e, perm[2 * b] = t;
    }
  for (size_t i = 0; i < np; ++i) tmp[i] = x[perm[i]];
  memcpy(x, tmp, np * sizeof *x);
  for (size_t i = 0; i < np; ++i)
    for (size_t j = 0; j < np; ++j) tmp[i * np + j] = cov[perm[i] * np + perm[j]];
  memcpy(cov, tmp, np * np * sizeof *cov);
}

static double aicc(double cost, size_t n, size_t k) {
  const double nn = (double)n, kk = (double)k;
  return nn * log(2 * cost / nn) + 2 * kk +
         (nn - kk - 1 > 0 ? 2 * kk * (kk + 1) / (nn - kk - 1) : INFINITY);
}

typedef struct prony_buf {
  double x[DEAP_LSQ_MAX_PARAMS], bx[DEAP_LSQ_MAX_PARAMS];
  double cov[DEAP_LSQ_MAX_PARAMS * DEAP_LSQ_MAX_PARAMS],
      bcov[DEAP_LSQ_MAX_PARAMS * DEAP_LSQ_MAX_PARAMS];
} prony_buf;

/* With the shifts held at the overlap construction, the series' covariance gains the shifts'
 * own: the optimum moves by A dshift with A = -(Jp^T Jp)^-1 Jp^T Js (implicit function theorem;
 * Jp, Js the Jacobians in the series' and the shifts' parameters), so cov += A Cs A^T, Cs the
 * overlap covariance without the reference. ucov is (Jp^T Jp)^-1, cov the scaled one (np^2). */
static int propagate_shifts(master *m, const double *x, const double *ucov, double *cov,
                            const double *shift_cov, const deap_dma_result *out) {
  const size_t nt = out->n_temps, ref = out->reference_index, ns = nt - 1;
  const size_t np = 1 + 2 * (size_t)m->K, nf = np + ns, nr = 2 * m->n;
  double *J = malloc(nr * nf * sizeof *J), *A = malloc(np * ns * sizeof *A);
  double *xf = malloc(nf * sizeof *xf), *jts = malloc(np * ns * sizeof *jts);
  int *slot = malloc(m->n * sizeof *slot);
  int rc = !J || !A || !xf || !jts || !slot ? DEAP_ENOMEM : 0;
  if (!rc) {
    memcpy(xf, x, np * sizeof *x);
    for (size_t t = 0, j = 0; t < nt; ++t)
      if (t != ref) xf[np + j++] = out->overlap_log10_aT[t];
    for (size_t i = 0; i < m->n; ++i) {
      const size_t t = (size_t)m->temp[i];
      slot[i] = t == ref ? -1 : (int)(t < ref ? t : t - 1);
    }
    master mf = *m;
    mf.slot = slot, mf.n_shift = ns;
    prony_jac(xf, NULL, J, &mf);
    for (size_t a = 0; a < np; ++a) /* Jp^T Js */
      for (size_t b = 0; b < ns; ++b) {
        double acc = 0;
        for (size_t i = 0; i < nr; ++i) acc += J[i * nf + a] * J[i * nf + np + b];
        jts[a * ns + b] = acc;
      }
    for (size_t a = 0; a < np; ++a)
      for (size_t b = 0; b < ns; ++b) {
        double acc = 0;
        for (size_t c = 0; c < np; ++c) acc += ucov[a * np + c] * jts[c * ns + b];
        A[a * ns + b] = -acc;
      }
    size_t idx[DEAP_DMA_MAX_TEMPS];
    for (size_t t = 0, j = 0; t < nt; ++t)
      if (t != ref) idx[j++] = t;
    for (size_t a = 0; a < np; ++a)
      for (size_t c = 0; c < np; ++c) {
        double acc = 0;
        for (size_t u = 0; u < ns; ++u)
          for (size_t v = 0; v < ns; ++v)
            acc += A[a * ns + u] * shift_cov[idx[u] * nt + idx[v]] * A[c * ns + v];
        cov[a * np + c] += acc;
      }
  }
  free(J), free(A), free(xf), free(jts), free(slot);
  return rc;
}

/* Term counts kmin..kmax, the best by AICc; its series, shifts and their covariance into out. */
static int prony_search(master *m, const double *shift0, const double *shift_x, int kmin, int kmax,
                        deap_dma_result *out, double *shift_cov, deap_error *err) {
  prony_buf *b = malloc(sizeof *b);
  if (!b) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  double wmin = INFINITY, wmax = 0;
  for (size_t i = 0; i < m->n; ++i) {
    const double w = m->omega[i] * pow(10.0, shift0[i]);
    wmin = fmin(wmin, w), wmax = fmax(wmax, w);
  }
  double best = INFINITY, best_cost = 0;
  int bestK = 0, rc = 0, last_rc = 0;
  size_t len = 0;
  deap_error e1;
  for (int K = kmin; K <= kmax; ++K) {
    double cost = 0;
    int cov_ok = 0;
    last_rc = prony_solve(m, shift0, shift_x, wmin, wmax, K, b->x, b->cov, &cost, &cov_ok, &e1);
    const size_t np = 1 + 2 * (size_t)K + m->n_shift;
    const double score = last_rc || !cov_ok ? INFINITY : aicc(cost, 2 * m->n, np);
    if (kmin != kmax && len + 48 < sizeof out->selection)
      len += (size_t)snprintf(out->selection + len, sizeof out->selection - len,
                              "%sK=%d AICc=%.6g%s", len ? ", " : "", K, score,
                              last_rc   ? " (failed)"
                              : !cov_ok ? " (singular)"
                                        : "");
    if (score < best) {
      best = score, bestK = K, best_cost = cost;
      memcpy(b->bx, b->x, np * sizeof *b->x);
      memcpy(b->bcov, b->cov, np * np * sizeof *b->cov);
    }
  }
  if (!bestK) {
    rc = last_rc ? last_rc : DEAP_ENOCONV;
    if (last_rc && err) *err = e1;
    else
      DEAP_FAIL(err, rc, "no Prony series of %d..%d terms with a regular covariance", kmin, kmax);
    free(b);
    return rc;
  }
  m->K = bestK;
  const size_t np = 1 + 2 * (size_t)bestK + m->n_shift, nres = 2 * m->n;
  const double s2 = nres > np ? 2 * best_cost / (double)(nres - np) : 0;
  sort_terms(bestK, np, b->bx, b->bcov, b->cov);
  memcpy(b->cov, b->bcov, np * np * sizeof *b->cov); /* unscaled, for the propagation */
  for (size_t i = 0; i < np * np; ++i) b->bcov[i] *= s2;
  if (!m->n_shift && out->n_temps > 1 &&
      propagate_shifts(m, b->bx, b->cov, b->bcov, shift_cov, out)) {
    free(b);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  out->aicc = best;
  size_t most = (DEAP_LSQ_MAX_PARAMS - 1 - m->n_shift) / 2; /* the solver's parameter cap */
  if (most > DEAP_DMA_MAX_TERMS) most = DEAP_DMA_MAX_TERMS;
  if (kmin != kmax && bestK == kmax && (size_t)kmax < most) {
    const size_t wl = strlen(out->warnings);
    snprintf(out->warnings + wl, sizeof out->warnings - wl,
             "%sAICc chose the most terms tried (%d): more may fit better (prony_terms up to "
             "%zu here)",
             wl ? "; " : "", kmax, most);
  }
  prony_report(m, shift0, b->bx, b->bcov, bestK, out);
  if (m->n_shift) { /* the refined shifts and their covariance, the reference at 0 */
    const size_t n = out->n_temps, ref = out->reference_index, o = 1 + 2 * (size_t)bestK;
    for (size_t i = 0; i < n; ++i) {
      const size_t si = i < ref ? i : i - 1;
      out->log10_aT[i] = i == ref ? 0 : b->bx[o + si];
      out->log10_aT_se[i] = i == ref ? 0 : sqrt(b->bcov[(o + si) * np + o + si]);
      for (size_t j = 0; j < n; ++j) {
        const size_t sj = j < ref ? j : j - 1;
        shift_cov[i * n + j] = i == ref || j == ref ? 0 : b->bcov[(o + si) * np + o + sj];
      }
    }
  }
  free(b);
  return 0;
}

int deap__dma_prony(const deap_dma_sweep *s, const size_t *order, const deap_dma_options *opt,
                    deap_dma_result *out, double *cov, deap_error *err) {
  master m = {.n = s->n};
  m.omega = malloc(s->n * sizeof *m.omega);
  m.ls = malloc(s->n * sizeof *m.ls);
  m.ll = malloc(s->n * sizeof *m.ll);
  m.fixed_shift = malloc(s->n * sizeof *m.fixed_shift);
  m.slot = malloc(s->n * sizeof *m.slot);
  m.temp = malloc(s->n * sizeof *m.temp);
  int rc = 0;
  if (!m.omega || !m.ls || !m.ll || !m.fixed_shift || !m.slot || !m.temp)
    rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  const size_t ref = out->reference_index;
  const int refine = opt->refine_shifts && out->n_temps > 1;
  double shift_x[DEAP_DMA_MAX_TEMPS];
  size_t p = 0;
  for (size_t t = 0; !rc && t < out->n_temps; ++t) {
    if (refine && t != ref) shift_x[m.n_shift++] = out->overlap_log10_aT[t];
    for (size_t i = s->group_start[order[t]]; i < s->group_start[order[t] + 1]; ++i, ++p) {
      m.omega[p] = 2 * M_PI * s->frequency_hz[i];
      m.ls[p] = log(s->storage_pa[i]), m.ll[p] = log(s->loss_pa[i]);
      m.fixed_shift[p] = out->overlap_log10_aT[t];
      m.slot[p] = refine && t != ref ? (int)(t < ref ? t : t - 1) : -1;
      m.temp[p] = (int)t;
    }
  }
  int kmax = opt->prony_terms ? opt->prony_terms : opt->max_terms;
  int kmin = opt->prony_terms ? opt->prony_terms : 1;
  while (1 + 2 * (size_t)kmax + m.n_shift > DEAP_LSQ_MAX_PARAMS) --kmax;
  if (!rc && kmax < kmin)
    rc = DEAP_FAIL(err, DEAP_EINVAL,
                   "%d Prony terms and %zu shifts exceed the solver's %d "
                   "parameters",
                   kmin, m.n_shift, DEAP_LSQ_MAX_PARAMS);
  if (!rc) rc = prony_search(&m, m.fixed_shift, shift_x, kmin, kmax, out, cov, err);
  free(m.omega), free(m.ls), free(m.ll), free(m.fixed_shift), free(m.slot), free(m.temp);
  return rc;
}

static int check_options(const deap_dma_sweep *s, const deap_dma_options *opt, deap_error *err) {
  if (opt->max_terms < 1 || opt->max_terms > DEAP_DMA_MAX_TERMS || opt->prony_terms < 0 ||
      opt->prony_terms > DEAP_DMA_MAX_TERMS)
    return DEAP_FAIL(err, DEAP_EINVAL, "Prony terms must be 1..%d", DEAP_DMA_MAX_TERMS);
  if (s->n_groups < 1 || s->n_groups > DEAP_DMA_MAX_TEMPS)
    return DEAP_FAIL(err, DEAP_EINVAL, "a sweep of %zu temperatures", s->n_groups);
  return 0;
}

int deap_dma_fit(const deap_dma_sweep *s, const deap_dma_options *opt, deap_dma_result *out,
                 deap_error *err) {
  if (!s || !out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_dma_fit: NULL argument");
  deap_error_clear(err);
  const deap_dma_options def = deap_dma_default_options();
  if (!opt) opt = &def;
  int rc = check_options(s, opt, err);
  if (rc) return rc;
  memset(out, 0, sizeof *out);
  out->shear = s->shear;
  const size_t n = s->n_groups;
  size_t order[DEAP_DMA_MAX_TEMPS];
  for (size_t g = 0; g < n; ++g) order[g] = g;
  for (size_t i = 1; i < n; ++i) /* insertion sort by temperature */
    for (size_t j = i;
         j > 0 && s->group_temperature_c[order[j]] < s->group_temperature_c[order[j - 1]]; --j) {
      const size_t t = order[j];
      order[j] = order[j - 1], order[j - 1] = t;
    }
  out->n_temps = n;
  for (size_t t = 0; t < n; ++t) {
    out->temperature_c[t] = s->group_temperature_c[order[t]];
    out->n_points[t] = s->group_start[order[t] + 1] - s->group_start[order[t]];
  }
  out->reference_index = (n - 1) / 2;
  if (isfinite(opt->reference_c)) {
    size_t best = 0;
    for (size_t t = 1; t < n; ++t)
      if (fabs(out->temperature_c[t] - opt->reference_c) <
          fabs(out->temperature_c[best] - opt->reference_c))
        best = t;
    if (fabs(out->temperature_c[best] - opt->reference_c) > 1.0)
      return DEAP_FAIL(err, DEAP_EINVAL,
                       "reference temperature %g C is not one of the sweep's "
                       "temperatures (nearest %g C)",
                       opt->reference_c, out->temperature_c[best]);
    out->reference_index = best;
  }
  out->reference_c = out->temperature_c[out->reference_index];
  double *cov = calloc(n * n, sizeof *cov);
  if (!cov) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (n > 1) rc = deap__dma_overlap_shifts(s, order, out, cov, err);
  for (size_t t = 0; t < n; ++t)
    out->log10_aT[t] = out->overlap_log10_aT[t], out->log10_aT_se[t] = out->overlap_log10_aT_se[t];
  if (!rc) rc = deap__dma_prony(s, order, opt, out, cov, err);
  if (!rc) rc = deap__dma_shift_functions(out, cov, err);
  free(cov);
  return rc;
}
