/* Hard cases of the simulator (issue 11): each case states the behaviour it must show, a correct
 * answer or a clear diagnosis, never NaN, a hang, an oscillation or a confident wrong number.
 * Each prints one line `hard-case NAME | BEHAVIOUR | passed` (or `failed`), which
 * tools/bench_all.sh lists in BENCHMARKS.md. The oracle is the closed-form quasi-static
 * equilibrium of a neo-Hookean free film (model.md section 3): V^2 = (mu H0^2 / (e0 er))
 * (l^-2 - l^-8) on the stable branch 1 <= l <= 4^(1/6), solved here by bisection. */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */
#include "deapfit/sim.h"
#include "deapfit/uncertainty.h"
#include "sim_result_internal.h"
#include "uq_result_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define E0 8.8541878128e-12
#define MU 5e4 /* Pa, the neo-Hookean shear modulus (illustrative, not literature) */

/* A failed check prints why and fails the case. */
#define CHECK(cond, ...)                                                                         \
  do {                                                                                           \
    if (!(cond)) {                                                                               \
      printf("  check failed (%s:%d): %s: ", __FILE__, __LINE__, #cond);                         \
      printf(__VA_ARGS__);                                                                       \
      printf("\n");                                                                              \
      return 1;                                                                                  \
    }                                                                                            \
  } while (0)

static double rel(double a, double b) { return fabs(a - b) / fmax(fabs(b), 1e-300); }

/* CPU seconds of the process (steady under a loaded machine) and the limit for a case that must
 * take under `release` s: 20 times more under the sanitizers (DEAP_SANITIZED, tests/testutil.c). */
static double seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double time_limit(double release) {
  return getenv("DEAP_SANITIZED") ? 20 * release : release;
}

static const deap_material neo_hookean = {.C10 = MU / 2};

/* The shipped pull-in scene: free film (lp = 1, no load), electrical actuation, pinned
 * quasi-static; 1 cm side, 1 mm thick, er 4.7. */
static int pull_in_scene(deap_scene *s) {
  char path[1024];
  snprintf(path, sizeof path, "%s/datasets/scenes/neo-hookean-pull-in.json", DEAP_SOURCE_DIR);
  deap_error e;
  deap_error_clear(&e);
  const int rc = deap_scene_read(path, NULL, s, &e);
  if (rc) printf("  reading %s: %s\n", path, e.message);
  return rc;
}

/* Closed-form pull-in voltage of the free neo-Hookean film: V_c = H0 sqrt(mu/(e0 er))
 * sqrt(3/4 4^(-1/3)) at l_c = 4^(1/6). */
static double v_crit(const deap_scene *s) {
  return s->thickness_m * sqrt(MU / (E0 * s->permittivity)) * sqrt(0.75 * pow(4.0, -1.0 / 3.0));
}

/* Equilibrium stretch of the free film under V on the stable branch (bisection; V < V_c). */
static double l_equilibrium(const deap_scene *s, double V) {
  const double k = MU * s->thickness_m * s->thickness_m / (E0 * s->permittivity);
  double lo = 1, hi = pow(4.0, 1.0 / 6.0);
  for (int i = 0; i < 200; i++) {
    const double mid = 0.5 * (lo + hi);
    if (k * (pow(mid, -2) - pow(mid, -8)) < V * V) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

static double cap(const deap_scene *s, double l) {
  return E0 * s->permittivity * pow(s->side_m * l * l, 2) / s->thickness_m;
}

/* Every number of a completed cycle is finite. */
static int all_finite(const deap_sim_result *r) {
  const double v[] = {r->stretch_max, r->stretch_min, r->capacitance_max_F, r->capacitance_min_F,
                      r->energy_converted_J, r->energy_harvested_J, r->work_in_J, r->snap_loss_J,
                      r->energy_balance_residual_J, r->error_bound_J, r->work_error_bound_J};
  for (size_t i = 0; i < sizeof v / sizeof v[0]; i++)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* ---------- pull-in ---------- */

/* 0.995 V_c: the fold is 0.5 % away, where dV/dl -> 0 and a Newton step is ill-conditioned. */
static int case_pull_in_below(void) {
  deap_scene s;
  if (pull_in_scene(&s)) return 1;
  const double Vc = v_crit(&s);
  s.actuation_voltage_V = 0.995 * Vc;
  deap_sim_sample buf[400];
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_QUASI_STATIC;
  o.buffer = buf;
  o.buffer_len = sizeof buf / sizeof buf[0];
  deap_sim_result r;
  deap_error e;
  int rc = deap_simulate(&neo_hookean, &s, &o, &r, &e);
  CHECK(rc == 0, "rc %d: %s", rc, e.message);
  CHECK(r.completed && all_finite(&r), "completed %d", r.completed);
  const double la = l_equilibrium(&s, s.actuation_voltage_V), lh = l_equilibrium(&s, s.voltage_V);
  CHECK(rel(r.stretch_max, la) < 1e-9, "stretch at 0.995 V_c %.12g, closed form %.12g",
        r.stretch_max, la);
  CHECK(rel(r.capacitance_max_F, cap(&s, la)) < 1e-8, "Cmax %.10g", r.capacitance_max_F);
  CHECK(rel(r.capacitance_min_F, cap(&s, lh)) < 1e-8, "Cmin %.10g", r.capacitance_min_F);
  const double E = 0.5 * (cap(&s, la) - cap(&s, lh)) * s.voltage_V * s.voltage_V;
  CHECK(rel(r.energy_converted_J, E) < 1e-7, "energy %.10g J, closed form %.10g J",
        r.energy_converted_J, E);
  CHECK(rel(r.pull_in_voltage_V, Vc) < 1e-6, "pull-in voltage %.8g V", r.pull_in_voltage_V);
  CHECK(fabs(r.margin[DEAP_LIMIT_PULL_IN] - 0.005) < 1e-9, "pull-in margin %.12g",
        r.margin[DEAP_LIMIT_PULL_IN]);
  CHECK(r.first_limit < 0, "first limit %s", deap_limit_name(r.first_limit));
  /* no oscillation: under the rising voltage the stretch rises monotonically to the fold's
   * neighbourhood, and each equilibrium costs a bounded number of residual evaluations */
  size_t n0 = 0;
  for (size_t i = 1; i < r.n_samples && buf[i].phase == 0; i++, n0++)
    CHECK(buf[i].stretch >= buf[i - 1].stretch - 1e-12, "stretch falls at t = %g s: %.12g -> %.12g",
          buf[i].time_s, buf[i - 1].stretch, buf[i].stretch);
  CHECK(n0 > 50, "only %zu samples in the actuation phase", n0);
  CHECK(r.rhs_evals < 40 * r.steps, "%ld residual evaluations for %ld steps", r.rhs_evals, r.steps);
  /* the scene's own choice (AUTO: the elastic film's ringing undoes the pinned quasi-static)
   * completes too, finite, with the same pull-in margin and a bounded step count */
  o = deap_sim_default_options();
  rc = deap_simulate(&neo_hookean, &s, &o, &r, &e);
  CHECK(rc == 0 && r.completed && all_finite(&r), "default options: rc %d: %s", rc, e.message);
  CHECK(r.margin[DEAP_LIMIT_PULL_IN] > 0 && r.margin[DEAP_LIMIT_PULL_IN] < 0.01,
        "default options: pull-in margin %g", r.margin[DEAP_LIMIT_PULL_IN]);
  CHECK(r.steps <= 20000, "default options: %ld steps", r.steps);
  return 0;
}

/* The diagnosis of an actuation above V_c, for one choice of dynamics. */
static int diagnosed(deap_scene *s, deap_dynamics dyn, const char *what) {
  const double Vc = v_crit(s);
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = dyn;
  deap_sim_result r;
  deap_error e;
  deap_error_clear(&e);
  const double t0 = seconds();
  const int rc = deap_simulate(&neo_hookean, s, &o, &r, &e);
  const double dt = seconds() - t0;
  CHECK(rc == DEAP_EUNSTABLE, "%s: rc %d (%s), expected DEAP_EUNSTABLE", what, rc, e.message);
  CHECK(strstr(e.message, "electromechanical instability"), "%s: message '%s'", what, e.message);
  CHECK(!r.completed && !r.energy_valid, "%s: completed %d, energy_valid %d", what, r.completed,
        r.energy_valid);
  CHECK(r.margin[DEAP_LIMIT_PULL_IN] <= 0, "%s: pull-in margin %g", what,
        r.margin[DEAP_LIMIT_PULL_IN]);
  /* the crossing: in the actuation ramp V(t) = Vact s(t/T0), where s(u) = 1/1.005; the
   * quasi-static stepper names it at the first step without an equilibrium (T0/64 later at
   * most), the dynamic run where the voltage passes V_c */
  const double T0 = s->phase_fraction[0] / s->frequency_Hz;
  double lo = 0, hi = 1;
  for (int i = 0; i < 100; i++) {
    const double u = 0.5 * (lo + hi);
    if (u * u * u * (10 + u * (-15 + 6 * u)) * s->actuation_voltage_V < Vc) lo = u;
    else hi = u;
  }
  const double tc = lo * T0, t = r.limit_time_s[DEAP_LIMIT_PULL_IN];
  CHECK(t >= tc - 1e-9 && t <= tc + T0 / 64 + 1e-9, "%s: pull-in at t = %.6g s, V passes V_c at "
        "%.6g s", what, t, tc);
  CHECK(isfinite(r.pull_in_voltage_V) && rel(r.pull_in_voltage_V, Vc) < 1e-6, "%s: pull-in %g V",
        what, r.pull_in_voltage_V);
  CHECK(isfinite(r.stretch_max) && r.stretch_max > 1, "%s: stretch max %g", what, r.stretch_max);
  CHECK(r.steps < 20000, "%s: %ld steps", what, r.steps);
  CHECK(dt < time_limit(1), "%s: %.2f s CPU", what, dt);
  return 0;
}

/* 1.005 V_c: no equilibrium beyond the fold. Quasi-static (the scene's choice), and with inertia,
 * where the film runs away until the integrator stops. */
static int case_pull_in_above(void) {
  deap_scene s;
  if (pull_in_scene(&s)) return 1;
  s.actuation_voltage_V = 1.005 * v_crit(&s);
  if (diagnosed(&s, DEAP_DYNAMICS_AUTO, "scene's dynamics")) return 1;
  return diagnosed(&s, DEAP_DYNAMICS_DYNAMIC, "dynamic");
}

/* A stiffening film (Yeoh, C30 > 0) just above its own pull-in with inertia: it snaps through to
 * the stiff branch far beyond rupture and completes there. That is no operating point: the
 * pull-in and rupture crossings are flagged and the energy is not valid; nothing is NaN. */
static int case_snap_through(void) {
  deap_scene s;
  if (pull_in_scene(&s)) return 1;
  const deap_material m = {.C10 = 2.5e4, .C20 = -100, .C30 = 2};
  double lc, Vc;
  deap_error e;
  int rc = deap_pull_in(&m, &s, &lc, &Vc, &e);
  CHECK(rc == 0 && lc > 1.2 && lc < 1.3 && Vc > 0, "pull-in rc %d at %g, %g V", rc, lc, Vc);
  s.actuation_voltage_V = 1.01 * Vc;
  deap_sim_options o = deap_sim_default_options();
  o.dynamics = DEAP_DYNAMICS_DYNAMIC;
  deap_sim_result r;
  rc = deap_simulate(&m, &s, &o, &r, &e);
  if (rc == DEAP_EUNSTABLE) { /* a run away named as such is a diagnosis too */
    CHECK(strstr(e.message, "electromechanical instability"), "message '%s'", e.message);
  } else {
    CHECK(rc == 0 && r.completed && all_finite(&r), "rc %d: %s", rc, e.message);
    CHECK(r.stretch_max > 2 * lc, "stretch max %g: no snap-through", r.stretch_max);
  }
  CHECK(!r.energy_valid && r.first_limit >= 0, "energy valid %d, first limit %s", r.energy_valid,
        deap_limit_name(r.first_limit));
  CHECK(r.margin[DEAP_LIMIT_PULL_IN] < 0, "pull-in margin %g", r.margin[DEAP_LIMIT_PULL_IN]);
  CHECK(rc || r.margin[DEAP_LIMIT_RUPTURE] < 0, "rupture margin %g at stretch %g",
        r.margin[DEAP_LIMIT_RUPTURE], r.stretch_max);
  CHECK(r.steps < 100000, "%ld steps", r.steps);
  return 0;
}

/* ---------- a stiff dynamic scene ---------- */

/* A 1 mm free film at 1 Hz: its natural frequency sqrt(6 mu / rho) / (2 pi L0) = 2.8 kHz is 2800
 * times the cycle rate. The voltage step at the start of the active phase sets it ringing, and
 * the elastic film has no damping: the inertia bound exceeds the tolerance, and resolving the
 * ringing takes some 30000 ODE steps, over the default budget of 20000. */
static int stiff_scene(deap_scene *s) {
  if (pull_in_scene(s)) return 1;
  s->side_m = 1e-3;
  s->thickness_m = 1e-4;
  const double Vc = v_crit(s);
  s->actuation_voltage_V = 0.8 * Vc;
  s->voltage_V = 0.4 * Vc;
  return 0;
}

static int case_stiff_dynamic(void) {
  deap_scene s;
  if (stiff_scene(&s)) return 1;
  deap_sim_options o = deap_sim_default_options();
  deap_sim_result r;
  deap_error e;
  const double t0 = seconds();
  int rc = deap_simulate(&neo_hookean, &s, &o, &r, &e);
  const double dt = seconds() - t0;
  CHECK(rc == 0 && r.completed && all_finite(&r), "rc %d: %s", rc, e.message);
  CHECK(r.quasi_static, "ran dynamic (%ld steps)", r.steps);
  CHECK(r.dynamic_steps_refused > 0 && r.dynamic_steps_refused <= o.dynamic_step_budget + 1,
        "dynamic attempt: %ld steps against a budget of %ld", r.dynamic_steps_refused,
        o.dynamic_step_budget);
  CHECK(!strcmp(r.items[0].name, "inertia") && !strcmp(r.items[0].action, "over-budget"),
        "inertia item %s %s", r.items[0].name, r.items[0].action);
  CHECK(strstr(r.warnings, "budget") && strstr(r.warnings, "--dynamics dynamic"),
        "warnings '%s'", r.warnings);
  CHECK(r.natural_period_s * 1000 < 1 / s.frequency_Hz, "natural period %g s",
        r.natural_period_s);
  /* the quasi-static oracle */
  const double la = l_equilibrium(&s, s.actuation_voltage_V), lh = l_equilibrium(&s, s.voltage_V);
  const double E = 0.5 * (cap(&s, la) - cap(&s, lh)) * s.voltage_V * s.voltage_V;
  CHECK(rel(r.energy_converted_J, E) < 1e-7, "energy %.10g J, closed form %.10g J",
        r.energy_converted_J, E);
  /* the stated bound is the ringing's: above the tolerance, and it covers the dynamic answer */
  const double bound = r.items[0].bound_J;
  CHECK(bound > o.fidelity_tol * E && r.error_bound_J >= bound, "bound %g J, total %g J", bound,
        r.error_bound_J);
  CHECK(dt < time_limit(1), "%.2f s CPU", dt);
  deap_sim_result d;
  o.dynamics = DEAP_DYNAMICS_DYNAMIC; /* the override: no budget */
  rc = deap_simulate(&neo_hookean, &s, &o, &d, &e);
  CHECK(rc == 0 && d.completed && all_finite(&d) && !d.quasi_static, "dynamic: rc %d: %s", rc,
        e.message);
  CHECK(d.steps > o.dynamic_step_budget, "the dynamic run took only %ld steps", d.steps);
  CHECK(fabs(d.energy_converted_J - r.energy_converted_J) <= bound,
        "dynamic %.6g J against quasi-static %.6g J: outside the stated bound %.3g J",
        d.energy_converted_J, r.energy_converted_J, bound);
  printf("  stiff: natural period %.3g s; quasi-static %.6g J (closed form %.6g J), inertia bound "
         "%.3g J, dynamic attempt stopped at %ld steps; full dynamic run %.6g J in %ld steps\n",
         r.natural_period_s, r.energy_converted_J, E, bound, r.dynamic_steps_refused,
         d.energy_converted_J, d.steps);
  CHECK(fabs(d.energy_converted_J - r.energy_converted_J) > 1e-3 * bound,
        "dynamic and quasi-static agree to %.3g J: the scene does not ring",
        fabs(d.energy_converted_J - r.energy_converted_J));
  return 0;
}

/* The free film's quasi-static energy on the stiff scene as a function of its modulus. */
static double stiff_energy(const deap_scene *s, double mu) {
  const double scale = sqrt(MU / mu); /* V^2 ~ mu: l(V; mu) = l(V sqrt(MU / mu); MU) */
  const double la = l_equilibrium(s, s->actuation_voltage_V * scale);
  const double lh = l_equilibrium(s, s->voltage_V * scale);
  return 0.5 * (cap(s, la) - cap(s, lh)) * s->voltage_V * s->voltage_V;
}

/* The uncertainty on the stiff scene, C10 with 1 % sd: the centre over the budget is
 * quasi-static, and so is every sample (each would otherwise spend the budget again: the
 * propagation must cost far less than one budget per job). The delta method equals the closed
 * form's derivative, and the Monte Carlo agrees with it. */
static int case_stiff_uq(void) {
  deap_scene s;
  if (stiff_scene(&s)) return 1;
  deap_sim_result one;
  deap_error e;
  double t0 = seconds();
  CHECK(deap_simulate(&neo_hookean, &s, NULL, &one, &e) == 0, "%s", e.message);
  const double t_one = seconds() - t0;
  static deap_param_dist d;
  static deap_uq_result r;
  memset(&d, 0, sizeof d);
  d.material = neo_hookean;
  d.n = 3;
  const double sd = 0.01 * neo_hookean.C10;
  d.covariance[0] = sd * sd;
  d.tau_window_s[0] = d.tau_window_s[1] = NAN;
  for (int m = 0; m < DEAP_N_MODES; m++) d.fitted_stretch_max[m] = NAN;
  deap_uq_options o = deap_uq_default_options();
  o.n_samples = 40;
  t0 = seconds();
  CHECK(deap_uq_propagate(&d, &s, &o, &r, &e) == 0, "%s", e.message);
  const double t_uq = seconds() - t0;
  const size_t jobs = 2 + (size_t)o.n_samples;
  printf("  stiff uq: one budgeted simulation %.3g s CPU, propagation (%zu jobs) %.3g s CPU\n",
         t_one, jobs, t_uq);
  CHECK(r.centre.dynamic_steps_refused > 0 && r.centre.quasi_static, "centre dynamic");
  CHECK(t_uq < t_one + 0.25 * (double)jobs * t_one, "%.3g s CPU for %zu jobs, one budgeted run "
        "%.3g s", t_uq, jobs, t_one);
  const deap_uq_output *E = &r.out[DEAP_UQ_ENERGY_CONVERTED];
  CHECK(r.n_failed == 0 && E->n_valid == (size_t)o.n_samples, "%d failed", r.n_failed);
  const double mu = 2 * neo_hookean.C10, h = 1e-4 * mu;
  const double dE = (stiff_energy(&s, mu + h) - stiff_energy(&s, mu - h)) / (2 * h);
  CHECK(rel(E->value, stiff_energy(&s, mu)) < 1e-7, "centre %.10g J", E->value);
  CHECK(rel(E->sd_delta, fabs(dE) * 2 * sd) < 1e-3, "delta sd %.6g J, closed form %.6g J",
        E->sd_delta, fabs(dE) * 2 * sd);
  CHECK(!E->nonlinear && isfinite(E->sd_mc), "Monte Carlo sd %g against delta %g", E->sd_mc,
        E->sd_delta);
  CHECK(E->ci95_mc[0] < E->value && E->value < E->ci95_mc[1], "interval [%g, %g] J",
        E->ci95_mc[0], E->ci95_mc[1]);
  return 0;
}

/* ---------- the table ---------- */

typedef struct hard_case {
  const char *name;
  const char *behaviour;
  int (*run)(void);
} hard_case;

static const hard_case cases[] = {
    {"pull-in-below", "0.995 V_c: completes; stretch, Cmax, Cmin, energy = closed-form "
                      "equilibrium; margin 1 - V/V_c; stretch monotone (no oscillation)",
     case_pull_in_below},
    {"pull-in-above", "1.005 V_c: diagnosed (electromechanical instability, pull-in crossed where "
                      "V passes V_c), quasi-static and dynamic; no NaN, no hang",
     case_pull_in_above},
    {"pull-in-snap-through", "stiffening film at 1.01 V_c with inertia: snaps through beyond "
                             "rupture; flagged (pull-in and rupture crossed, energy not valid), "
                             "finite",
     case_snap_through},
    {"stiff-dynamic", "natural frequency 2800x the cycle rate, undamped ringing over the dynamic "
                      "step budget: quasi-static energy = closed form, inertia bound stated and "
                      "covering the dynamic answer, bounded steps, under 1 s",
     case_stiff_dynamic},
    {"stiff-dynamic-uncertainty", "the same scene's uncertainty (C10 1 % sd, 40 samples): every "
                                  "job quasi-static on the centre's plan (far below one budget "
                                  "each), delta sd = closed-form derivative, Monte Carlo agrees",
     case_stiff_uq},
};

int main(void) {
  int failed = 0;
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    const int bad = cases[i].run() != 0;
    printf("hard-case %s | %s | %s\n", cases[i].name, cases[i].behaviour,
           bad ? "failed" : "passed");
    failed += bad;
  }
  return failed ? 1 : 0;
}
