/* Nonlinear least squares through every backend, against independent oracles: a QR solve of
 * a linear problem, NIST StRD Misra1a certified values, exact-data problems with known minima
 * (exponential decay, Rosenbrock, Box 3-D, Powell singular), an independent (J^T J)^-1, the
 * constrained optimum from a reduced linear solve. Error paths, the backend table and the
 * silence check: tests/test_lsq_errors.c. */
#include "lsq_fixture.h"

static void test_linear_matches_qr(void **state) {
  (void)state;
  linear_fixture fx;
  linear_fixture_init(&fx);
  const double *x_ref = fx.x_ref;
  linear_data d = fx.d;
  deap_lsq_problem pb = fx.pb; /* its user_data is &fx.d */
  double r[LIN_N];
  linear_residual(x_ref, r, &d);
  double cost_ref = 0;
  for (size_t i = 0; i < LIN_N; i++) cost_ref += 0.5 * r[i] * r[i];
  FOR_EACH_VARIANT(k) {
    double x[LIN_P] = {0, 0, 0, 0};
    deap_lsq_summary s;
    solve_ok(&variants[k], &pb, variant_options(&variants[k]), x, &s);
    for (size_t j = 0; j < LIN_P; j++)
      if (!(tu_relerr(x[j], x_ref[j]) <= 1e-10))
        fail_msg("%s: x[%zu] = %.17g, QR %.17g (%d iterations, %s)", variants[k].label, j, x[j],
                 x_ref[j], s.iterations, s.termination);
    TU_ASSERT_REL(s.final_cost, cost_ref, 1e-10, "final cost");
    assert_true(s.converged);
    assert_true(s.initial_cost > s.final_cost);
    assert_true(s.iterations >= 1);
    assert_true(s.n_residual_evals >= 1 && s.n_jacobian_evals >= 1);
    assert_true(s.termination[0] != '\0');
  }
}

/* The normal-equations solver, on the same ill-conditioned linear problem: every step's
 * solve is only accurate to cond(J)^2 eps, but the iteration refines it. */
static void test_linear_cholesky(void **state) {
  (void)state;
  linear_fixture fx;
  linear_fixture_init(&fx);
  const double *x_ref = fx.x_ref;
  deap_lsq_problem pb = fx.pb; /* its user_data is &fx.d */
  FOR_EACH_VARIANT(k) {
    double x[LIN_P] = {0, 0, 0, 0};
    deap_lsq_options opt = variant_options(&variants[k]);
    opt.linear_solver = DEAP_LSQ_CHOLESKY;
    deap_lsq_summary s;
    solve_ok(&variants[k], &pb, opt, x, &s);
    for (size_t j = 0; j < LIN_P; j++) TU_ASSERT_REL(x[j], x_ref[j], 1e-8, variants[k].label);
  }
  /* an unknown solver is refused */
  double x[LIN_P] = {0, 0, 0, 0};
  deap_lsq_options opt = deap_lsq_default_options();
  opt.linear_solver = (deap_lsq_linear_solver)5;
  deap_error err;
  assert_int_equal(deap_lsq_solve("gsl", &pb, &opt, x, NULL, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "linear solver"));
}

static void test_decay_exact(void **state) {
  (void)state;
  double t[DEC_N], y[DEC_N];
  make_decay(t, y, 0.0);
  curve_data d = {.n = DEC_N, .t = t, .y = y};
  deap_lsq_problem pb = decay_problem(&d);
  FOR_EACH_VARIANT(k) {
    double x[3] = {1.0, 0.5, 0.0};
    deap_lsq_summary s;
    solve_ok(&variants[k], &pb, variant_options(&variants[k]), x, &s);
    for (int j = 0; j < 3; j++) TU_ASSERT_REL(x[j], decay_true[j], 1e-10, variants[k].label);
    assert_true(s.final_cost < 1e-20);
  }
}

/* ---- NIST StRD Misra1a (lower difficulty): y = b1 (1 - exp(-b2 x)) --------------------- */
/* Data and certified values from https://www.itl.nist.gov/div898/strd/nls/data/misra1a.shtml */
static const double misra_x[14] = {77.6,  114.9, 141.1, 190.8, 239.9, 289.0, 332.8,
                                   378.4, 434.8, 477.3, 536.8, 593.1, 689.1, 760.0};
static const double misra_y[14] = {10.07, 14.73, 17.94, 23.93, 29.61, 35.18, 40.02,
                                   44.82, 50.76, 55.05, 61.01, 66.40, 75.47, 81.78};
static const double misra_b[2] = {2.3894212918e+02, 5.5015643181e-04};
static const double misra_rss = 1.2455138894e-01;

static int misra_residual(const double *b, double *r, void *ud) {
  (void)ud;
  for (size_t i = 0; i < 14; i++) r[i] = b[0] * (1.0 - exp(-b[1] * misra_x[i])) - misra_y[i];
  return 0;
}

static int misra_jacobian(const double *b, double *r, double *J, void *ud) {
  if (r) misra_residual(b, r, ud);
  for (size_t i = 0; i < 14; i++) {
    double e = exp(-b[1] * misra_x[i]);
    J[i * 2 + 0] = 1.0 - e;
    J[i * 2 + 1] = b[0] * misra_x[i] * e;
  }
  return 0;
}

static void test_nist_misra1a(void **state) {
  (void)state;
  deap_lsq_problem pb = {.n_residuals = 14, .n_params = 2, .residual = misra_residual,
                         .jacobian = misra_jacobian};
  /* Both NIST starting points. */
  const double starts[2][2] = {{500.0, 1e-4}, {250.0, 5e-4}};
  FOR_EACH_VARIANT(k)
    for (int st = 0; st < 2; st++) {
      double b[2] = {starts[st][0], starts[st][1]};
      deap_lsq_summary s;
      solve_ok(&variants[k], &pb, variant_options(&variants[k]), b, &s);
      /* certified values carry 11 significant digits */
      TU_ASSERT_REL(b[0], misra_b[0], 1e-9, variants[k].label);
      TU_ASSERT_REL(b[1], misra_b[1], 1e-9, variants[k].label);
      TU_ASSERT_REL(2.0 * s.final_cost, misra_rss, 1e-9, "residual sum of squares");
    }
}

static void test_mgh_problems(void **state) {
  (void)state;
  deap_lsq_problem rosen = {.n_residuals = 2, .n_params = 2, .residual = rosen_residual,
                            .jacobian = rosen_jacobian};
  deap_lsq_problem box = {.n_residuals = BOX_M, .n_params = 3, .residual = box_residual,
                          .jacobian = box_jacobian};
  deap_lsq_problem powell = {.n_residuals = 4, .n_params = 4, .residual = powell_residual,
                             .jacobian = powell_jacobian};
  FOR_EACH_VARIANT(k) {
    const variant *v = &variants[k];
    deap_lsq_summary s;
    double xr[2] = {-1.2, 1.0};
    solve_ok(v, &rosen, variant_options(v), xr, &s);
    TU_ASSERT_REL(xr[0], 1.0, 1e-10, "Rosenbrock x1");
    TU_ASSERT_REL(xr[1], 1.0, 1e-10, "Rosenbrock x2");
    if (!(s.final_cost < 1e-20)) fail_msg("%s: Rosenbrock cost %g (%s)", v->label, s.final_cost, s.termination);
    TU_ASSERT_REL(s.initial_cost, 0.5 * (4.4 * 4.4 + 2.2 * 2.2) * 1.0, 1e-14, "Rosenbrock f0");

    double xb[3] = {0.0, 10.0, 20.0};
    solve_ok(v, &box, variant_options(v), xb, &s);
    TU_ASSERT_REL(xb[0], 1.0, 1e-8, "Box 3-D x1");
    TU_ASSERT_REL(xb[1], 10.0, 1e-8, "Box 3-D x2");
    TU_ASSERT_REL(xb[2], 1.0, 1e-8, "Box 3-D x3");
    assert_true(s.final_cost < 1e-20);

    /* Singular Jacobian at the minimum x = 0: convergence is only linear there. */
    double xp[4] = {3.0, -1.0, 0.0, 1.0};
    deap_lsq_options opt = variant_options(v);
    opt.max_iterations = 1000;
    solve_ok(v, &powell, opt, xp, &s);
    for (int j = 0; j < 4; j++)
      if (!(fabs(xp[j]) < 1e-4)) fail_msg("%s: Powell x[%d] = %g", v->label, j, xp[j]);
    /* ||r|| < 1.5e-9 */
    if (!(s.final_cost < 1e-18)) fail_msg("%s: Powell cost %g", v->label, s.final_cost);
  }
}

/* ---- analytic, forward and central Jacobians reach the same optimum ------------------- */

static void test_jacobian_kinds_agree(void **state) {
  (void)state;
  double t[DEC_N], y[DEC_N];
  make_decay(t, y, 0.02);
  curve_data d = {.n = DEC_N, .t = t, .y = y};
  deap_lsq_problem pb = decay_problem(&d);
  deap_lsq_problem no_jac = pb;
  no_jac.jacobian = NULL;
  FOR_EACH_VARIANT(k) {
    const variant *v = &variants[k];
    double ref[3] = {1.0, 0.5, 0.0};
    deap_lsq_summary s;
    solve_ok(v, &pb, variant_options(v), ref, &s);
    const deap_jacobian_kind kinds[2] = {DEAP_JAC_FORWARD, DEAP_JAC_CENTRAL};
    const double tol[2] = {1e-6, 1e-8};
    for (int m = 0; m < 2; m++) {
      double x[3] = {1.0, 0.5, 0.0};
      deap_lsq_options opt = variant_options(v);
      opt.jacobian = kinds[m];
      solve_ok(v, &pb, opt, x, &s);
      for (int j = 0; j < 3; j++) TU_ASSERT_REL(x[j], ref[j], tol[m], v->label);
    }
    /* No Jacobian callback: the analytic request falls back to forward differences. */
    double x[3] = {1.0, 0.5, 0.0};
    solve_ok(v, &no_jac, variant_options(v), x, &s);
    for (int j = 0; j < 3; j++) TU_ASSERT_REL(x[j], ref[j], 1e-6, "no jacobian callback");
  }
}

/* ---- bounds ---------------------------------------------------------------------------- */

static void test_bounds(void **state) {
  (void)state;
  if (!tu_has_backend("ceres")) skip(); /* the one backend with bounds */
  double t[DEC_N], y[DEC_N];
  make_decay(t, y, 0.02);
  curve_data d = {.n = DEC_N, .t = t, .y = y};
  deap_lsq_problem pb = decay_problem(&d);
  /* The unconstrained rate is about 1.3; cap it at 1.0. */
  const double lower[3] = {-INFINITY, 0.0, -INFINITY};
  const double upper[3] = {INFINITY, 1.0, INFINITY};
  pb.lower = lower;
  pb.upper = upper;

  /* Oracle: with b on its bound, a and c solve a linear least-squares problem. */
  const double b = 1.0;
  double A[DEC_N * 2], ac[2];
  for (size_t i = 0; i < DEC_N; i++) {
    A[i * 2 + 0] = exp(-b * t[i]);
    A[i * 2 + 1] = 1.0;
  }
  qr_oracle(A, y, DEC_N, 2, ac);

  const deap_jacobian_kind kinds[3] = {DEAP_JAC_ANALYTIC, DEAP_JAC_FORWARD, DEAP_JAC_CENTRAL};
  for (int m = 0; m < 3; m++) {
    double x[3] = {1.0, 0.5, 0.0};
    deap_lsq_options opt = deap_lsq_default_options();
    opt.jacobian = kinds[m];
    deap_lsq_summary s;
    solve_ok(&variants[2], &pb, opt, x, &s);
    TU_ASSERT_REL(x[1], 1.0, 1e-12, "b on its upper bound");
    if (!(tu_relerr(x[0], ac[0]) <= 1e-9)) fail_msg("kind %d: a = %.17g, oracle %.17g (%d iterations, %s)", m, x[0], ac[0], s.iterations, s.termination);
    const double tol = kinds[m] == DEAP_JAC_FORWARD ? 1e-6 : 1e-9;
    TU_ASSERT_REL(x[0], ac[0], tol, "a with b on the bound");
    TU_ASSERT_REL(x[2], ac[1], tol, "c with b on the bound");
  }

  /* gsl and lm have no bounds: refused, x untouched. */
  const char *unbounded[2] = {"gsl", "lm"};
  for (int k = 0; k < 2; k++) {
    double x[3] = {1.0, 0.5, 0.0};
    deap_error err;
    deap_lsq_summary s;
    pb.lower = lower;
    assert_int_equal(deap_lsq_solve(unbounded[k], &pb, NULL, x, &s, &err), DEAP_EINVAL);
    assert_non_null(strstr(err.message, "bounds"));
    assert_true(x[0] == 1.0 && x[1] == 0.5 && x[2] == 0.0);
    pb.lower = NULL;
    assert_int_equal(deap_lsq_solve(unbounded[k], &pb, NULL, x, &s, &err), DEAP_EINVAL);
    assert_false(deap_lsq_backend_find(unbounded[k])->supports_bounds);
  }
  assert_true(deap_lsq_backend_find("ceres")->supports_bounds);
}

/* ---- covariance ------------------------------------------------------------------------ */

/* Oracle: (J^T J)^-1 by Cholesky, J from the analytic callback at x. */
static void jtj_inverse(const deap_lsq_problem *pb, const double *x, double *cov) {
  const size_t n = pb->n_residuals, p = pb->n_params;
  gsl_matrix *J = gsl_matrix_alloc(n, p), *JTJ = gsl_matrix_calloc(p, p);
  assert_int_equal(pb->jacobian(x, NULL, J->data, pb->user_data), 0);
  for (size_t a = 0; a < p; a++)
    for (size_t b = 0; b < p; b++) {
      double s = 0;
      for (size_t i = 0; i < n; i++) s += gsl_matrix_get(J, i, a) * gsl_matrix_get(J, i, b);
      gsl_matrix_set(JTJ, a, b, s);
    }
  assert_int_equal(gsl_linalg_cholesky_decomp1(JTJ), 0);
  assert_int_equal(gsl_linalg_cholesky_invert(JTJ), 0);
  memcpy(cov, JTJ->data, p * p * sizeof *cov);
  gsl_matrix_free(J);
  gsl_matrix_free(JTJ);
}

static void test_covariance(void **state) {
  (void)state;
  double t[DEC_N], y[DEC_N];
  make_decay(t, y, 0.02);
  curve_data d = {.n = DEC_N, .t = t, .y = y};
  deap_lsq_problem pb = decay_problem(&d);
  double cov_first[9];
  FOR_EACH_VARIANT(k) {
    const variant *v = &variants[k];
    double x[3] = {1.0, 0.5, 0.0}, cov[9], got[9];
    deap_lsq_options opt = variant_options(v);
    opt.covariance = got;
    opt.covariance_len = 9;
    deap_lsq_summary s;
    solve_ok(v, &pb, opt, x, &s);
    assert_true(s.covariance_ok);
    jtj_inverse(&pb, x, cov);
    for (int i = 0; i < 9; i++) {
      /* off-diagonal entries are compared relative to the diagonal scale */
      double scale = sqrt(cov[(i / 3) * 4] * cov[(i % 3) * 4]);
      if (!(fabs(got[i] - cov[i]) <= 1e-9 * scale))
        fail_msg("%s: covariance[%d] = %.17g, oracle %.17g", v->label, i, got[i],
                 cov[i]);
      if (k == 0) cov_first[i] = got[i];
      else if (!(fabs(got[i] - cov_first[i]) <= 1e-8 * scale))
        fail_msg("%s vs gsl: covariance[%d] %.17g vs %.17g", v->label, i, got[i],
                 cov_first[i]);
    }
    /* not requested: not computed */
    opt.covariance = NULL;
    solve_ok(v, &pb, opt, x, &s);
    assert_false(s.covariance_ok);
    /* a buffer smaller than n_params^2 is refused before the solve */
    opt.covariance = got;
    opt.covariance_len = 8;
    deap_error err;
    assert_int_equal(deap_lsq_solve(v->backend, &pb, &opt, x, &s, &err), DEAP_EINVAL);
    assert_non_null(strstr(err.message, "covariance buffer of 8 doubles"));
  }
}

static void test_covariance_rank_deficient(void **state) {
  (void)state;
  /* Two identical columns: J^T J is singular, no covariance, but the fit itself succeeds. */
  double A[LIN_N * 3], y[LIN_N];
  for (size_t i = 0; i < LIN_N; i++) {
    double t = (double)i / LIN_N;
    A[i * 3 + 0] = 1.0;
    A[i * 3 + 1] = t;
    A[i * 3 + 2] = t;
    y[i] = 1.0 + 2.0 * t + 0.01 * wobble(i);
  }
  linear_data d = {LIN_N, 3, A, y};
  deap_lsq_problem pb = {.n_residuals = LIN_N, .n_params = 3, .residual = linear_residual,
                         .jacobian = linear_jacobian, .user_data = &d};
  FOR_EACH_VARIANT(k) {
    double x[3] = {0, 0, 0};
    double cov[9];
    deap_lsq_options opt = variant_options(&variants[k]);
    opt.covariance = cov;
    opt.covariance_len = 9;
    deap_lsq_summary s;
    solve_ok(&variants[k], &pb, opt, x, &s);
    assert_false(s.covariance_ok);
    TU_ASSERT_REL(x[1] + x[2], 2.0, 0.05, "identifiable combination");
  }
}

static void test_nan_trial_step_rejected(void **state) {
  (void)state;
  deap_lsq_problem pb = {.n_residuals = 2, .n_params = 1, .residual = log_residual,
                         .jacobian = log_jacobian};
  FOR_EACH_VARIANT(k) {
    double x[1] = {1.0};
    deap_lsq_summary s;
    solve_ok(&variants[k], &pb, variant_options(&variants[k]), x, &s);
    TU_ASSERT_REL(x[0], 0.01, 1e-10, variants[k].label);
  }
}

/* ---- lm: Gauss-Newton speed on linear problems, accuracy when J^T J is ill-conditioned --- */

/* A linear problem is solved in a few Jacobian evaluations (the damping drops at once where the
 * quadratic model is exact), tall or not. */
static void test_lm_linear_few_jacobians(void **state) {
  (void)state;
  linear_fixture fx;
  linear_fixture_init(&fx);
  const double *x_ref = fx.x_ref;
  deap_lsq_problem pb = fx.pb; /* its user_data is &fx.d */
  double x[LIN_P] = {0, 0, 0, 0};
  deap_lsq_summary s;
  solve_ok(&variants[N_VARIANTS - 1], &pb, deap_lsq_default_options(), x, &s);
  for (size_t j = 0; j < LIN_P; j++) TU_ASSERT_REL(x[j], x_ref[j], 1e-10, "lm linear");
  if (!(s.n_jacobian_evals <= 3)) fail_msg("lm: %d Jacobian evaluations (%s)", s.n_jacobian_evals, s.termination);
  assert_true(s.converged);

  /* tall: 20000 rows of a 3-parameter Yeoh-like basis */
  enum { N = 20000, P = 3 };
  double *At = malloc(N * P * sizeof *At), *yt = malloc(N * sizeof *yt), xt_ref[P];
  assert_non_null(At);
  assert_non_null(yt);
  for (size_t i = 0; i < N; i++) {
    const double l = 1.0 + 5.0 * (double)(i + 1) / N, g = 2.0 * (l - 1.0 / (l * l));
    const double q = l * l + 2.0 / l - 3.0;
    At[i * P + 0] = g;
    At[i * P + 1] = 2.0 * g * q;
    At[i * P + 2] = 3.0 * g * q * q;
    yt[i] = 2.5e4 * g - 300.0 * 2.0 * g * q + 12.0 * 3.0 * g * q * q + 50.0 * wobble(i);
  }
  qr_oracle(At, yt, N, P, xt_ref);
  linear_data dt = {N, P, At, yt};
  deap_lsq_problem tall = {.n_residuals = N, .n_params = P, .residual = linear_residual,
                           .jacobian = linear_jacobian, .user_data = &dt};
  double xt[P] = {1e4, 0, 0};
  solve_ok(&variants[N_VARIANTS - 1], &tall, deap_lsq_default_options(), xt, &s);
  for (size_t j = 0; j < P; j++) TU_ASSERT_REL(xt[j], xt_ref[j], 1e-9, "lm tall linear");
  if (!(s.n_jacobian_evals <= 4)) fail_msg("lm tall: %d Jacobian evaluations (%s)", s.n_jacobian_evals, s.termination);
  free(At);
  free(yt);
}

/* Monomials t^0..t^11 on [0, 1]: cond(J) ~ 1e8, so cond(J^T J) ~ 1e16 and a step from the normal
 * equations alone is noise. Every backend (lm through its QR fallback) must agree with the
 * Householder QR oracle to the accuracy cond(J) eps allows. */
static void test_ill_conditioned_polynomial(void **state) {
  (void)state;
  enum { N = 200, P = 12 };
  double A[N * P], y[N], x_ref[P];
  for (size_t i = 0; i < N; i++) {
    const double t = (double)i / (N - 1);
    double pw = 1.0;
    for (size_t j = 0; j < P; j++, pw *= t) A[i * P + j] = pw;
    y[i] = exp(t) + 1e-3 * wobble(i);
  }
  qr_oracle(A, y, N, P, x_ref);
  linear_data d = {N, P, A, y};
  deap_lsq_problem pb = {.n_residuals = N, .n_params = P, .residual = linear_residual,
                         .jacobian = linear_jacobian, .user_data = &d};
  double r[N], cost_ref = 0;
  linear_residual(x_ref, r, &d);
  for (size_t i = 0; i < N; i++) cost_ref += 0.5 * r[i] * r[i];
  FOR_EACH_VARIANT(k) {
    double x[P] = {0};
    deap_lsq_summary s;
    deap_lsq_options opt = variant_options(&variants[k]);
    opt.max_iterations = 500;
    solve_ok(&variants[k], &pb, opt, x, &s);
    if (!(tu_relerr(s.final_cost, cost_ref) <= 1e-10))
      fail_msg("%s: cost %.17g, oracle %.17g (%d iterations, %s)", variants[k].label,
               s.final_cost, cost_ref, s.iterations, s.termination);
    /* the largest coefficient sets the scale of the attainable accuracy */
    double xmax = 0;
    for (size_t j = 0; j < P; j++) xmax = fmax(xmax, fabs(x_ref[j]));
    for (size_t j = 0; j < P; j++)
      if (!(fabs(x[j] - x_ref[j]) <= 1e-5 * xmax))
        fail_msg("%s: x[%zu] = %.17g, QR %.17g", variants[k].label, j, x[j], x_ref[j]);
  }
}

/* Issue 3's hard case: y(t) = 0.0951 e^-t + 0.8607 e^-3t + 1.5576 e^-5t, t = 0, 0.05, ..., 1.15,
 * exact data, fitted by sum_k a_k exp(-b_k t). The exact parameters are the oracle. */
typedef struct exp_sum_data {
  size_t n;
  double t[24], y[24];
} exp_sum_data;

static int exp_sum_jacobian(const double *x, double *r, double *J, void *ud) {
  const exp_sum_data *d = ud;
  for (size_t i = 0; i < d->n; i++) {
    double v = -d->y[i];
    for (int k = 0; k < 3; k++) {
      const double e = exp(-x[2 * k + 1] * d->t[i]);
      v += x[2 * k] * e;
      if (J) {
        J[i * 6 + 2 * k] = e;
        J[i * 6 + 2 * k + 1] = -x[2 * k] * d->t[i] * e;
      }
    }
    if (r) r[i] = v;
  }
  return 0;
}

static int exp_sum_residual(const double *x, double *r, void *ud) {
  return exp_sum_jacobian(x, r, NULL, ud);
}

static void test_lm_sum_of_exponentials(void **state) {
  (void)state;
  const double truth[6] = {0.0951, 1.0, 0.8607, 3.0, 1.5576, 5.0};
  exp_sum_data d = {.n = 24};
  for (size_t i = 0; i < d.n; i++) {
    d.t[i] = 0.05 * (double)i;
    d.y[i] = truth[0] * exp(-d.t[i]) + truth[2] * exp(-3.0 * d.t[i]) + truth[4] * exp(-5.0 * d.t[i]);
  }
  deap_lsq_problem pb = {.n_residuals = d.n, .n_params = 6, .residual = exp_sum_residual,
                         .jacobian = exp_sum_jacobian, .user_data = &d};
  double x[6] = {0.5, 0.7, 0.5, 2.5, 1.5, 6.0};
  deap_lsq_options opt = deap_lsq_default_options();
  opt.max_iterations = 2000;
  deap_lsq_summary s;
  solve_ok(&variants[N_VARIANTS - 1], &pb, opt, x, &s);
  for (int j = 0; j < 6; j++)
    if (!(tu_relerr(x[j], truth[j]) <= 1e-7))
      fail_msg("lm: x[%d] = %.17g, true %.17g (%d iterations, %s, cost %g)", j, x[j], truth[j],
               s.iterations, s.termination, s.final_cost);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_linear_matches_qr),
      cmocka_unit_test(test_linear_cholesky),
      cmocka_unit_test(test_decay_exact),
      cmocka_unit_test(test_nist_misra1a),
      cmocka_unit_test(test_mgh_problems),
      cmocka_unit_test(test_jacobian_kinds_agree),
      cmocka_unit_test(test_bounds),
      cmocka_unit_test(test_covariance),
      cmocka_unit_test(test_covariance_rank_deficient),
      cmocka_unit_test(test_nan_trial_step_rejected),
      cmocka_unit_test(test_lm_linear_few_jacobians),
      cmocka_unit_test(test_ill_conditioned_polynomial),
      cmocka_unit_test(test_lm_sum_of_exponentials),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
