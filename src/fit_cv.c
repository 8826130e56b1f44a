/* Cross-validation by file: each record left out in turn, the others refitted from the full
 * fit's values, the left-out one predicted; and the term count chosen by that error
 * (--criterion cv). Folds are independent (own problem, read-only records), so they run on
 * threads and the result does not depend on the thread count. */
#define _POSIX_C_SOURCE 200809L /* sysconf */
#include "fit_cv.h"
#include "fit_internal.h"
#include "lsq_backend.h"
#include "prony.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>
#include <time.h>
#include <unistd.h>

int deap_predict_record(const deap_material *mat, const deap_record *rec, double *pred,
                        double *rms_Pa, double *rms_pct) {
  if (!mat || !rec || rec->n == 0) return DEAP_EINVAL;
  if (!rec->stretch || (mat->n_prony > 0 && !rec->time)) return DEAP_EDATA;
  double *P = pred ? pred : malloc(rec->n * sizeof *P);
  if (!P) return DEAP_ENOMEM;
  int rc = DEAP_OK;
  if (rec->time) {
    rc = deap_qlv_stress(mat, rec->mode, rec->time, rec->stretch, rec->n, P, NULL);
  } else { /* a purely hyperelastic material over stretch only: a film still cannot compress */
    const double C[3] = {mat->C10, mat->C20, mat->C30};
    for (size_t i = 0; i < rec->n; i++) {
      P[i] = deap_yeoh_stress(rec->mode, C, rec->stretch[i], NULL, NULL);
      if (mat->slack != DEAP_SLACK_NONE && P[i] < 0) P[i] = 0.0;
    }
  }
  if (!rc) {
    double ss = 0, peak = 0;
    for (size_t i = 0; i < rec->n; i++) {
      const double e = P[i] - rec->stress[i];
      ss += e * e;
      peak = fmax(peak, fabs(rec->stress[i]));
    }
    const double rms = sqrt(ss / (double)rec->n);
    if (rms_Pa) *rms_Pa = rms;
    if (rms_pct) *rms_pct = peak > 0 ? 100 * rms / peak : NAN;
  }
  if (!pred) free(P);
  return rc;
}

/* One fold: every record but `left`, refitted from the fitted values, then `left` predicted. */
typedef struct fold {
  const deap_record *const *records;
  size_t n_records, left;
  const deap_fit_options *opt;
  const deap_params *fitted;
  int rc;
  deap_error err;
  deap_file_prediction result;
} fold;

/* The fitted step stress of original record b (parameter "sigma0_<b+1>"), or 0. */
static double fitted_sigma0(const deap_params *p, size_t b) {
  char name[DEAP_NAME_LEN];
  snprintf(name, sizeof name, "sigma0_%zu", b + 1);
  for (size_t i = 0; i < p->n_fit_params; i++)
    if (!strcmp(p->names[i], name)) return p->value[i];
  return 0.0;
}

static int run_fold(void *arg) {
  fold *f = arg;
  const deap_record *sub[DEAP_MAX_INPUTS];
  size_t orig[DEAP_MAX_INPUTS], m = 0;
  int has_stretch = 0;
  for (size_t b = 0; b < f->n_records; b++)
    if (b != f->left) {
      orig[m] = b;
      sub[m++] = f->records[b];
      has_stretch |= f->records[b]->stretch != NULL;
    }
  const deap_record *rec = f->records[f->left];
  deap__strlcpy(f->result.path, rec->path, sizeof f->result.path);
  f->result.rms_Pa = f->result.rms_pct = NAN;
  f->result.converged = 1; /* nothing to refit unless a fold runs */
  deap_error_clear(&f->err);
  f->rc = DEAP_OK;
  if (!rec->stretch || !has_stretch) return 0; /* not predictable: NAN */
  problem pb;
  f->rc = deap__problem_build(sub, m, f->opt, f->fitted->material.n_prony, 1, &pb, &f->err);
  if (!f->rc) {
    deap__problem_scale(&pb);
    double sigma0[DEAP_MAX_INPUTS] = {0}, u[MAX_P];
    for (size_t b = 0; b < m; b++) sigma0[b] = fitted_sigma0(f->fitted, orig[b]);
    deap__phys_to_u(&pb, &f->fitted->material, sigma0, u, 1); /* the warm start */
    deap_lsq_summary sum;
    f->rc = deap__solve_from(&pb, f->opt, u, &sum, &f->err);
    f->result.converged = !f->rc && sum.converged;
    f->result.iterations = f->rc ? 0 : sum.iterations;
    f->result.passes = pb.passes;
    f->result.cost = f->rc ? NAN : sum.final_cost;
    deap__strlcpy(f->result.termination, f->rc ? "" : sum.termination, sizeof f->result.termination);
    if (!f->rc) {
      deap_material mat;
      deap__u_to_phys(&pb, u, &mat, sigma0);
      f->rc = deap_predict_record(&mat, rec, NULL, &f->result.rms_Pa, &f->result.rms_pct);
    }
  }
  deap__problem_free(&pb);
  return 0;
}

/* ---------- folds by Newton steps from the full fit ----------
 *
 * A fold's problem is the full problem without one block (the same rows, weights and model), so
 * its optimum is near the full fit's and Newton's method from there reaches it in a few steps,
 * where a trust-region solve restarted there creeps along the flat valley of the Prony terms for
 * dozens of passes (the Gauss-Newton model holds only part of the curvature there). The Hessian
 * of the cost is additive over blocks: H_b, each block's, is taken once for all folds by forward
 * differences of the blocks' gradients at the full optimum (1 + n_p passes over every row), and
 * a fold's Hessian is the sum over the blocks it keeps. Each fold then iterates
 *   p <- p - H^-1 g(p)    (g over the fold's blocks; a halving line search on its cost)
 * with the Hessian refined by secant (BFGS) updates along the steps, and bounds on tau as an
 * active set (a tau stepping out of the window is held on its bound; one held whose gradient
 * points inward at the held optimum is let go), until both the Newton step and the
 * Gauss-Newton step left are below FOLD_STOP_SE standard errors (the settle rule of the full
 * fit). Anything outside this path's assumptions (a record without stretch, a term with g = 0,
 * a fold that moves the tau window under a held term, a step that does not lower the cost, no
 * convergence in FOLD_MAX_NEWTON steps) sends that fold to the trust-region refit above
 * (run_fold), which is then its answer. On the 8 shared VHB files 5 of 8 folds finish by Newton
 * in 6-20 passes, each at the cost of the trust-region refit to 1e-8 of itself. */
#define FOLD_STOP_SE 0.05
#define FOLD_MAX_NEWTON 24
#define FOLD_MAX_RELEASES 2
/* Rows of the full problem below which every fold is a trust-region refit: there it costs
 * milliseconds, and its answers (and the parameter files holding them) stay those of the
 * refits, to the last digit */
#define FOLD_NEWTON_MIN_ROWS 20000
/* forward-difference step of parameter j, relative to |p_j| */
#define FOLD_FD_REL 1e-4

typedef struct fold_shared {
  problem pb;                  /* every record, the fit's rows and weights */
  size_t np;
  double p0[MAX_P];            /* the full fit, physical */
  double *g0;                  /* n_blocks x np: each block's gradient at p0 */
  double ss0[DEAP_MAX_INPUTS]; /* and its unweighted sum of squares (Pa^2) */
  double *H;                   /* n_blocks x np x np: each block's Hessian at p0 */
  double *A0;                  /* and its Gauss-Newton matrix J^T J there */
  int held0[MAX_P];            /* held by the full fit on a window bound: -1 lower, +1 upper */
} fold_shared;

/* Physical vector (C10 C20 C30, g_1 tau_1 ..., the layout of fit_internal.h) -> material. */
static void vec_to_mat(const problem *pb, const double *p, deap_material *m) {
  memset(m, 0, sizeof *m);
  m->C10 = p[0], m->C20 = p[1], m->C30 = p[2];
  m->n_prony = pb->K;
  m->slack = pb->slack;
  m->formulation = pb->formulation;
  for (int k = 0; k < pb->K; k++) m->g[k] = p[deap__idx_g(pb, k)], m->tau[k] = p[deap__idx_tau(pb, k)];
}

/* A problem sharing pb's blocks with scratch of its own (for a thread); free with view_free. */
static int view_of(const problem *pb, problem *v) {
  *v = *pb;
  v->Pblk = malloc(pb->max_hist * sizeof *v->Pblk);
  v->Jblk = malloc(pb->max_hist * (size_t)(3 + 2 * pb->K) * sizeof *v->Jblk);
  return v->Pblk && v->Jblk ? 0 : DEAP_ENOMEM;
}
static void view_free(problem *v) {
  free(v->Pblk);
  free(v->Jblk);
}

/* One forward-difference column j of every block's Hessian. */
typedef struct fd_job {
  fold_shared *sh;
  size_t j;
  int rc;
} fd_job;

static int run_fd(void *arg) {
  fd_job *job = arg;
  fold_shared *sh = job->sh;
  const size_t np = sh->np, nb = sh->pb.n_blocks, j = job->j;
  problem v;
  double *g = malloc(nb * np * sizeof *g), ss[DEAP_MAX_INPUTS], p[MAX_P], sigma0[DEAP_MAX_INPUTS] = {0};
  job->rc = view_of(&sh->pb, &v) || !g ? DEAP_ENOMEM : 0;
  if (!job->rc) {
    memcpy(p, sh->p0, np * sizeof *p);
    /* inward from a bound the full fit held */
    const double h = FOLD_FD_REL * fmax(fabs(p[j]), 1e-3) * (sh->held0[j] > 0 ? -1.0 : 1.0);
    p[j] += h;
    deap_material m;
    vec_to_mat(&v, p, &m);
    job->rc = deap__eval_gradients(&v, &m, sigma0, SIZE_MAX, g, NULL, ss);
    for (size_t b = 0; b < nb && !job->rc; b++)
      for (size_t a = 0; a < np; a++)
        sh->H[(b * np + a) * np + j] = (g[b * np + a] - sh->g0[b * np + a]) / h;
  }
  free(g);
  view_free(&v);
  return 0;
}

/* Run fn on each of n jobs (size bytes apart), `threads` at a time, the calling thread running
 * the first of each batch. */
static void run_jobs(thrd_start_t fn, void *jobs, size_t size, size_t n, size_t threads) {
  char *base = jobs;
  for (size_t s = 0; s < n; s += threads) {
    const size_t e = s + threads < n ? s + threads : n;
    thrd_t tid[DEAP_MAX_INPUTS + MAX_P];
    int started[DEAP_MAX_INPUTS + MAX_P] = {0};
    for (size_t i = s + 1; i < e; i++) started[i - s] = thrd_create(&tid[i - s], fn, base + i * size) == thrd_success;
    fn(base + s * size);
    for (size_t i = s + 1; i < e; i++) {
      if (started[i - s]) thrd_join(tid[i - s], NULL);
      else fn(base + i * size);
    }
  }
}

/* The shared part: the full problem, the full fit as a physical vector, the blocks' gradients
 * and Hessians there. Returns 0, or nonzero when the Newton folds do not apply (then no fold
 * uses them; sh is freed by shared_free in every case). */
static int shared_build(const deap_record *const *records, size_t n_records,
                        const deap_fit_options *opt, const deap_params *fitted, size_t threads,
                        fold_shared *sh) {
  memset(sh, 0, sizeof *sh);
  const deap_material *m = &fitted->material;
  if (m->n_prony < 1) return 1; /* the linear fit's folds are one cheap solve each already */
  for (size_t b = 0; b < n_records; b++)
    if (!records[b]->stretch || !records[b]->time) return 1;
  if (deap__problem_build(records, n_records, opt, m->n_prony, 1, &sh->pb, NULL)) return 1;
  problem *pb = &sh->pb;
  if (!pb->use_C || pb->has_step || !pb->qlv || pb->n_res < FOLD_NEWTON_MIN_ROWS) return 1;
  sh->np = pb->n_p;
  const size_t np = sh->np, nb = pb->n_blocks;
  sh->p0[0] = m->C10, sh->p0[1] = m->C20, sh->p0[2] = m->C30;
  double gsum = 0;
  for (int k = 0; k < pb->K; k++) {
    const double g = m->g[k], lt = log(m->tau[k]);
    if (!(g > 1e-6)) return 1; /* a vanished term: the trust-region refit holds it */
    gsum += g;
    sh->p0[deap__idx_g(pb, k)] = g;
    sh->p0[deap__idx_tau(pb, k)] = m->tau[k];
    const double tol = 1e-9 * (pb->ln_hi - pb->ln_lo);
    sh->held0[deap__idx_tau(pb, k)] = lt <= pb->ln_lo + tol ? -1 : lt >= pb->ln_hi - tol ? 1 : 0;
  }
  if (!(gsum < 1 - 1e-6)) return 1;
  sh->g0 = malloc(nb * np * sizeof *sh->g0);
  sh->H = malloc(nb * np * np * sizeof *sh->H);
  sh->A0 = malloc(nb * np * np * sizeof *sh->A0);
  if (!sh->g0 || !sh->H || !sh->A0) return 1;
  deap_material m0;
  const double sigma0[DEAP_MAX_INPUTS] = {0};
  vec_to_mat(pb, sh->p0, &m0);
  if (deap__eval_gradients(pb, &m0, sigma0, SIZE_MAX, sh->g0, sh->A0, sh->ss0)) return 1;
  fd_job jobs[MAX_P];
  for (size_t j = 0; j < np; j++) jobs[j] = (fd_job){.sh = sh, .j = j};
  run_jobs(run_fd, jobs, sizeof jobs[0], np, threads);
  for (size_t j = 0; j < np; j++)
    if (jobs[j].rc) return 1;
  for (size_t b = 0; b < nb; b++) /* symmetric part */
    for (size_t a = 0; a < np; a++)
      for (size_t c = a + 1; c < np; c++) {
        double *x = &sh->H[(b * np + a) * np + c], *y = &sh->H[(b * np + c) * np + a];
        *x = *y = 0.5 * (*x + *y);
      }
  return 0;
}

static void shared_free(fold_shared *sh) {
  free(sh->g0);
  free(sh->H);
  free(sh->A0);
  deap__problem_free(&sh->pb);
}

/* The fold's cost (weighted, 1/2 |r|^2) and gradient from its blocks' gradients and sums. */
static double fold_sum(const fold_shared *sh, size_t left, const double *gb, const double *ss,
                       double *g) {
  const size_t np = sh->np;
  double cost = 0;
  for (size_t a = 0; a < np; a++) g[a] = 0;
  for (size_t b = 0; b < sh->pb.n_blocks; b++)
    if (b != left) {
      const double w = sh->pb.blocks[b].weight;
      cost += 0.5 * w * w * ss[b];
      for (size_t a = 0; a < np; a++) g[a] += gb[b * np + a];
    }
  return cost;
}

/* The fold's tau window (the union of what its records resolve, fit_problem.c) and rows. */
static void fold_window(const fold_shared *sh, const fold *f, double *lo, double *hi,
                        size_t *n_res) {
  *lo = INFINITY, *hi = 0, *n_res = 0;
  for (size_t b = 0; b < sh->pb.n_blocks; b++)
    if (b != f->left) {
      double a, z;
      deap__prony_window(f->records[b], &a, &z);
      *lo = fmin(*lo, a), *hi = fmax(*hi, z);
      *n_res += sh->pb.blocks[b].n_res;
    }
}

/* The sum over the fold's blocks of per-block np x np matrices M (n_blocks of them), restricted
 * to the nf indices fr (all np when fr is NULL) into out (nf x nf). */
static void fold_matrix(const fold_shared *sh, size_t left, const double *M, const size_t *fr,
                        size_t nf, double *out) {
  const size_t np = sh->np;
  for (size_t a = 0; a < nf; a++)
    for (size_t c = 0; c < nf; c++) {
      const size_t ia = fr ? fr[a] : a, ic = fr ? fr[c] : c;
      double h = 0;
      for (size_t b = 0; b < sh->pb.n_blocks; b++)
        if (b != left) h += M[(b * np + ia) * np + ic];
      out[a * nf + c] = h;
    }
}

/* BFGS update of the np x np Hessian H along the step p -> q, whose gradients are g -> gq. */
static void bfgs_update(size_t np, double *H, const double *p, const double *q, const double *g,
                        const double *gq) {
  double sv[MAX_P], y[MAX_P], Hs[MAX_P], sy = 0, sHs = 0;
  for (size_t a = 0; a < np; a++) sv[a] = q[a] - p[a], y[a] = gq[a] - g[a];
  for (size_t a = 0; a < np; a++) {
    Hs[a] = 0;
    for (size_t c = 0; c < np; c++) Hs[a] += H[a * np + c] * sv[c];
    sy += sv[a] * y[a];
  }
  for (size_t a = 0; a < np; a++) sHs += sv[a] * Hs[a];
  if (sy > 0 && sHs > 0)
    for (size_t a = 0; a < np; a++)
      for (size_t c = 0; c < np; c++) H[a * np + c] += y[a] * y[c] / sy - Hs[a] * Hs[c] / sHs;
}

/* A tau the step d (over the free indices fr) takes out of [lo, hi] goes onto that bound, held.
 * Returns whether any did. */
static int clip_taus(const problem *pb, const size_t *fr, size_t nf, const double *d, double lo,
                     double hi, double *p, int *held) {
  int clip = 0;
  for (size_t a = 0; a < nf; a++)
    for (int k = 0; k < pb->K; k++)
      if ((int)fr[a] == deap__idx_tau(pb, k) && !(p[fr[a]] + d[a] > lo && p[fr[a]] + d[a] < hi)) {
        const int lower = p[fr[a]] + d[a] <= lo;
        p[fr[a]] = lower ? lo : hi;
        held[fr[a]] = lower ? -1 : 1;
        clip = 1;
      }
  return clip;
}

/* A converged Newton fold: its result and the prediction of the file left out (f->rc is that
 * prediction's status). */
static void fold_finish(const problem *pb, fold *f, const double *p, int steps, long passes,
                        double cost) {
  deap_material m;
  vec_to_mat(pb, p, &m);
  f->result.converged = 1;
  f->result.iterations = steps;
  f->result.passes = passes;
  f->result.cost = cost;
  snprintf(f->result.termination, sizeof f->result.termination,
           "Newton from the full fit: step left below %.2g standard errors", FOLD_STOP_SE);
  f->rc = deap_predict_record(&m, f->records[f->left], NULL, &f->result.rms_Pa, &f->result.rms_pct);
}

/* The fold of block `left` by Newton steps; 0 with f->result filled, nonzero to fall back. */
static int newton_fold(fold_shared *sh, fold *f) {
  problem *pb = &sh->pb;
  const size_t np = sh->np, nb = pb->n_blocks, left = f->left;
  double lo, hi;
  size_t n_res;
  fold_window(sh, f, &lo, &hi, &n_res);
  if (!(lo > 0) || !(hi > lo * 1.01) || n_res <= np) return 1;
  double p[MAX_P], H[MAX_P * MAX_P];
  int held[MAX_P];
  memcpy(p, sh->p0, np * sizeof *p);
  memcpy(held, sh->held0, np * sizeof *held);
  int moved = 0;
  for (int k = 0; k < pb->K; k++) {
    const int it = deap__idx_tau(pb, k);
    if (held[it] < 0) p[it] = lo;
    else if (held[it] > 0) p[it] = hi;
    else if (!(p[it] > lo && p[it] < hi)) return 1;
    moved |= p[it] != sh->p0[it];
  }
  /* a term held on a bound that the fold's window moves changes the fit away from the full
   * optimum's basin (leaving out the 1d5 relaxation of the shared files moves the lower bound
   * 0.70 -> 1.37 s and C10 62 -> 47 kPa): the trust-region refit */
  if (moved) return 1;
  /* the fold's Hessian: the sum of its blocks', then secant (BFGS) updates along its steps */
  fold_matrix(sh, left, sh->H, NULL, np, H);
  problem v;
  double *gb = malloc(2 * nb * np * (1 + np) * sizeof *gb), ss[DEAP_MAX_INPUTS], g[MAX_P], cost = 0;
  double *gq = gb ? gb + nb * np : NULL;
  double *Ab = gb ? gq + nb * np : NULL, *Aq = gb ? Ab + nb * np * np : NULL; /* J^T J per block */
  const double sigma0[DEAP_MAX_INPUTS] = {0};
  int rc = view_of(pb, &v) || !gb ? DEAP_ENOMEM : 0;
  long passes = 0;
  int steps = 0, done = 0;
  deap_material m;
  if (!rc) { /* the fold's cost and gradient at p0 from the shared pass */
    memcpy(gb, sh->g0, nb * np * sizeof *gb);
    memcpy(Ab, sh->A0, nb * np * np * sizeof *Ab);
    memcpy(ss, sh->ss0, sizeof ss);
  }
  if (!rc) cost = fold_sum(sh, left, gb, ss, g);
  const double se_gain = FOLD_STOP_SE * FOLD_STOP_SE / (double)(n_res - np);
  int clipped = 0, releases = 0;
  while (!rc && !done && steps <= FOLD_MAX_NEWTON && clipped <= pb->K) {
    size_t fr[MAX_P], nf = 0;
    for (size_t a = 0; a < np; a++)
      if (!held[a]) fr[nf++] = a;
    double A[MAX_P * MAX_P], gf[MAX_P], d[MAX_P];
    for (size_t a = 0; a < nf; a++) {
      gf[a] = g[fr[a]];
      for (size_t c = 0; c < nf; c++) A[a * nf + c] = H[fr[a] * np + fr[c]];
    }
    const double gain = deap__lsq_gn_step(A, gf, nf, d);
    /* the stop test also asks the Gauss-Newton model (J^T J over the fold's rows), as the
     * trust-region refit's settle rule does: the secant Hessian may overstate a curvature */
    double G[MAX_P * MAX_P];
    fold_matrix(sh, left, Ab, fr, nf, G);
    const double gn_gain = deap__lsq_gn_step(G, gf, nf, NULL);
    if (!(gain >= 0) || !(gn_gain >= 0)) break;
    if (gain <= se_gain * cost && gn_gain <= se_gain * cost) {
      /* optimal with the held set: a held tau whose gradient points into the window is let go
       * (its bound is not active) and the steps go on, else this is the fold's optimum */
      int released = 0;
      for (size_t a = 0; a < np && releases < FOLD_MAX_RELEASES; a++)
        if ((held[a] < 0 && g[a] < 0) || (held[a] > 0 && g[a] > 0)) held[a] = 0, released = 1;
      if (released) {
        releases++;
        continue;
      }
      done = 1;
      break;
    }
    if (steps == FOLD_MAX_NEWTON) break;
    /* a tau the full step takes out of the window goes onto its bound, held (then a new step) */
    if (clip_taus(pb, fr, nf, d, lo, hi, p, held)) {
      clipped++;
      vec_to_mat(pb, p, &m);
      rc = deap__eval_gradients(&v, &m, sigma0, left, gb, Ab, ss);
      passes++;
      if (!rc) cost = fold_sum(sh, left, gb, ss, g);
      continue;
    }
    /* halving line search on the fold's cost, inside the constraints */
    int accepted = 0;
    for (double t = 1; t > 0.06 && !rc && !accepted; t *= 0.5) {
      double q[MAX_P], gsum = 0, ssq[DEAP_MAX_INPUTS], gnew[MAX_P];
      memcpy(q, p, np * sizeof *q);
      for (size_t a = 0; a < nf; a++) q[fr[a]] += t * d[a];
      int ok = 1;
      for (int k = 0; k < pb->K; k++) {
        ok &= q[deap__idx_g(pb, k)] > 0;
        gsum += q[deap__idx_g(pb, k)];
      }
      if (!ok || !(gsum < 1)) continue;
      vec_to_mat(pb, q, &m);
      rc = deap__eval_gradients(&v, &m, sigma0, left, gq, Aq, ssq);
      passes++;
      const double cq = rc ? INFINITY : fold_sum(sh, left, gq, ssq, gnew);
      if (!rc && cq < cost) {
        accepted = 1;
        bfgs_update(np, H, p, q, g, gnew);
        memcpy(p, q, np * sizeof *p);
        memcpy(gb, gq, nb * np * sizeof *gb);
        memcpy(Ab, Aq, nb * np * np * sizeof *Ab);
        memcpy(ss, ssq, sizeof ss);
        memcpy(g, gnew, np * sizeof *g);
        cost = cq;
      }
    }
    if (!accepted) break;
    steps++;
  }
  /* a prediction that fails is this fold's answer (f->rc), not a reason to refit */
  if (!rc && done) fold_finish(pb, f, p, steps, passes, cost);
  rc = !rc && done ? 0 : 1;
  free(gb);
  view_free(&v);
  return rc;
}

/* One fold by Newton steps, else the trust-region refit. */
typedef struct fold_job {
  fold_shared *sh; /* NULL: refit */
  fold *f;
} fold_job;

static int run_fold_job(void *arg) {
  fold_job *job = arg;
  fold *f = job->f;
  deap__strlcpy(f->result.path, f->records[f->left]->path, sizeof f->result.path);
  deap_error_clear(&f->err);
  f->rc = DEAP_OK;
  if (job->sh && newton_fold(job->sh, f) == 0) return 0;
  return run_fold(f);
}

static int cpu_count(void) {
  const long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n < 1 ? 1 : n > 64 ? 64 : (int)n;
}

static double wall_seconds(void) {
  struct timespec ts;
  timespec_get(&ts, TIME_UTC);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int deap__fit_prediction_error(const deap_record *const *records, size_t n_records,
                              const deap_fit_options *opt_in, const deap_params *fitted,
                              deap_prediction_error *out, deap_error *err) {
  if (!records || !fitted || !out) return DEAP_FAIL(err, DEAP_EINVAL, "NULL argument");
  if (n_records < 2 || n_records > DEAP_MAX_INPUTS)
    return DEAP_FAIL(err, DEAP_EINVAL, "leave-one-file-out needs 2 to %d files (got %zu)",
                     DEAP_MAX_INPUTS, n_records);
  deap__gsl_quiet();
  deap_fit_options opt = opt_in ? *opt_in : deap_fit_default_options();
  const int K = fitted->material.n_prony;
  if (!opt.backend) opt.backend = K == 0 ? "lm" : "gsl";
  /* every row by default, each fold warm-started from the full fit (deap__row_cap) */
  opt.max_rows_per_file = deap__row_cap(&opt, 0);
  opt.slack = fitted->material.slack;
  opt.formulation = fitted->material.formulation;
  opt.log = NULL;
  const deap_progress_fn progress = opt.progress; /* from this thread only, between batches */
  void *const progress_data = opt.progress_data;
  opt.progress = NULL;
  /* A prediction error is wanted to a few digits, not the optimum to 14: the fold stops once
   * the cost changes by less than 1e-9 of itself (the parameters are then within ~3e-5 of their
   * optimum relative to their errors, the prediction far closer than the 1 % the tests ask). */
  opt.lsq.ftol = fmax(opt.lsq.ftol, 1e-9);
  opt.lsq.xtol = fmax(opt.lsq.xtol, 1e-9);
  const double t0 = wall_seconds();
  fold folds[DEAP_MAX_INPUTS];
  for (size_t i = 0; i < n_records; i++)
    folds[i] = (fold){.records = records, .n_records = n_records, .left = i, .opt = &opt,
                      .fitted = fitted};
  /* batches of `threads` folds, the calling thread running the first of each */
  const size_t threads = (size_t)(opt.threads > 0 ? opt.threads : cpu_count());
  const char *stage = "leave-one-file-out folds";
  int cancelled = progress && progress(stage, 0.0, progress_data);
  fold_shared *sh = cancelled ? NULL : malloc(sizeof *sh);
  const int newton = sh && shared_build(records, n_records, &opt, fitted, threads, sh) == 0;
  fold_job jobs[DEAP_MAX_INPUTS];
  for (size_t i = 0; i < n_records; i++) jobs[i] = (fold_job){.sh = newton ? sh : NULL, .f = &folds[i]};
  /* the shared pass counts as one fold's worth of the work */
  cancelled = cancelled || (progress && progress(stage, newton ? 1.0 / (double)(n_records + 1) : 0.0, progress_data));
  for (size_t s = 0; s < n_records && !cancelled; s += threads) {
    const size_t e = s + threads < n_records ? s + threads : n_records;
    run_jobs(run_fold_job, jobs + s, sizeof jobs[0], e - s, threads);
    cancelled = progress && progress(stage, (double)(e + (newton ? 1 : 0)) / (double)(n_records + (newton ? 1 : 0)),
                                     progress_data) && e < n_records;
  }
  if (sh) shared_free(sh);
  free(sh);
  if (cancelled) return DEAP_FAIL(err, DEAP_ECANCELED, "the fit was cancelled by its progress callback");
  memset(out, 0, sizeof *out);
  deap__strlcpy(out->method, "leave-one-file-out", sizeof out->method);
  out->n_files = n_records;
  out->worst_pct = NAN;
  for (size_t i = 0; i < n_records; i++) {
    if (folds[i].rc) {
      return deap__fail(err, folds[i].rc, records[i]->path, 0, 0, NULL,
                       "refit without this file failed: %s", folds[i].err.message[0] ? folds[i].err.message : deap_strerror(folds[i].rc));
    }
    out->per_file[i] = folds[i].result;
    const double v = folds[i].result.rms_pct;
    if (isfinite(v) && !(v <= out->worst_pct)) out->worst_pct = v;
  }
  out->seconds = wall_seconds() - t0;
  return DEAP_OK;
}

/* --criterion cv: the term count whose fit has the lowest worst leave-one-file-out error, with
 * the same stopping rule as the information criteria (two term counts in a row that do not
 * improve end the search), each count's AICc beside it, and whether AICc would choose the same. */
int deap__fit_by_cv(const deap_record *const *records, size_t n_records,
                    const deap_fit_options *opt, int kmin, int kmax, deap_params *out,
                    deap_error *err) {
  if (n_records < 2)
    return DEAP_FAIL(err, DEAP_EINVAL, "--criterion cv needs two files or more (each is predicted "
                                       "from a fit of the others)");
  deap_params *p = malloc(sizeof *p);
  if (!p) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  char sel[sizeof out->prony_selection] = "";
  size_t len = 0;
  double best_cv = INFINITY, best_aicc = INFINITY;
  int best_K = -1, aicc_K = -1, worse = 0, rc = DEAP_OK;
  /* the candidates on the search's rows (deap__row_cap), the chosen count's fit on every row */
  const size_t search_cap = deap__row_cap(opt, 1);
  size_t search_used = 0;
  for (int K = kmin; K <= kmax && worse < 2; K++) {
    deap_fit_options o = *opt;
    o.prony_terms = K;
    o.max_rows_per_file = search_cap;
    o.criterion = DEAP_CRIT_AICC;
    o.prediction_error = 1;
    deap_error e;
    const int r = deap_fit(records, n_records, &o, p, &e);
    if (r && r != DEAP_ENOCONV) {
      if (best_K < 0) {
        if (err) *err = e;
        rc = r;
        break;
      }
      len += (size_t)snprintf(sel + len, sizeof sel - len, ", K=%d failed", K);
      break;
    }
    const double cv = p->prediction_error.worst_pct;
    search_used = p->rows.final_used;
    const double aicc = deap__criterion_score(DEAP_CRIT_AICC, p->cost, p->n_observations, p->n_fit_params);
    if (len + 80 < sizeof sel)
      len += (size_t)snprintf(sel + len, sizeof sel - len, "%sK=%d CV worst %.3g%% (AICc=%.6g)",
                              len ? ", " : "", K, cv, aicc);
    if (aicc < best_aicc) best_aicc = aicc, aicc_K = K;
    if (r == DEAP_OK && cv < best_cv) {
      best_cv = cv;
      best_K = K;
      worse = 0;
    } else {
      worse++;
    }
  }
  if (!rc && best_K < 0) rc = DEAP_FAIL(err, DEAP_ESOLVER, "no term count could be fitted");
  if (!rc) {
    deap_fit_options o = *opt;
    o.prony_terms = best_K;
    o.criterion = DEAP_CRIT_AICC;
    o.prediction_error = 1;
    rc = deap_fit(records, n_records, &o, out, err);
    if (search_used) {
      out->rows.search_used = search_used;
      out->rows.search_cap = search_cap;
    }
    if (len + 160 < sizeof sel)
      snprintf(sel + len, sizeof sel - len, "; chose K=%d (lowest worst CV error)%s", best_K,
               aicc_K == best_K ? "; AICc agrees" : "");
    if (aicc_K != best_K && len + 160 < sizeof sel)
      snprintf(sel + strlen(sel), sizeof sel - strlen(sel),
               "; AICc would choose K=%d: the criteria disagree", aicc_K);
    memcpy(out->prony_selection, sel, sizeof sel);
  }
  free(p);
  return rc;
}
