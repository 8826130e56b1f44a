/* Propagation of a parameter distribution through the generator simulation: the delta method
 * and Monte Carlo, both in internal coordinates where every constraint of the model holds:
 *   C_j  = s_C u_j                                  (s_C = |C10| of the centre: well scaled)
 *   g_k  = rest_k sigmoid(u),  rest_k = 1 - sum_{i<k} g_i   (stick-breaking: g_k >= 0, sum <= 1)
 *   tau_k = exp(lo + (hi - lo) sigmoid(u))          (inside the fit's window [e^lo, e^hi]; without
 *                                                    a known window tau_k = exp(u))
 * The covariance is carried over by the Jacobian of the map (first order), so at small spread the
 * two methods agree; where they do not, the output is flagged as nonlinear. Every simulation is
 * a job with an index; Monte Carlo job i draws from a generator seeded by (seed, i) and results
 * are reduced in index order, so the result is byte-identical for any thread count. */
#define _POSIX_C_SOURCE 200809L /* sysconf */
#include "deapfit/uncertainty.h"
#include "internal.h"
#include "sim_internal.h" /* the centre's fidelity plan, pinned for the samples */
#include "uq_result_internal.h"

#include <gsl/gsl_eigen.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>
#include <unistd.h>

#define NO DEAP_UQ_N_OUTPUTS
#define NL DEAP_N_LIMITS
#define MP DEAP_UQ_MAX_P
#define MAX_THREADS 64

static const char *const output_names[NO] = {
    "energy_converted_J", "energy_harvested_J", "capacitance_max_F", "capacitance_min_F",
    "power_W", "margin_rupture", "margin_breakdown", "margin_pull_in", "margin_loss_of_tension"};

const char *deap_uq_output_name(int id) { return id >= 0 && id < NO ? output_names[id] : NULL; }

const char *deap_uq_method_name(deap_uq_method m) {
  return m == DEAP_UQ_BLOCK_BOOTSTRAP ? "block-bootstrap" : "noise-only";
}

char *deap_uq_param_name(size_t i, char *buf, size_t n) {
  if (i < DEAP_YEOH_N) snprintf(buf, n, "C%zu0", i + 1);
  else snprintf(buf, n, "%s_%zu", (i - DEAP_YEOH_N) % 2 ? "tau" : "g", (i - DEAP_YEOH_N) / 2 + 1);
  return buf;
}

deap_uq_options deap_uq_default_options(void) {
  return (deap_uq_options){.n_samples = 1000,
                           .seed = 1,
                           .threads = 0,
                           .fd_step = 0.1,
                           .nonlinear_tol = 0.1,
                           .mc_reduce_tol = 0,
                           .sample_max_steps = 0,
                           .sim = deap_sim_default_options(),
                           .progress = NULL,
                           .progress_data = NULL};
}

/* ---------- internal coordinates ---------- */

typedef struct coords {
  size_t n;
  int K;
  double c_scale;     /* Pa */
  double ln_lo, ln_hi; /* tau window (log s); NAN = none */
  deap_formulation formulation;
} coords;

static double logit(double x) { return log(x) - log1p(-x); }
static double sigmoid(double u) { return u >= 0 ? 1 / (1 + exp(-u)) : exp(u) / (1 + exp(u)); }
static int has_window(const coords *c) { return isfinite(c->ln_lo) && isfinite(c->ln_hi); }

static void theta_to_u(const coords *c, const double *theta, double *u) {
  for (int j = 0; j < DEAP_YEOH_N; j++) u[j] = theta[j] / c->c_scale;
  double rest = 1;
  for (int k = 0; k < c->K; k++) {
    const double g = theta[DEAP_YEOH_N + 2 * k], tau = theta[DEAP_YEOH_N + 2 * k + 1];
    u[DEAP_YEOH_N + 2 * k] = logit(rest > 0 ? g / rest : 0);
    rest -= g;
    u[DEAP_YEOH_N + 2 * k + 1] =
        has_window(c) ? logit((log(tau) - c->ln_lo) / (c->ln_hi - c->ln_lo)) : log(tau);
  }
}

static void u_to_material(const coords *c, const double *u, deap_material *mat) {
  memset(mat, 0, sizeof *mat);
  mat->C10 = c->c_scale * u[0];
  mat->C20 = c->c_scale * u[1];
  mat->C30 = c->c_scale * u[2];
  mat->n_prony = c->K;
  mat->formulation = c->formulation;
  double rest = 1;
  for (int k = 0; k < c->K; k++) {
    mat->g[k] = rest * sigmoid(u[DEAP_YEOH_N + 2 * k]);
    rest -= mat->g[k];
    const double v = u[DEAP_YEOH_N + 2 * k + 1];
    mat->tau[k] = has_window(c) ? exp(c->ln_lo + (c->ln_hi - c->ln_lo) * sigmoid(v)) : exp(v);
  }
}

static void material_to_theta(const deap_material *m, double *theta) {
  theta[0] = m->C10;
  theta[1] = m->C20;
  theta[2] = m->C30;
  for (int k = 0; k < m->n_prony; k++) {
    theta[DEAP_YEOH_N + 2 * k] = m->g[k];
    theta[DEAP_YEOH_N + 2 * k + 1] = m->tau[k];
  }
}

/* Covariance in u: T S T^T with T = du/dtheta by central differences over the parameters that
 * vary. A coordinate whose centre sits on a constraint (infinite u) is held fixed. */
static void covariance_in_u(const coords *c, const double *theta0, const double *u0,
                            const double *S, double *Su) {
  const size_t n = c->n;
  double T[MP * MP] = {0}, th[MP], up[MP], um[MP];
  for (size_t j = 0; j < n; j++) {
    if (!(S[j * MP + j] > 0)) continue;
    memcpy(th, theta0, n * sizeof *th);
    const double h = 1e-6 * fmax(fabs(theta0[j]), sqrt(S[j * MP + j]));
    th[j] = theta0[j] + h;
    theta_to_u(c, th, up);
    th[j] = theta0[j] - h;
    theta_to_u(c, th, um);
    for (size_t i = 0; i < n; i++) {
      const double d = (up[i] - um[i]) / (2 * h);
      T[i * MP + j] = isfinite(u0[i]) && isfinite(d) ? d : 0;
    }
  }
  for (size_t i = 0; i < n; i++)
    for (size_t k = 0; k < n; k++) {
      double s = 0;
      for (size_t a = 0; a < n; a++) {
        if (T[i * MP + a] == 0) continue;
        for (size_t b = 0; b < n; b++) s += T[i * MP + a] * S[a * MP + b] * T[k * MP + b];
      }
      Su[i * MP + k] = s;
    }
}

/* Columns of L with L L^T = Su (eigenvectors scaled by sqrt of the non-negative eigenvalues). */
static int factor(size_t n, const double *Su, double *L) {
  gsl_matrix *A = gsl_matrix_alloc(n, n), *V = gsl_matrix_alloc(n, n);
  gsl_vector *ev = gsl_vector_alloc(n);
  gsl_eigen_symmv_workspace *w = gsl_eigen_symmv_alloc(n);
  int rc = !A || !V || !ev || !w ? DEAP_ENOMEM : 0;
  if (!rc) {
    for (size_t i = 0; i < n; i++)
      for (size_t j = 0; j < n; j++) gsl_matrix_set(A, i, j, 0.5 * (Su[i * MP + j] + Su[j * MP + i]));
    rc = gsl_eigen_symmv(A, ev, V, w) ? DEAP_ESOLVER : 0;
    gsl_eigen_symmv_sort(ev, V, GSL_EIGEN_SORT_VAL_DESC);
  }
  for (size_t i = 0; !rc && i < n; i++)
    for (size_t k = 0; k < n; k++) {
      const double lam = gsl_vector_get(ev, k);
      L[i * MP + k] = lam > 0 ? gsl_matrix_get(V, i, k) * sqrt(lam) : 0;
    }
  gsl_eigen_symmv_free(w);
  gsl_vector_free(ev);
  gsl_matrix_free(V);
  gsl_matrix_free(A);
  return rc;
}

/* ---------- jobs ---------- */

/* Job list: [0, n_fd) central differences (coordinate fd_coord[j/2], sign by parity), then the
 * Monte Carlo samples. */
typedef struct jobs {
  const coords *c;
  const deap_scene *scene;
  const deap_uq_options *opt;
  double u0[MP], L[MP * MP], h[MP];
  int fd_coord[MP];
  size_t n_fd, n_mc, n_jobs;
  size_t end;         /* jobs [next, end) run in the current pass */
  deap_sim_options sim_fd, sim_mc; /* options of the difference and the Monte Carlo jobs */
  sim_plan plan;       /* the centre's final fidelity plan: every job starts from it */
  const sim_plan *pin_fd, *pin_mc; /* &plan, or NULL (the scene's own plan) */
  double mc_shift[NO]; /* correction added to each Monte Carlo output (reduce_mc), else 0 */
  double *y;          /* n_jobs x NO outputs */
  unsigned char *crossed; /* n_jobs x NL */
  unsigned char *over_budget; /* n_jobs: the job stopped at its step budget */
  int *status;
  atomic_size_t next, done;
  atomic_int cancel;
  atomic_size_t mc_failed; /* Monte Carlo samples that failed so far */
  size_t mc_fail_limit;    /* past it no interval can rest on DEAP_UQ_MIN_SAMPLE_SHARE: stop */
  atomic_int hopeless;     /* set once mc_failed passed mc_fail_limit */
  int threads;
} jobs;

static uint64_t splitmix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

static void job_u(const jobs *J, size_t i, gsl_rng *rng, double *u) {
  const size_t n = J->c->n;
  memcpy(u, J->u0, n * sizeof *u);
  if (i < J->n_fd) { /* no draw: rng may be NULL */
    const int j = J->fd_coord[i / 2];
    u[j] += (i % 2 ? -1 : 1) * J->h[j];
    return;
  }
  const uint64_t s = splitmix64(splitmix64((uint64_t)J->opt->seed) ^ (uint64_t)(i - J->n_fd));
  gsl_rng_set(rng, (unsigned long)(s ? s : 1));
  double z[MP];
  for (size_t k = 0; k < n; k++) z[k] = gsl_ran_gaussian_ziggurat(rng, 1.0);
  for (size_t a = 0; a < n; a++)
    for (size_t k = 0; k < n; k++) u[a] += J->L[a * MP + k] * z[k];
}

/* Simulate material mat, starting from fidelity plan pin (NULL: the scene's; the plan that ran
 * into used unless NULL); outputs and limit flags into y[NO], crossed[NL]; returns the status.
 * Starting a sample from the centre's final plan skips the reduced trial run that the centre
 * already showed too coarse (half the cost of a dynamic sample); a sample whose own bounds ask
 * for more is still re-run with it, exactly as deap_simulate would. */
static int run_one(const deap_material *mat, const deap_scene *scene, const deap_sim_options *so,
                   const sim_plan *pin, sim_plan *used, deap_sim_result *r, double *y,
                   unsigned char *crossed, deap_error *err) {
  int rc = deap__simulate_plan(mat, scene, so, pin, used, r, err);
  for (int o = 0; o < NO; o++) y[o] = NAN;
  for (int l = 0; l < NL; l++) crossed[l] = 0;
  if (rc && rc != DEAP_EUNSTABLE) return rc;
  for (int l = 0; l < NL; l++) {
    crossed[l] = r->margin[l] < 0 || (l == DEAP_LIMIT_PULL_IN && rc == DEAP_EUNSTABLE);
    y[DEAP_UQ_MARGIN0 + l] = r->margin[l];
  }
  if (rc) return rc;
  y[DEAP_UQ_ENERGY_CONVERTED] = r->energy_converted_J;
  y[DEAP_UQ_ENERGY_HARVESTED] = r->energy_harvested_J;
  y[DEAP_UQ_CMAX] = r->capacitance_max_F;
  y[DEAP_UQ_CMIN] = r->capacitance_min_F;
  y[DEAP_UQ_POWER] = r->power_W;
  return 0;
}

typedef struct worker_arg {
  jobs *J;
  int first; /* the calling thread: reports progress */
} worker_arg;

static int worker(void *arg) {
  const worker_arg *wa = arg;
  jobs *J = wa->J;
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  deap_sim_result *r = malloc(sizeof *r);
  if (!rng || !r) {
    gsl_rng_free(rng);
    free(r);
    atomic_store(&J->cancel, DEAP_ENOMEM);
    return 0;
  }
  for (;;) {
    if (atomic_load(&J->cancel) || atomic_load(&J->hopeless)) break;
    const size_t i = atomic_fetch_add(&J->next, 1);
    if (i >= J->end) break;
    const deap_sim_options so = i < J->n_fd ? J->sim_fd : J->sim_mc;
    const sim_plan *pin = i < J->n_fd ? J->pin_fd : J->pin_mc;
    double u[MP];
    deap_material mat;
    job_u(J, i, rng, u);
    u_to_material(J->c, u, &mat);
    deap_error e;
    J->status[i] = run_one(&mat, J->scene, &so, pin, NULL, r, J->y + i * NO, J->crossed + i * NL, &e);
    J->over_budget[i] = J->status[i] == DEAP_ENOCONV && so.max_steps > 0 && r->steps >= so.max_steps;
    if (i >= J->n_fd && J->status[i] && J->status[i] != DEAP_EUNSTABLE &&
        atomic_fetch_add(&J->mc_failed, 1) + 1 > J->mc_fail_limit)
      atomic_store(&J->hopeless, 1);
    const size_t d = atomic_fetch_add(&J->done, 1) + 1;
    if (wa->first && J->opt->progress &&
        J->opt->progress("propagating uncertainty", (double)d / (double)J->n_jobs,
                         J->opt->progress_data))
      atomic_store(&J->cancel, DEAP_ECANCELED);
  }
  free(r);
  gsl_rng_free(rng);
  return 0;
}

/* Run jobs [begin, end) on the threads. */
static int run_jobs(jobs *J, size_t begin, size_t end) {
  atomic_store(&J->next, begin);
  J->end = end;
  int T = J->threads;
  if (T <= 0) {
    const long c = sysconf(_SC_NPROCESSORS_ONLN);
    T = c > 0 ? (int)c : 1;
  }
  if (T > MAX_THREADS) T = MAX_THREADS;
  if ((size_t)T > end - begin) T = end > begin ? (int)(end - begin) : 1;
  thrd_t th[MAX_THREADS];
  worker_arg wa[MAX_THREADS];
  int started = 0;
  for (int t = 1; t < T; t++) {
    wa[t] = (worker_arg){.J = J, .first = 0};
    if (thrd_create(&th[t], worker, &wa[t]) != thrd_success) break;
    started = t;
  }
  wa[0] = (worker_arg){.J = J, .first = 1};
  worker(&wa[0]);
  for (int t = 1; t <= started; t++) thrd_join(th[t], NULL);
  return atomic_load(&J->cancel);
}

/* ---------- statistics ---------- */

static int cmp_double(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double percentile(const double *sorted, size_t n, double q) {
  const double pos = q * (double)(n - 1);
  const size_t i = (size_t)pos;
  if (i + 1 >= n) return sorted[n - 1];
  return sorted[i] + (pos - (double)i) * (sorted[i + 1] - sorted[i]);
}

static void mc_stats(const jobs *J, int o, double *scratch, deap_uq_output *out) {
  size_t m = 0;
  for (size_t i = 0; i < J->n_mc; i++) {
    const double v = J->y[(J->n_fd + i) * NO + o];
    if (isfinite(v)) scratch[m++] = v;
  }
  out->n_valid = m;
  out->mean_mc = out->sd_mc = out->ci95_mc[0] = out->ci95_mc[1] = NAN;
  /* an interval of the survivors alone would describe the samples that happened to simulate */
  out->too_few_samples = J->n_mc > 0 && (double)m < DEAP_UQ_MIN_SAMPLE_SHARE * (double)J->n_mc;
  if (atomic_load(&J->hopeless)) { /* stopped early: which samples ran depends on the threads */
    out->n_valid = 0;
    out->too_few_samples = 1;
  }
  if (m < 2 || out->too_few_samples) return;
  double mean = 0, m2 = 0;
  for (size_t i = 0; i < m; i++) {
    const double d = scratch[i] - mean;
    mean += d / (double)(i + 1);
    m2 += d * (scratch[i] - mean);
  }
  out->mean_mc = mean;
  out->sd_mc = sqrt(m2 / (double)(m - 1));
  qsort(scratch, m, sizeof *scratch, cmp_double);
  out->ci95_mc[0] = percentile(scratch, m, 0.025);
  out->ci95_mc[1] = percentile(scratch, m, 0.975);
}

/* Delta-method variance of output o and the shares of the parameters (physical index). */
static void delta_stats(const jobs *J, const double *Su, int o, deap_uq_output *out) {
  const size_t n = J->c->n, nf = J->n_fd / 2;
  double s[MP] = {0};
  out->sd_delta = NAN;
  out->n_top = 0;
  for (size_t a = 0; a < nf; a++) {
    const int j = J->fd_coord[a];
    const double yp = J->y[(2 * a) * NO + o], ym = J->y[(2 * a + 1) * NO + o];
    if (!isfinite(yp) || !isfinite(ym)) return;
    s[j] = (yp - ym) / (2 * J->h[j]);
  }
  double Ss[MP] = {0}, var = 0;
  for (size_t i = 0; i < n; i++) {
    for (size_t k = 0; k < n; k++) Ss[i] += Su[i * MP + k] * s[k];
    var += s[i] * Ss[i];
  }
  out->sd_delta = sqrt(fmax(var, 0));
  if (!(var > 0)) return;
  double share[MP];
  int used[MP] = {0};
  for (size_t i = 0; i < n; i++) share[i] = s[i] * Ss[i] / var;
  for (int t = 0; t < DEAP_UQ_TOP; t++) {
    int best = -1;
    for (size_t i = 0; i < n; i++)
      if (!used[i] && share[i] > 0 && (best < 0 || share[i] > share[best])) best = (int)i;
    if (best < 0) break;
    used[best] = 1;
    out->top_param[t] = best;
    out->top_share[t] = share[best];
    out->n_top = t + 1;
  }
}

/* The flag: disagreement beyond nonlinear_tol plus the sampling noise of the Monte Carlo. */
static int disagree(const deap_uq_output *o, double tol) {
  if (!(o->n_valid > 2) || !isfinite(o->sd_delta) || !isfinite(o->sd_mc)) return 0;
  const double n = (double)o->n_valid;
  if (o->sd_delta == 0 || o->sd_mc == 0) return o->sd_delta != o->sd_mc;
  const double sd_noise = 2 * sqrt(1 / (2 * (n - 1))), mean_noise = 2 / sqrt(n);
  return fabs(o->sd_mc / o->sd_delta - 1) > tol + sd_noise ||
         fabs(o->mean_mc - o->value) / o->sd_mc > tol + mean_noise;
}

/* ---------- extrapolation ---------- */

static void extrapolation(const deap_param_dist *d, const deap_scene *scene,
                          const deap_sim_result *r, deap_uq_extrapolation *x);

void deap_uq_check_range(const deap_param_dist *d, const deap_scene *scene, deap_sim_result *r,
                         deap_uq_extrapolation *x) {
  deap_uq_extrapolation tmp;
  if (!x) x = &tmp;
  extrapolation(d, scene, r, x);
  r->range_checked = 1;
  r->range_extrapolated = x->extrapolated;
  deap__strlcpy(r->range_note, x->note, sizeof r->range_note);
}

static void extrapolation(const deap_param_dist *d, const deap_scene *scene,
                          const deap_sim_result *r, deap_uq_extrapolation *x) {
  const deap_mode sm = DEAP_MODE_EQUIBIAXIAL; /* the membrane is stretched equibiaxially */
  x->scene_stretch_max = isfinite(r->stretch_max) ? r->stretch_max : deap_scene_lmax(scene);
  x->scene_I1_max = deap_mode_get(sm)->I1(x->scene_stretch_max);
  x->fitted_stretch_max = x->fitted_I1_max = NAN;
  int best = -1;
  for (int m = 0; m < DEAP_N_MODES; m++) {
    const double l = d->fitted_stretch_max[m];
    if (!isfinite(l)) continue;
    const double I1 = deap_mode_get((deap_mode)m)->I1(l);
    if (!(I1 <= x->fitted_I1_max)) {
      x->fitted_I1_max = I1;
      x->fitted_stretch_max = l;
      best = m;
    }
  }
  x->scene_mode_tested = isfinite(d->fitted_stretch_max[sm]);
  const int known = best >= 0;
  x->extrapolated = !known || !x->scene_mode_tested || x->scene_I1_max > x->fitted_I1_max * (1 + 1e-9) ||
                    x->scene_stretch_max > d->fitted_stretch_max[sm] * (1 + 1e-9);
  if (!known)
    snprintf(x->note, sizeof x->note, "the tested stretch range is unknown (no test statistics in "
             "the parameter set): the scene's equibiaxial stretch %.3g may be an extrapolation",
             x->scene_stretch_max);
  else if (x->extrapolated)
    snprintf(x->note, sizeof x->note,
             "extrapolation: the scene stretches the film equibiaxially to %.3g (I1 = %.3g); the fit "
             "saw %s stretch up to %.3g (I1 = %.3g)%s. The intervals cover the parameter "
             "uncertainty only, not the model's error out there",
             x->scene_stretch_max, x->scene_I1_max, deap_mode_get((deap_mode)best)->name,
             x->fitted_stretch_max, x->fitted_I1_max,
             x->scene_mode_tested ? "" : " and no equibiaxial test");
  else
    snprintf(x->note, sizeof x->note, "inside the tested range (equibiaxial to %.3g)",
             d->fitted_stretch_max[sm]);
}

/* ---------- driver ---------- */

/* The Monte Carlo may run quasi-static (the dynamic cycle costs ~15x more): every sample is then
 * corrected by the centre's inertia effect (dynamic - quasi-static, per output), a first-order
 * multi-fidelity correction. What it leaves out is the change of the inertia effect over the
 * parameter spread; its sd, by the delta method on the difference pairs already simulated
 * dynamically plus their quasi-static twins, must stay below mc_reduce_tol of each output's sd.
 * A scene that pins quasi-static and ran dynamic (its fidelity bound undid the pin) is reduced
 * the same way: without it each of the samples would undo the pin again. */
static void reduce_mc(const deap_param_dist *d, const deap_scene *scene, const deap_uq_options *o,
                      const double *Su, deap_uq_result *res, jobs *J) {
  res->mc_reduction_shift = NAN;
  if (!(o->mc_reduce_tol > 0) || res->centre.quasi_static || o->sim.full ||
      o->sim.dynamics != DEAP_DYNAMICS_AUTO || scene->dynamics == DEAP_DYNAMICS_DYNAMIC)
    return;
  deap_sim_options so = J->sim_mc;
  so.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  deap_sim_result *r = malloc(sizeof *r);
  double *yq = malloc((J->n_fd + 1) * NO * sizeof *yq);
  unsigned char x[NL];
  deap_error e;
  int ok = r && yq && !run_one(&d->material, scene, &so, NULL, NULL, r, yq + J->n_fd * NO, x, &e);
  for (size_t i = 0; ok && i < J->n_fd; i++) {
    double u[MP];
    deap_material mat;
    job_u(J, i, NULL, u);
    u_to_material(J->c, u, &mat);
    ok = !run_one(&mat, scene, &so, NULL, NULL, r, yq + i * NO, x, &e);
  }
  double worst = 0;
  for (int k = 0; ok && k < NO; k++) {
    const deap_uq_output *out = &res->out[k];
    if (!isfinite(out->value)) continue;
    double g[MP] = {0}, var = 0;
    for (size_t a = 0; a < J->n_fd / 2; a++) {
      const int j = J->fd_coord[a];
      const double sp = J->y[2 * a * NO + k] - yq[2 * a * NO + k];
      const double sm = J->y[(2 * a + 1) * NO + k] - yq[(2 * a + 1) * NO + k];
      g[j] = (sp - sm) / (2 * J->h[j]);
    }
    for (size_t i = 0; i < J->c->n; i++)
      for (size_t l = 0; l < J->c->n; l++) var += g[i] * Su[i * MP + l] * g[l];
    const double sd_shift = sqrt(fmax(var, 0));
    const double ref = out->sd_delta > 0 ? out->sd_delta : 1e-9 * fabs(out->value);
    if (!isfinite(sd_shift) || !(ref > 0)) ok = sd_shift == 0;
    else if (!(sd_shift / ref <= worst)) worst = sd_shift / ref;
  }
  if (ok) {
    res->mc_reduction_shift = worst;
    if (worst <= o->mc_reduce_tol) {
      J->sim_mc = so;
      J->pin_mc = NULL; /* quasi-static: the scene's own plan */
      res->mc_quasi_static = 1;
      for (int k = 0; k < NO; k++) {
        const double c = res->out[k].value - yq[J->n_fd * NO + k];
        J->mc_shift[k] = isfinite(c) ? c : 0;
      }
    }
  }
  free(yq);
  free(r);
}

static int setup(const deap_param_dist *d, const deap_uq_options *opt, coords *c, jobs *J,
                 double *Su, deap_error *err) {
  *c = (coords){.n = deap_material_n_params(&d->material), .K = d->material.n_prony,
                .c_scale = fabs(d->material.C10) > 0 ? fabs(d->material.C10) : 1,
                .ln_lo = log(d->tau_window_s[0]), .ln_hi = log(d->tau_window_s[1]),
                .formulation = d->material.formulation};
  if (!(d->tau_window_s[1] > d->tau_window_s[0] && d->tau_window_s[0] > 0)) c->ln_lo = c->ln_hi = NAN;
  if (c->n != d->n || c->n > MP)
    return DEAP_FAIL(err, DEAP_EINVAL, "the distribution has %zu parameters, the material %zu", d->n, c->n);
  if (!(opt->n_samples >= 0) || !(opt->fd_step > 0) || !(opt->nonlinear_tol > 0))
    return DEAP_FAIL(err, DEAP_EINVAL, "uncertainty options: n_samples >= 0, fd_step > 0 and "
                                       "nonlinear_tol > 0 are required");
  double theta[MP];
  material_to_theta(&d->material, theta);
  theta_to_u(c, theta, J->u0);
  for (size_t i = 0; i < c->n; i++)
    if (!isfinite(theta[i]))
      return DEAP_FAIL(err, DEAP_EINVAL, "parameter %zu of the distribution's centre is not finite", i);
  if (has_window(c))
    for (int k = 0; k < c->K; k++)
      if (!isfinite(J->u0[DEAP_YEOH_N + 2 * k + 1])) { /* centre outside its window: drop it */
        c->ln_lo = c->ln_hi = NAN;
        theta_to_u(c, theta, J->u0);
        break;
      }
  covariance_in_u(c, theta, J->u0, d->covariance, Su);
  for (size_t i = 0; i < c->n; i++)
    if (isfinite(J->u0[i]) && Su[i * MP + i] > 0) {
      J->h[i] = opt->fd_step * sqrt(Su[i * MP + i]);
      J->fd_coord[J->n_fd / 2] = (int)i;
      J->n_fd += 2;
    }
  int rc = factor(c->n, Su, J->L);
  if (rc) return DEAP_FAIL(err, rc, "eigen-decomposition of the parameter covariance failed");
  J->c = c;
  J->opt = opt;
  J->n_mc = (size_t)opt->n_samples;
  J->n_jobs = J->n_fd + J->n_mc;
  J->threads = opt->threads;
  return 0;
}

int deap_uq_propagate(const deap_param_dist *dist, const deap_scene *scene,
                      const deap_uq_options *opt, deap_uq_result *res, deap_error *err) {
  deap_uq_options o = opt ? *opt : deap_uq_default_options();
  deap__gsl_quiet();
  memset(res, 0, sizeof *res);
  coords c;
  jobs *J = calloc(1, sizeof *J);
  double *Su = calloc(MP * MP, sizeof *Su);
  int rc = !J || !Su ? DEAP_FAIL(err, DEAP_ENOMEM, "out of memory") : 0;
  if (!rc) rc = setup(dist, &o, &c, J, Su, err);
  if (!rc) {
    J->scene = scene;
    double y0[NO];
    unsigned char x0[NL];
    deap_sim_options so = o.sim;
    so.trajectory = NULL;
    so.buffer = NULL;
    res->centre_status = run_one(&dist->material, scene, &so, NULL, &J->plan, &res->centre, y0, x0, err);
    J->pin_fd = J->pin_mc = &J->plan;
    if (res->centre_status && res->centre_status != DEAP_EUNSTABLE) rc = res->centre_status;
    for (int k = 0; k < NO; k++) res->out[k].value = y0[k];
  }
  if (!rc) {
    J->y = malloc(J->n_jobs * NO * sizeof *J->y + 1);
    J->crossed = malloc(J->n_jobs * NL + 1);
    J->status = malloc(J->n_jobs * sizeof *J->status + 1);
    J->over_budget = calloc(J->n_jobs + 1, 1);
    if (!J->y || !J->crossed || !J->status || !J->over_budget) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    for (size_t i = 0; !rc && i < J->n_jobs; i++) { /* a job never run (stopped early): no value */
      J->status[i] = DEAP_ESTOPPED;
      for (int k = 0; k < NO; k++) J->y[i * NO + k] = NAN;
      for (int l = 0; l < NL; l++) J->crossed[i * NL + l] = 0;
    }
    J->mc_fail_limit = (size_t)floor((1 - DEAP_UQ_MIN_SAMPLE_SHARE) * (double)J->n_mc + 1e-9);
  }
  if (!rc) {
    J->sim_fd = o.sim;
    J->sim_fd.trajectory = NULL;
    J->sim_fd.buffer = NULL;
    J->sim_fd.buffer_len = 0;
    /* The centre's dynamic run exceeded its step budget and the centre is quasi-static with its
     * inertia bound: every job stays quasi-static on that plan, as asked (each would otherwise
     * spend the budget again before giving up). */
    if (res->centre.dynamic_steps_refused > 0) J->sim_fd.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
    /* every job's budget: a sample far out in the distribution (a near-singular film, a huge
     * variance) may otherwise integrate for minutes; over it, it is counted and left out */
    const long auto_steps = 100 * res->centre.steps;
    res->sample_max_steps = o.sample_max_steps < 0 ? 0
                            : o.sample_max_steps > 0 ? o.sample_max_steps
                            : auto_steps > DEAP_UQ_SAMPLE_MIN_STEPS ? auto_steps : DEAP_UQ_SAMPLE_MIN_STEPS;
    J->sim_fd.max_steps = res->sample_max_steps;
    J->sim_mc = J->sim_fd;
    rc = run_jobs(J, 0, J->n_fd);
  }
  for (int k = 0; !rc && k < NO; k++) delta_stats(J, Su, k, &res->out[k]);
  if (!rc && J->n_mc > 0) {
    reduce_mc(dist, scene, &o, Su, res, J);
    rc = run_jobs(J, J->n_fd, J->n_jobs);
  }
  for (size_t i = J ? J->n_fd : 0; !rc && res->mc_quasi_static && i < J->n_jobs; i++) {
    double *y = J->y + i * NO;
    for (int k = 0; k < NO; k++) y[k] += J->mc_shift[k];
    for (int l = 0; l < NL; l++)
      J->crossed[i * NL + l] = y[DEAP_UQ_MARGIN0 + l] < 0 ||
                               (l == DEAP_LIMIT_PULL_IN && J->status[i] == DEAP_EUNSTABLE);
  }
  if (rc)
    DEAP_FAIL(err, rc, rc == DEAP_ECANCELED ? "uncertainty propagation cancelled by the caller"
                                            : "out of memory");
  double *scratch = rc ? NULL : malloc((J->n_mc + 1) * sizeof *scratch);
  if (!rc && !scratch) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (!rc) {
    res->method = dist->method;
    res->n_params = c.n;
    res->n_samples = (int)J->n_mc;
    res->stopped_early = atomic_load(&J->hopeless);
    for (size_t i = 0; i < J->n_mc; i++) {
      const int s = J->status[J->n_fd + i];
      if (s && s != DEAP_EUNSTABLE) res->n_failed++;
      if (s == DEAP_ENOCONV && J->over_budget[J->n_fd + i]) res->n_over_budget++;
      for (int l = 0; l < NL; l++) res->limit_fraction[l] += J->crossed[(J->n_fd + i) * NL + l];
    }
    for (int l = 0; l < NL; l++) res->limit_fraction[l] = J->n_mc ? res->limit_fraction[l] / (double)J->n_mc : NAN;
    if (res->stopped_early) { /* which samples ran depends on the threads: state only the bound */
      res->n_failed = (int)J->mc_fail_limit + 1;
      res->n_over_budget = 0;
      for (int l = 0; l < NL; l++) res->limit_fraction[l] = NAN;
    }
    if (o.samples) memcpy(o.samples, J->y + J->n_fd * NO, J->n_mc * NO * sizeof *J->y);
    for (int k = 0; k < NO; k++) {
      deap_uq_output *out = &res->out[k];
      mc_stats(J, k, scratch, out);
      out->nonlinear = disagree(out, o.nonlinear_tol);
    }
    extrapolation(dist, scene, &res->centre, &res->extrapolation);
  }
  free(scratch);
  if (J) {
    free(J->y);
    free(J->crossed);
    free(J->status);
    free(J->over_budget);
  }
  free(J);
  free(Su);
  return rc;
}
