/* Nonlinear least squares: error paths of every backend (failing callbacks, bad arguments,
 * inconsistent bounds, unknown names), the round-off stall classification, the backend table and
 * its limits, and a ceres solve writing nothing to fd 1 or 2. */
#include "lsq_fixture.h"

/* ---- error paths ----------------------------------------------------------------------- */

static void expect_fail(const char *backend, const deap_lsq_problem *pb,
                        const deap_lsq_options *opt, int code, const char *needle) {
  double x[3] = {1.0, 0.5, 0.0};
  deap_error err;
  deap_error_clear(&err);
  deap_lsq_summary s;
  int rc = deap_lsq_solve(backend, pb, opt, x, &s, &err);
  if (rc != code)
    fail_msg("%s: expected status %d, got %d (%s)", backend, code, rc, err.message);
  assert_int_equal(err.code, code);
  if (needle && !strstr(err.message, needle))
    fail_msg("%s: message \"%s\" lacks \"%s\"", backend, err.message, needle);
  /* a failed solve leaves x alone */
  assert_true(x[0] == 1.0 && x[1] == 0.5 && x[2] == 0.0);
}

static void test_error_paths(void **state) {
  (void)state;
  double t[DEC_N], y[DEC_N];
  make_decay(t, y, 0.02);
  for (size_t k = 0; k < tu_n_backends(); k++) {
    const char *b = tu_backends()[k];
    curve_data d = {.n = DEC_N, .t = t, .y = y};
    deap_lsq_problem pb = decay_problem(&d);
    deap_lsq_options opt = deap_lsq_default_options();

    /* callbacks that fail at once, or a few calls into the solve, analytic or numeric */
    const int fail_at[3] = {1, 3, 6};
    for (int f = 0; f < 3; f++)
      for (int kind = 0; kind < 2; kind++) {
        d.calls = 0;
        d.fail_at = fail_at[f];
        opt.jacobian = kind ? DEAP_JAC_CENTRAL : DEAP_JAC_ANALYTIC;
        expect_fail(b, &pb, &opt, DEAP_ESOLVER, "callback returned 7");
      }
    d.fail_at = 0;
    opt = deap_lsq_default_options();

    d.nan_residuals = 1;
    expect_fail(b, &pb, &opt, DEAP_ESOLVER, "not finite");
    d.nan_residuals = 0;

    deap_lsq_problem bad = pb;
    bad.n_residuals = 2;
    expect_fail(b, &bad, &opt, DEAP_EINVAL, "residuals for 3 parameters");
    bad = pb;
    bad.n_params = 0;
    expect_fail(b, &bad, &opt, DEAP_EINVAL, "n_params");
    bad.n_params = DEAP_LSQ_MAX_PARAMS + 1;
    bad.n_residuals = 1000;
    expect_fail(b, &bad, &opt, DEAP_EINVAL, "n_params");
    bad = pb;
    bad.residual = NULL;
    expect_fail(b, &bad, &opt, DEAP_EINVAL, "residual callback");
    expect_fail(b, NULL, &opt, DEAP_EINVAL, "no problem");

    deap_lsq_options bad_opt = opt;
    bad_opt.gtol = -1.0;
    expect_fail(b, &pb, &bad_opt, DEAP_EINVAL, "gtol");
    bad_opt = opt;
    bad_opt.ftol = NAN;
    expect_fail(b, &pb, &bad_opt, DEAP_EINVAL, "ftol");
    bad_opt = opt;
    bad_opt.max_iterations = -1;
    expect_fail(b, &pb, &bad_opt, DEAP_EINVAL, "max_iterations");
    bad_opt = opt;
    bad_opt.jacobian = (deap_jacobian_kind)9;
    expect_fail(b, &pb, &bad_opt, DEAP_EINVAL, "jacobian kind");

    double x_nan[3] = {1.0, NAN, 0.0};
    deap_error err;
    assert_int_equal(deap_lsq_solve(b, &pb, NULL, x_nan, NULL, &err), DEAP_EINVAL);
    assert_int_equal(deap_lsq_solve(b, &pb, NULL, NULL, NULL, &err), DEAP_EINVAL);
    assert_int_equal(deap_lsq_solve(b, &pb, NULL, x_nan, NULL, NULL), DEAP_EINVAL);
  }

  /* bounds that are inconsistent, or exclude the start (ceres; gsl refuses any bounds) */
  curve_data d = {.n = DEC_N, .t = t, .y = y};
  deap_lsq_problem pb = decay_problem(&d);
  const double lo[3] = {0.0, 2.0, -1.0}, hi[3] = {5.0, 1.0, 1.0};
  const double lo2[3] = {0.0, 0.6, -1.0}, hi2[3] = {5.0, 3.0, 1.0};
  if (tu_has_backend("ceres")) {
    pb.lower = lo;
    pb.upper = hi;
    expect_fail("ceres", &pb, NULL, DEAP_EINVAL, "expected lower < upper");
    pb.lower = lo2;
    pb.upper = hi2;
    expect_fail("ceres", &pb, NULL, DEAP_EINVAL, "outside its bounds");
  }

  /* unknown backend */
  pb.lower = pb.upper = NULL;
  expect_fail("minpack", &pb, NULL, DEAP_EINVAL, "minpack");
  assert_null(deap_lsq_backend_find("minpack"));
  assert_null(deap_lsq_backend_find(NULL));

  /* backend->solve validates as deap_lsq_solve does */
  deap_lsq_problem bad = pb;
  bad.n_residuals = 1;
  double x[3] = {1.0, 0.5, 0.0};
  deap_error err;
  for (size_t i = 0; deap_lsq_backend_at(i); i++)
    assert_int_equal(deap_lsq_backend_at(i)->solve(&bad, NULL, x, NULL, &err), DEAP_EINVAL);
}

/* The Gauss-Newton model's step and gain against the closed-form 2 x 2 inverse: A d = -g,
 * gain = 1/2 g^T A^-1 g = -1/2 g^T d; a column of J that vanishes gets step 0. */
static void test_gn_step_closed_form(void **state) {
  (void)state;
  const double A[4] = {4.0, 1.0, 1.0, 3.0}, g[2] = {1.0, -2.0};
  const double det = 4.0 * 3.0 - 1.0, d0 = -(3.0 * 1.0 - 1.0 * -2.0) / det,
               d1 = -(-1.0 * 1.0 + 4.0 * -2.0) / det;
  double d[2];
  const double gain = deap__lsq_gn_step(A, g, 2, d);
  assert_true(fabs(d[0] - d0) < 1e-14 && fabs(d[1] - d1) < 1e-14);
  assert_true(fabs(gain + 0.5 * (g[0] * d0 + g[1] * d1)) < 1e-14);
  const double A0[4] = {2.0, 0.0, 0.0, 0.0}, g0[2] = {1.0, 0.0};
  assert_true(fabs(deap__lsq_gn_step(A0, g0, 2, d) - 0.25) < 1e-15);
  assert_true(fabs(d[0] + 0.5) < 1e-15 && d[1] == 0.0);
}

/* The test behind "stationary to roundoff": a stop without progress counts as converged when
 * every column is orthogonal to r (cosine 1e-8) or when the Gauss-Newton model promises less
 * than max(ftol, eps sqrt(n)) of the cost; a real stall promises more. */
static void test_at_roundoff_classification(void **state) {
  (void)state;
  const double cost = 0.5; /* |r| = 1 */
  /* diagonal J^T J: the gain is 1/2 sum g_j^2 / A_jj = cost * sum cos_j^2 */
  const double A[4] = {4.0, 0.0, 0.0, 1e-6};
  const double g_tiny[2] = {2e-9, 0.0};                  /* cosine 1e-9 */
  const double g_floor[2] = {0.0, 3e-8 * 1e-3};          /* cosine 3e-8, gain 9e-16 of the cost */
  const double g_stall[2] = {2.0 * 1e-5, 0.0};           /* cosine 1e-5, gain 1e-10 of the cost */
  assert_int_equal(deap__lsq_at_roundoff(A, g_tiny, 2, 100, cost, 1e-14), 1);
  assert_int_equal(deap__lsq_at_roundoff(A, g_floor, 2, 100, cost, 1e-14), 1);
  assert_int_equal(deap__lsq_at_roundoff(A, g_stall, 2, 100, cost, 1e-14), 0);
  /* the floor grows with the rounding of the cost sum over n rows (eps sqrt(n)) and with ftol */
  const double g_mid[2] = {2.0 * 2e-7, 0.0};             /* gain 4e-14 of the cost */
  assert_int_equal(deap__lsq_at_roundoff(A, g_mid, 2, 100, cost, 1e-14), 0);
  assert_int_equal(deap__lsq_at_roundoff(A, g_mid, 2, 1000000, cost, 1e-14), 1);
  assert_int_equal(deap__lsq_at_roundoff(A, g_mid, 2, 100, cost, 1e-13), 1);
  /* correlated columns: small cosines (2e-8 each) along the nearly singular direction can still
   * promise a real decrease (the gain is 2 cos^2 / (1 - rho) = 8e-7 of the cost): a stall */
  const double rho = 1.0 - 1e-9, c = 2e-8;
  const double Ac[4] = {1.0, rho, rho, 1.0};
  const double g_corr[2] = {c, -c};
  assert_int_equal(deap__lsq_at_roundoff(Ac, g_corr, 2, 100, cost, 1e-14), 0);
  /* r = 0 is always the floor */
  assert_int_equal(deap__lsq_at_roundoff(A, g_stall, 2, 100, 0.0, 1e-14), 1);
}

static void test_table_and_limits(void **state) {
  (void)state;
  const size_t with_ceres = tu_has_backend("ceres") ? 1 : 0;
  assert_string_equal(deap_lsq_backend_at(0)->name, "gsl");
  if (with_ceres) assert_string_equal(deap_lsq_backend_at(1)->name, "ceres");
  assert_string_equal(deap_lsq_backend_at(1 + with_ceres)->name, "lm");
  assert_null(deap_lsq_backend_at(2 + with_ceres));
  for (size_t i = 0; deap_lsq_backend_at(i); i++) {
    assert_ptr_equal(deap_lsq_backend_find(deap_lsq_backend_at(i)->name), deap_lsq_backend_at(i));
    assert_true(strlen(deap_lsq_backend_at(i)->summary) > 0);
  }
  deap_lsq_options o = deap_lsq_default_options();
  assert_int_equal(o.max_iterations, 200);
  assert_true(o.ftol == 1e-14 && o.xtol == 1e-14 && o.gtol == 1e-14);
  assert_int_equal(o.jacobian, DEAP_JAC_ANALYTIC);
  assert_int_equal(o.linear_solver, DEAP_LSQ_QR);

  /* an iteration cap is a normal termination, not convergence */
  deap_lsq_problem rosen = {.n_residuals = 2, .n_params = 2, .residual = rosen_residual,
                            .jacobian = rosen_jacobian};
  FOR_EACH_VARIANT(k) {
    double x[2] = {-1.2, 1.0};
    deap_lsq_options opt = variant_options(&variants[k]);
    opt.max_iterations = 2;
    deap_lsq_summary s;
    solve_ok(&variants[k], &rosen, opt, x, &s);
    assert_false(s.converged);
    if (!(s.final_cost <= s.initial_cost)) fail_msg("%s: %g %g %d %s", variants[k].label, s.final_cost, s.initial_cost, s.iterations, s.termination);
    /* zero iterations: only the cost at the start */
    double x0[2] = {-1.2, 1.0};
    opt.max_iterations = 0;
    solve_ok(&variants[k], &rosen, opt, x0, &s);
    assert_false(s.converged);
    assert_true(x0[0] == -1.2 && x0[1] == 1.0);
    TU_ASSERT_REL(s.final_cost, s.initial_cost, 1e-15, "cost after 0 iterations");
  }
  /* NULL backend name is the default (first) backend */
  double x[2] = {-1.2, 1.0};
  deap_lsq_summary s;
  deap_error err;
  assert_int_equal(deap_lsq_solve(NULL, &rosen, NULL, x, &s, &err), 0);
  TU_ASSERT_REL(x[0], 1.0, 1e-10, "default backend");
}

/* ---- silence: a ceres solve writes nothing to fd 1 or 2 -------------------------------- */

typedef struct capture {
  int saved_out, saved_err;
  FILE *sink;
} capture;

static void capture_begin(capture *c) {
  fflush(stdout);
  fflush(stderr);
  c->sink = tmpfile();
  assert_non_null(c->sink);
  c->saved_out = dup(1);
  c->saved_err = dup(2);
  assert_true(c->saved_out >= 0 && c->saved_err >= 0);
  assert_true(dup2(fileno(c->sink), 1) >= 0 && dup2(fileno(c->sink), 2) >= 0);
}

/* Restores the descriptors; returns the bytes written meanwhile, copied into text. */
static long capture_end(capture *c, char *text, size_t n) {
  fflush(stdout);
  fflush(stderr);
  dup2(c->saved_out, 1);
  dup2(c->saved_err, 2);
  close(c->saved_out);
  close(c->saved_err);
  fseek(c->sink, 0, SEEK_END);
  long size = ftell(c->sink);
  rewind(c->sink);
  size_t got = fread(text, 1, n - 1, c->sink);
  text[got] = '\0';
  fclose(c->sink);
  return size;
}

static void test_ceres_is_silent(void **state) {
  (void)state;
  if (!tu_has_backend("ceres")) skip();
  double t[DEC_N], y[DEC_N];
  make_decay(t, y, 0.02);
  curve_data d = {.n = DEC_N, .t = t, .y = y};
  deap_lsq_problem pb = decay_problem(&d);
  double A[LIN_N * 3], yl[LIN_N];
  for (size_t i = 0; i < LIN_N; i++) {
    A[i * 3 + 0] = 1.0;
    A[i * 3 + 1] = A[i * 3 + 2] = (double)i;
    yl[i] = (double)i;
  }
  linear_data ld = {LIN_N, 3, A, yl};
  deap_lsq_problem singular = {.n_residuals = LIN_N, .n_params = 3, .residual = linear_residual,
                               .jacobian = linear_jacobian, .user_data = &ld};
  const double upper[3] = {INFINITY, 1.0, INFINITY};
  deap_lsq_problem log_pb = {.n_residuals = 2, .n_params = 1, .residual = log_residual,
                             .jacobian = log_jacobian};
  int rc[7];
  deap_error err;
  deap_lsq_summary s;
  double cov[9];
  deap_lsq_options opt = deap_lsq_default_options();
  opt.covariance = cov;
  opt.covariance_len = 9;

  capture c;
  capture_begin(&c);
  double x[3] = {1.0, 0.5, 0.0};
  rc[0] = deap_lsq_solve("ceres", &pb, &opt, x, &s, &err);          /* ordinary, covariance */
  double xs[3] = {0, 0, 0};
  rc[1] = deap_lsq_solve("ceres", &singular, &opt, xs, &s, &err);   /* singular covariance */
  d.nan_residuals = 1;
  double xn[3] = {1.0, 0.5, 0.0};
  rc[2] = deap_lsq_solve("ceres", &pb, &opt, xn, &s, &err);         /* NaN residuals */
  d.nan_residuals = 0;
  d.fail_at = 4;
  double xf[3] = {1.0, 0.5, 0.0};
  rc[3] = deap_lsq_solve("ceres", &pb, &opt, xf, &s, &err);         /* callback failure */
  d.fail_at = 0;
  pb.upper = upper;
  double xb[3] = {1.0, 0.5, 0.0};
  rc[4] = deap_lsq_solve("ceres", &pb, &opt, xb, &s, &err);         /* active bound */
  opt.max_iterations = 1;
  double xi[3] = {1.0, 0.5, 0.0};
  rc[5] = deap_lsq_solve("ceres", &pb, &opt, xi, &s, &err);         /* iteration cap */
  double xl[1] = {1.0};
  rc[6] = deap_lsq_solve("ceres", &log_pb, NULL, xl, &s, &err);    /* NaN trial points */
  char text[512];
  long written = capture_end(&c, text, sizeof text);

  if (written != 0) fail_msg("ceres wrote %ld bytes: \"%s\"", written, text);
  assert_int_equal(rc[0], 0);
  assert_int_equal(rc[1], 0);
  assert_int_equal(rc[2], DEAP_ESOLVER);
  assert_int_equal(rc[3], DEAP_ESOLVER);
  assert_int_equal(rc[4], 0);
  assert_int_equal(rc[5], 0);
  assert_int_equal(rc[6], 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_error_paths),
      cmocka_unit_test(test_table_and_limits),
      cmocka_unit_test(test_at_roundoff_classification),
      cmocka_unit_test(test_gn_step_closed_form),
      cmocka_unit_test(test_ceres_is_silent),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
