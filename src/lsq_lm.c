/* The "lm" least-squares backend: dense Levenberg-Marquardt on the normal equations, made for
 * tall problems with few parameters (n >> p, p <= DEAP_LSQ_MAX_PARAMS).
 *
 * Per iteration: one Jacobian callback (which also fills r), then J^T J and J^T r in one pass
 * over J, then for each trial damping mu a p x p solve of (J^T J + mu D^2) h = -J^T r and one
 * residual callback at x + h. Nothing of size n is allocated after the single block at the start,
 * and J is never copied.
 *
 * Damping: Nielsen's update (H. B. Nielsen, "Damping parameter in Marquardt's method", IMM DTU
 * report IMM-REP-1999-05; also Madsen, Nielsen & Tingleff, "Methods for non-linear least squares
 * problems", 2004, sec. 3.2) rather than More's (1978) trust radius: the damped system is solved
 * once per trial instead of iterating on the secular equation for a radius, the gain ratio rho
 * drives mu continuously (no 1/4-3/4 jumps), and it is the rule GSL's "lm" trust-region
 * subproblem also uses, so both backends behave alike. One change: on an accepted step mu shrinks
 * by max(1 - (2 rho - 1)^3, LM_SHRINK_MIN) with LM_SHRINK_MIN = 1e-6 instead of Nielsen's 1/3, so
 * that where the quadratic model is exact (rho = 1, a linear problem) the iteration becomes
 * Gauss-Newton at once and a linear problem converges in 2-3 Jacobian evaluations.
 *
 * Scaling: More's D, D_j^2 = the largest (J^T J)_jj seen so far (J. J. More, "The
 * Levenberg-Marquardt algorithm: implementation and theory", Lecture Notes in Math. 630, 1978),
 * which makes the iteration invariant under a rescaling of the parameters.
 *
 * Robustness: the normal equations square the condition number. Each damped system is factored in
 * the scaled variables (unit diagonal up to mu) by Cholesky, and its reciprocal condition number
 * estimated (GSL's 1-norm estimator); when Cholesky fails or rcond < LM_RCOND_MIN the step comes
 * instead from a Householder QR of J (computed once per Jacobian, in place) followed by a small
 * QR of [R; sqrt(mu) D] (More's qrsolv idea), accurate to cond(J) instead of cond(J)^2. So an
 * ill-conditioned fit (a sum of exponentials) still converges to full accuracy. */
#include "deapfit/lsq.h"
#include "internal.h"
#include "lsq_backend.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_permutation.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Initial damping relative to D^2 (D^2 = diag J^T J at the start): small, so that a nearly linear
 * problem is solved almost by Gauss-Newton from the first step (Madsen et al. 2004 suggest
 * 1e-6..1e-3 times max diag for a good start). */
#define LM_MU0 1e-4
/* Smallest factor mu shrinks by on a very good step (see the header comment). */
#define LM_SHRINK_MIN 1e-6
/* mu stays in [LM_MU_MIN, LM_MU_MAX]: below it the step is Gauss-Newton to roundoff, above it
 * the step is smaller than the resolution of x. */
#define LM_MU_MIN 1e-20
#define LM_MU_MAX 1e30
/* Consecutive rejected trial steps that end the solve (GSL's limit for GSL_ENOPROG). */
#define LM_MAX_REJECTS 15
/* Scaled damped systems with a reciprocal 1-norm condition number below this are solved by QR:
 * a Cholesky step then has a relative error around eps / rcond = 1e-4, still a contraction,
 * but the QR step is accurate to sqrt of that. */
#define LM_RCOND_MIN 1e-12
/* Rows per partial sum of J^T J: two-level summation bounds the rounding error growth by
 * (LM_BLOCK_ROWS + n / LM_BLOCK_ROWS) eps instead of n eps, for free. */
#define LM_BLOCK_ROWS 256

/* Everything a solve needs, carved from one allocation. */
typedef struct lm_work {
  const deap_lsq_problem *pb;
  const deap_lsq_options *opt;
  size_t n, p;
  double *J;        /* n x p row-major, at x (destroyed by the QR fallback) */
  double *r;        /* n, residuals at x */
  double *r_trial;  /* n, residuals at the trial point; also the Q^T r scratch */
  double *fd_work;  /* finite-difference scratch, NULL for analytic Jacobians */
  double *A;        /* p x p, J^T J (full symmetric) */
  double *g;        /* p, J^T r */
  double *D2;       /* p, More scaling squared (0 = not yet seen a nonzero column) */
  double *D;        /* p, sqrt(D2), 1 for a column never seen nonzero */
  double *S;        /* p x p, scaled damped matrix, then its Cholesky factor */
  double *R_aug;    /* 2p x p, [R; sqrt(mu) D] for the QR step */
  double *b_aug;    /* 2p, right-hand side of the QR step, then its residual */
  double *res_aug;  /* 2p */
  double *tau_aug;  /* p */
  double *tau_J;    /* p, Householder coefficients of the QR of J */
  double *qtr;      /* p, first p entries of Q^T r */
  double *rhs;      /* p */
  double *h;        /* p, the step */
  double *x_trial;  /* p */
  double *chol_work; /* 3p, for the condition estimate */
  int qr_ready;     /* the QR of J at x is in J (J itself is gone) */
  int J_valid;      /* J holds the Jacobian at x */
  int n_residual;   /* residual calls, finite differences included */
  int n_jacobian;
} lm_work;

static size_t small_doubles(size_t p) { return 5 * p * p + 18 * p; }

static int lm_alloc(lm_work *w, double **block) {
  const size_t n = w->n, p = w->p;
  const size_t fd = w->opt->jacobian == DEAP_JAC_ANALYTIC ? 0 : deap__lsq_numeric_work_size(w->pb);
  /* n p + 2 n + small + fd doubles; the checks keep the product from wrapping */
  if (n > ((size_t)-1 / sizeof(double) - small_doubles(p) - fd) / (p + 2)) return DEAP_ENOMEM;
  double *m = malloc((n * (p + 2) + small_doubles(p) + fd) * sizeof *m);
  if (!m) return DEAP_ENOMEM;
  *block = m;
  w->J = m, m += n * p;
  w->r = m, m += n;
  w->r_trial = m, m += n;
  w->A = m, m += p * p;
  w->S = m, m += p * p;
  w->R_aug = m, m += 2 * p * p;
  w->b_aug = m, m += 2 * p;
  w->res_aug = m, m += 2 * p;
  w->g = m, m += p;
  w->D2 = m, m += p;
  w->D = m, m += p;
  w->tau_aug = m, m += p;
  w->tau_J = m, m += p;
  w->qtr = m, m += p;
  w->rhs = m, m += p;
  w->h = m, m += p;
  w->x_trial = m, m += p;
  w->chol_work = m, m += 3 * p;
  w->fd_work = fd ? m : NULL;
  memset(w->D2, 0, p * sizeof *w->D2);
  return DEAP_OK;
}

/* 1/2 sum r_i^2 by a plain sum (inf or NaN if any residual is). */
static double half_sum_squares(const double *r, size_t n) {
  double sum = 0.0;
  for (size_t i = 0; i < n; i++) sum += r[i] * r[i];
  return 0.5 * sum;
}

/* A += J^T J (lower triangle) and g += J^T r over `rows` rows of J, through local partial sums.
 * static inline with a constant p (see normal_equations) lets the compiler unroll the row and
 * keep the partial sums in registers. */
static inline void accumulate(const double *restrict J, const double *restrict r, size_t rows,
                              size_t p, double *restrict A, double *restrict g) {
  double a_blk[DEAP_LSQ_MAX_PARAMS * (DEAP_LSQ_MAX_PARAMS + 1) / 2];
  double g_blk[DEAP_LSQ_MAX_PARAMS];
  const size_t tri = p * (p + 1) / 2;
  for (size_t start = 0; start < rows; start += LM_BLOCK_ROWS) {
    const size_t end = rows - start > LM_BLOCK_ROWS ? start + LM_BLOCK_ROWS : rows;
    for (size_t k = 0; k < tri; k++) a_blk[k] = 0.0;
    for (size_t a = 0; a < p; a++) g_blk[a] = 0.0;
    for (size_t i = start; i < end; i++) {
      const double *Ji = J + i * p;
      const double ri = r[i];
      size_t k = 0;
      for (size_t a = 0; a < p; a++) {
        const double va = Ji[a];
        g_blk[a] += va * ri;
        for (size_t b = 0; b <= a; b++) a_blk[k++] += va * Ji[b];
      }
    }
    size_t k = 0;
    for (size_t a = 0; a < p; a++) {
      g[a] += g_blk[a];
      for (size_t b = 0; b <= a; b++) A[a * p + b] += a_blk[k++];
    }
  }
}

/* J^T J (full symmetric) into A and J^T r into g, one pass over J. */
static void normal_equations(const double *J, const double *r, size_t n, size_t p, double *A,
                             double *g) {
  memset(A, 0, p * p * sizeof *A);
  memset(g, 0, p * sizeof *g);
  switch (p) {
    /* constant p for the common small sizes (Yeoh: 3; QLV: 3 + 2K) */
    case 1: accumulate(J, r, n, 1, A, g); break;
    case 2: accumulate(J, r, n, 2, A, g); break;
    case 3: accumulate(J, r, n, 3, A, g); break;
    case 4: accumulate(J, r, n, 4, A, g); break;
    case 5: accumulate(J, r, n, 5, A, g); break;
    case 6: accumulate(J, r, n, 6, A, g); break;
    case 7: accumulate(J, r, n, 7, A, g); break;
    case 8: accumulate(J, r, n, 8, A, g); break;
    case 9: accumulate(J, r, n, 9, A, g); break;
    default: accumulate(J, r, n, p, A, g); break;
  }
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b < a; b++) A[b * p + a] = A[a * p + b];
}

/* Jacobian (and residuals) at x into w->J, w->r. Returns the callback's status (0 = fine). */
static int eval_jacobian(lm_work *w, const double *x, const char **which) {
  const deap_lsq_problem *pb = w->pb;
  w->n_jacobian++;
  w->qr_ready = 0;
  w->J_valid = 0;
  int rc;
  if (w->opt->jacobian == DEAP_JAC_ANALYTIC) {
    *which = "jacobian";
    rc = pb->jacobian(x, w->r, w->J, pb->user_data);
  } else {
    *which = "residual";
    w->n_residual++;
    rc = pb->residual(x, w->r, pb->user_data);
    if (!rc)
      rc = deap__lsq_numeric_jacobian(pb, w->opt->jacobian, x, w->r, w->J, w->fd_work,
                                     &w->n_residual);
  }
  if (!rc) w->J_valid = 1;
  return rc;
}

/* QR of J in place and the first p entries of Q^T r, once per Jacobian. */
static int prepare_qr(lm_work *w) {
  if (w->qr_ready) return GSL_SUCCESS;
  gsl_matrix_view J = gsl_matrix_view_array(w->J, w->n, w->p);
  gsl_vector_view tau = gsl_vector_view_array(w->tau_J, w->p);
  w->J_valid = 0;
  int status = gsl_linalg_QR_decomp(&J.matrix, &tau.vector);
  if (status) return status;
  memcpy(w->r_trial, w->r, w->n * sizeof *w->r);
  gsl_vector_view v = gsl_vector_view_array(w->r_trial, w->n);
  status = gsl_linalg_QR_QTvec(&J.matrix, &tau.vector, &v.vector);
  if (status) return status;
  memcpy(w->qtr, w->r_trial, w->p * sizeof *w->qtr);
  w->qr_ready = 1;
  return GSL_SUCCESS;
}

/* The damped step h: min |J h + r|^2 + mu |D h|^2, and the reduction of the quadratic model it
 * predicts, 1/2 |J h|^2 + mu |D h|^2 (>= 0 by construction). Returns 0, or nonzero when neither
 * factorisation succeeded. */
static int damped_step(lm_work *w, double mu, double *predicted) {
  const size_t p = w->p;
  const double *D = w->D;
  int use_qr = w->qr_ready;
  if (!use_qr) {
    /* Cholesky of D^-1 (A + mu D^2) D^-1 = D^-1 A D^-1 + mu I. */
    for (size_t a = 0; a < p; a++) {
      for (size_t b = 0; b <= a; b++) w->S[a * p + b] = w->A[a * p + b] / (D[a] * D[b]);
      w->S[a * p + a] += mu;
    }
    gsl_matrix_view S = gsl_matrix_view_array(w->S, p, p);
    double rcond = 0.0;
    gsl_vector_view work = gsl_vector_view_array(w->chol_work, 3 * p);
    if (gsl_linalg_cholesky_decomp1(&S.matrix) != GSL_SUCCESS ||
        gsl_linalg_cholesky_rcond(&S.matrix, &rcond, &work.vector) != GSL_SUCCESS ||
        !(rcond >= LM_RCOND_MIN)) {
      use_qr = 1;
    } else {
      for (size_t a = 0; a < p; a++) w->rhs[a] = -w->g[a] / D[a];
      gsl_vector_view rhs = gsl_vector_view_array(w->rhs, p);
      gsl_vector_view y = gsl_vector_view_array(w->h, p);
      if (gsl_linalg_cholesky_solve(&S.matrix, &rhs.vector, &y.vector) != GSL_SUCCESS)
        use_qr = 1;
      else
        for (size_t a = 0; a < p; a++) w->h[a] /= D[a];
    }
    if (!use_qr) {
      double hAh = 0.0, dh2 = 0.0;
      for (size_t a = 0; a < p; a++) {
        double row = 0.0;
        for (size_t b = 0; b < p; b++) row += w->A[a * p + b] * w->h[b];
        hAh += w->h[a] * row;
        dh2 += D[a] * D[a] * w->h[a] * w->h[a];
      }
      *predicted = 0.5 * hAh + mu * dh2;
      return 0;
    }
  }
  /* QR: J = Q R, so the damped problem is min |[R; sqrt(mu) D] h + [Q^T r; 0]|^2. */
  if (prepare_qr(w) != GSL_SUCCESS) return 1;
  const double smu = sqrt(mu);
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b < p; b++) {
      w->R_aug[a * p + b] = b >= a ? w->J[a * p + b] : 0.0;
      w->R_aug[(p + a) * p + b] = a == b ? smu * D[a] : 0.0;
    }
  for (size_t a = 0; a < p; a++) {
    w->b_aug[a] = -w->qtr[a];
    w->b_aug[p + a] = 0.0;
  }
  gsl_matrix_view Ra = gsl_matrix_view_array(w->R_aug, 2 * p, p);
  gsl_vector_view tau = gsl_vector_view_array(w->tau_aug, p);
  gsl_vector_view b = gsl_vector_view_array(w->b_aug, 2 * p);
  gsl_vector_view res = gsl_vector_view_array(w->res_aug, 2 * p);
  gsl_vector_view h = gsl_vector_view_array(w->h, p);
  if (gsl_linalg_QR_decomp(&Ra.matrix, &tau.vector) != GSL_SUCCESS ||
      gsl_linalg_QR_lssolve(&Ra.matrix, &tau.vector, &b.vector, &h.vector, &res.vector) !=
          GSL_SUCCESS)
    return 1;
  double Rh2 = 0.0, dh2 = 0.0;
  for (size_t a = 0; a < p; a++) {
    double row = 0.0;
    for (size_t c = a; c < p; c++) row += w->J[a * p + c] * w->h[c];
    Rh2 += row * row;
    dh2 += D[a] * D[a] * w->h[a] * w->h[a];
  }
  *predicted = 0.5 * Rh2 + mu * dh2;
  return deap__all_finite(w->h, p) ? 0 : 1;
}

/* max_j |J_j . r| / (|J_j| |r|) from the normal equations: the cosine between r and each
 * column of J, scale-free; 0 when r = 0. Columns of J that vanish are skipped. */
static double gradient_cosine(const lm_work *w, double cost) {
  const double rnorm = sqrt(2.0 * cost);
  if (!(rnorm > 0.0)) return 0.0;
  double worst = 0.0;
  for (size_t j = 0; j < w->p; j++) {
    const double cn = sqrt(w->A[j * w->p + j]);
    if (cn > 0.0) {
      const double c = fabs(w->g[j]) / (cn * rnorm);
      if (c > worst) worst = c;
    }
  }
  return worst;
}

/* (J^T J)^-1 at x from a column-pivoted QR of J (in place; J is not needed afterwards). Left
 * unset (covariance_ok = 0) when |R_kk| <= DEAP_LSQ_COV_MIN_RCOND_J |R_11|, as the gsl backend. */
static void covariance(lm_work *w, double *out, deap_lsq_summary *s) {
  const size_t n = w->n, p = w->p;
  size_t perm_data[DEAP_LSQ_MAX_PARAMS];
  gsl_permutation perm = {.size = p, .data = perm_data};
  gsl_matrix_view J = gsl_matrix_view_array(w->J, n, p);
  gsl_vector_view tau = gsl_vector_view_array(w->tau_J, p);
  gsl_vector_view norm = gsl_vector_view_array(w->rhs, p);
  int signum = 0;
  w->J_valid = 0;
  if (gsl_linalg_QRPT_decomp(&J.matrix, &tau.vector, &perm, &signum, &norm.vector) != GSL_SUCCESS)
    return;
  const double r11 = fabs(w->J[0]);
  for (size_t k = 0; k < p; k++)
    if (!(fabs(w->J[k * p + k]) > DEAP_LSQ_COV_MIN_RCOND_J * r11)) return;
  /* Rinv (upper triangular) by back substitution, into S */
  double *Rinv = w->S;
  memset(Rinv, 0, p * p * sizeof *Rinv);
  for (size_t c = p; c-- > 0;) {
    Rinv[c * p + c] = 1.0 / w->J[c * p + c];
    for (size_t a = c; a-- > 0;) {
      double sum = 0.0;
      for (size_t k = a + 1; k <= c; k++) sum += w->J[a * p + k] * Rinv[k * p + c];
      Rinv[a * p + c] = -sum / w->J[a * p + a];
    }
  }
  /* covariance of the permuted parameters Rinv Rinv^T, then back to the caller's order */
  for (size_t a = 0; a < p; a++)
    for (size_t b = a; b < p; b++) {
      double sum = 0.0;
      for (size_t k = b; k < p; k++) sum += Rinv[a * p + k] * Rinv[b * p + k];
      out[perm_data[a] * p + perm_data[b]] = sum;
      out[perm_data[b] * p + perm_data[a]] = sum;
    }
  for (size_t j = 0; j < p; j++)
    if (!(out[j * p + j] > 0.0)) return;
  s->covariance_ok = 1;
}

/* State of one solve carried between its steps. */
typedef struct lm_state {
  double cost;       /* half sum of squares at x */
  double mu, nu;     /* Nielsen's damping and its growth factor */
  int iter;          /* accepted-or-attempted iterations */
  const char *why;   /* termination reason */
  const char *which; /* the callback eval_jacobian last called ("residual" or "jacobian") */
} lm_state;

/* First evaluation at x (with the Jacobian unless max_iterations is 0) and the initial cost. */
static int lm_start(lm_work *w, const double *x, lm_state *st, deap_lsq_summary *s,
                    deap_error *err) {
  const deap_lsq_problem *pb = w->pb;
  int cb_rc;
  if (w->opt->max_iterations == 0) {
    w->n_residual++;
    cb_rc = pb->residual(x, w->r, pb->user_data);
  } else {
    cb_rc = eval_jacobian(w, x, &st->which);
  }
  if (cb_rc)
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq lm: %s callback returned %d (at the initial point)",
                     st->which, cb_rc);
  st->cost = half_sum_squares(w->r, w->n);
  s->initial_cost = st->cost;
  if (!isfinite(st->cost))
    return DEAP_FAIL(err, DEAP_ESOLVER, "lsq lm: residuals are not finite at the initial point");
  return DEAP_OK;
}

/* More's scaling: D2_j = the largest (J^T J)_jj seen so far, D = sqrt(D2) (1 if never nonzero). */
static void update_scaling(lm_work *w) {
  const size_t p = w->p;
  for (size_t j = 0; j < p; j++) {
    if (w->A[j * p + j] > w->D2[j]) w->D2[j] = w->A[j * p + j];
    w->D[j] = w->D2[j] > 0.0 ? sqrt(w->D2[j]) : 1.0;
  }
}

/* How the trial steps of one iteration ended. */
typedef enum lm_trial {
  LM_TRIAL_ACCEPTED, /* x_trial, r_trial and the trial cost hold a step that lowers the cost */
  LM_TRIAL_STOPPED   /* no usable step, or too many rejects: the solve ends */
} lm_trial;

/* Trial steps at increasing damping until one lowers the cost, or none can (*outcome). Fails
 * only when the residual callback does. */
static int trial_steps(lm_work *w, const double *x, lm_state *st, double *cost_trial,
                       lm_trial *outcome, deap_error *err) {
  const deap_lsq_problem *pb = w->pb;
  const size_t p = w->p;
  *outcome = LM_TRIAL_ACCEPTED;
  for (int rejects = 0;;) {
    double predicted = 0.0;
    int same = 1;
    if (damped_step(w, st->mu, &predicted) == 0) {
      for (size_t j = 0; j < p; j++) {
        w->x_trial[j] = x[j] + w->h[j];
        if (w->x_trial[j] != x[j]) same = 0;
      }
    }
    if (same) {
      /* no usable step, or one below the resolution of x: nothing left to try */
      *outcome = LM_TRIAL_STOPPED;
      return DEAP_OK;
    }
    w->n_residual++;
    const int cb_rc = pb->residual(w->x_trial, w->r_trial, pb->user_data);
    if (cb_rc)
      return DEAP_FAIL(err, DEAP_ESOLVER,
                       "lsq lm: residual callback returned %d (at trial step %d)", cb_rc,
                       st->iter);
    *cost_trial = half_sum_squares(w->r_trial, w->n);
    /* a NaN or inf trial cost is a rejected step, not a failure */
    const double actual = st->cost - *cost_trial;
    const double rho = predicted > 0.0 && isfinite(*cost_trial) ? actual / predicted : -1.0;
    if (rho > 0.0) {
      const double t = 2.0 * rho - 1.0;
      double shrink = 1.0 - t * t * t;
      if (shrink < LM_SHRINK_MIN) shrink = LM_SHRINK_MIN;
      st->mu *= shrink;
      if (st->mu < LM_MU_MIN) st->mu = LM_MU_MIN;
      st->nu = 2.0;
      return DEAP_OK;
    }
    st->mu *= st->nu;
    st->nu *= 2.0;
    if (++rejects >= LM_MAX_REJECTS || st->mu > LM_MU_MAX) {
      *outcome = LM_TRIAL_STOPPED;
      return DEAP_OK;
    }
  }
}

/* Moves x to the accepted trial point and returns whether that ends the solve (xtol or ftol). */
static int accept_trial(lm_work *w, double *x, lm_state *st, double cost_trial,
                        deap_lsq_summary *s) {
  const deap_lsq_options *opt = w->opt;
  const size_t p = w->p;
  int small_step = 1;
  for (size_t j = 0; j < p; j++)
    if (!(fabs(w->h[j]) <= opt->xtol * (fabs(x[j]) + opt->xtol))) small_step = 0;
  const double decrease = st->cost - cost_trial;
  memcpy(x, w->x_trial, p * sizeof *x);
  double *tmp = w->r;
  w->r = w->r_trial;
  w->r_trial = tmp;
  w->J_valid = 0;
  w->qr_ready = 0;
  const double old_cost = st->cost;
  st->cost = cost_trial;
  if (small_step) {
    s->converged = 1;
    st->why = "small step (xtol)";
    return 1;
  }
  if (decrease <= opt->ftol * old_cost) {
    s->converged = 1;
    st->why = "small relative cost decrease (ftol)";
    return 1;
  }
  return 0;
}

/* The iterations: normal equations, convergence tests, trial steps, acceptance, new Jacobian. */
static int lm_iterate(lm_work *w, double *x, lm_state *st, deap_lsq_summary *s,
                      deap_error *err) {
  const deap_lsq_options *opt = w->opt;
  const size_t n = w->n, p = w->p;
  while (st->iter < opt->max_iterations) {
    normal_equations(w->J, w->r, n, p, w->A, w->g);
    if (!deap__all_finite(w->A, p * p) || !deap__all_finite(w->g, p))
      return DEAP_FAIL(err, DEAP_ESOLVER, "lsq lm: Jacobian is not finite at %s",
                       st->iter ? "an accepted point" : "the initial point");
    update_scaling(w);
    if (st->cost == 0.0) {
      s->converged = 1;
      st->why = "zero residual";
      return DEAP_OK;
    }
    if (opt->gtol > 0.0 && gradient_cosine(w, st->cost) <= opt->gtol) {
      s->converged = 1;
      st->why = "small gradient (gtol)";
      return DEAP_OK;
    }
    st->iter++;
    double cost_trial = st->cost;
    lm_trial outcome;
    const int rc = trial_steps(w, x, st, &cost_trial, &outcome, err);
    if (rc) return rc;
    if (outcome == LM_TRIAL_STOPPED) {
      /* At an optimum this is the roundoff floor, elsewhere a stall (lsq_backend.h) */
      if (deap__lsq_at_roundoff(w->A, w->g, p, n, st->cost, opt->ftol)) {
        s->converged = 1;
        st->why = "stationary to roundoff: no step lowers the cost";
      } else {
        st->why = "no further progress: every trial step raised the cost";
      }
      return DEAP_OK;
    }
    if (accept_trial(w, x, st, cost_trial, s)) return DEAP_OK;
    if (st->iter >= opt->max_iterations) return DEAP_OK;
    const int cb_rc = eval_jacobian(w, x, &st->which);
    if (cb_rc)
      return DEAP_FAIL(err, DEAP_ESOLVER, "lsq lm: %s callback returned %d (at iteration %d)",
                       st->which, cb_rc, st->iter);
  }
  return DEAP_OK;
}

/* Summary, and the covariance at the returned x when asked for. */
static int lm_finish(lm_work *w, const double *x, lm_state *st, deap_lsq_summary *s,
                     deap_error *err) {
  s->iterations = st->iter;
  s->final_cost = st->cost;
  deap__strlcpy(s->termination, st->why, sizeof s->termination);
  if (w->opt->covariance) {
    if (!w->J_valid) {
      /* J at the returned x: the last accepted step ends the solve before re-evaluating it */
      const int cb_rc = eval_jacobian(w, x, &st->which);
      if (cb_rc)
        return DEAP_FAIL(err, DEAP_ESOLVER,
                         "lsq lm: %s callback returned %d (Jacobian for the covariance)",
                         st->which, cb_rc);
    }
    covariance(w, w->opt->covariance, s);
  }
  s->n_residual_evals = w->n_residual;
  s->n_jacobian_evals = w->n_jacobian;
  return DEAP_OK;
}

int deap__lsq_lm_solve(const deap_lsq_problem *pb, const deap_lsq_options *opt, double *x,
                      deap_lsq_summary *s, deap_error *err) {
  deap__gsl_quiet();
  lm_work w = {.pb = pb, .opt = opt, .n = pb->n_residuals, .p = pb->n_params};
  double *block = NULL;
  if (lm_alloc(&w, &block))
    return DEAP_FAIL(err, DEAP_ENOMEM, "lsq lm: cannot allocate a %zu x %zu workspace", w.n,
                     w.p);
  lm_state st = {.mu = LM_MU0, .nu = 2.0, .why = "iteration limit reached", .which = "residual"};
  int rc = lm_start(&w, x, &st, s, err);
  if (rc == DEAP_OK) rc = lm_iterate(&w, x, &st, s, err);
  if (rc == DEAP_OK) rc = lm_finish(&w, x, &st, s, err);
  free(block);
  return rc;
}
