/* deap_measure: capacitances and energy of bench traces built from a closed-form circuit model
 * (charge through a resistor at constant C, a capacitance ramp at constant V with I = V dC/dt,
 * discharge through the resistor), with offset, drift, leakage and seeded noise; bad traces. */
#include "sim_fixture.h"
#include "deapfit/measure.h"
#include "sim_result_internal.h"

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The circuit model of a trace. */
typedef struct model {
  double c_max, c_min;  /* F, at the start and end of the active phase */
  double volt;          /* V, the active (poling) voltage */
  double tau;           /* s, RC of charge and discharge */
  double quiet, active; /* s, each quiet segment and the active ramp */
  double dt;            /* s */
  double noise, offset, drift; /* A, A, A/s on the current channel */
  double leak_S;        /* ohmic leakage conductance, S */
  unsigned long seed;
  double phase;         /* row k at (k + phase) dt: where the samples fall against the steps */
  double v_noise;       /* V, white noise on the voltage channel */
  double i_step;        /* A, > 0: the current channel quantised to this step */
  int no_head;          /* the charge starts at t = 0: no quiet rows before it */
  double jitter;        /* each row's time moved by up to this share of dt (non-uniform) */
  int s_curve;          /* the source ramps the voltage as a raised cosine over the 12 tau of
                           the charge (I = Cmax dV/dt) instead of an RC charge */
} model;

static model paper_model(void) {
  /* Jean-Mistral et al., section 4.2: Cmax 80.2 pF, Cmin 66.2 pF at 2 kV give 28 uJ (checked
   * against the seed text of the paper, ../shared/seed). Timing and noise are ours. */
  return (model){.c_max = 80.2e-12, .c_min = 66.2e-12, .volt = 2000, .tau = 80e-6,
                 .quiet = 5e-3, .active = 10e-3, .dt = 2e-6, .noise = 20e-9, .offset = 50e-9,
                 .drift = 1e-6, .leak_S = 0, .seed = 7, .phase = 0.5};
}

/* The bundled sample trace's timing (tools/sample_trace.py): RC 0.4 ms sampled every 20 us. */
static model bundled_model(void) {
  model m = paper_model();
  m.tau = 0.4e-3, m.dt = 20e-6;
  return m;
}

typedef struct trace {
  size_t n;
  double *t, *v, *i;
} trace;

static void trace_free(trace *tr) { free(tr->t), free(tr->v), free(tr->i); }

/* Film voltage and current (no noise, no offset) at time t. */
static void circuit(const model *m, double t, double *v, double *i) {
  double tc = m->no_head ? 0 : m->quiet, ta = tc + 12 * m->tau, td = ta + m->active, te = td + 12 * m->tau;
  *v = *i = 0;
  if (t >= tc && t < ta && m->s_curve) {
    const double pi = 3.14159265358979323846;
    double ph = pi * (t - tc) / (ta - tc);
    *v = 0.5 * m->volt * (1 - cos(ph)), *i = m->c_max * 0.5 * m->volt * pi / (ta - tc) * sin(ph);
  } else if (t >= tc && t < ta) {
    double x = exp(-(t - tc) / m->tau);
    *v = m->volt * (1 - x), *i = m->c_max * m->volt / m->tau * x;
  } else if (t >= ta && t < td) {
    *v = m->volt, *i = m->volt * (m->c_min - m->c_max) / m->active;
  } else if (t >= td && t < te) {
    double x = exp(-(t - td) / m->tau);
    *v = m->volt * x, *i = -m->c_min * m->volt / m->tau * x;
  }
  *i += m->leak_S * *v;
}

static trace make_trace(const model *m) {
  double end = (m->no_head ? 1 : 2) * m->quiet + 24 * m->tau + m->active + m->quiet;
  trace tr = {.n = (size_t)(end / m->dt)};
  tr.t = malloc(tr.n * sizeof *tr.t), tr.v = malloc(tr.n * sizeof *tr.v);
  tr.i = malloc(tr.n * sizeof *tr.i);
  assert_non_null(tr.t), assert_non_null(tr.v), assert_non_null(tr.i);
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, m->seed);
  for (size_t k = 0; k < tr.n; ++k) {
    tr.t[k] = ((double)k + m->phase) * m->dt; /* 0.5: the steps fall midway between samples */
    if (m->jitter > 0) tr.t[k] += m->jitter * m->dt * (2 * gsl_rng_uniform(rng) - 1);
    circuit(m, tr.t[k], &tr.v[k], &tr.i[k]);
    tr.i[k] += m->offset + m->drift * tr.t[k] + gsl_ran_gaussian_ziggurat(rng, m->noise);
    if (m->v_noise > 0) tr.v[k] += gsl_ran_gaussian_ziggurat(rng, m->v_noise);
    if (m->i_step > 0) tr.i[k] = m->i_step * round(tr.i[k] / m->i_step);
  }
  gsl_rng_free(rng);
  return tr;
}

static int measure(const trace *tr, deap_measure_result *r, deap_error *err) {
  deap_measure_options o = deap_measure_default_options();
  return deap_measure_arrays("trace", tr->n, tr->t, tr->v, tr->i, &o, r, err);
}

/* |got - want| within k stated standard errors plus an absolute floor. */
static void assert_within(const deap_estimate *e, double want, double k, double floor,
                          const char *what) {
  double tol = k * e->std_error + floor;
  if (!(fabs(e->value - want) <= tol))
    fail_msg("%s: %.9g, expected %.9g within %.3g (stderr %.3g)", what, e->value, want, tol,
             e->std_error);
}

/* The paper's numbers: 80.2 pF, 66.2 pF at 2 kV give 28.0 uJ by 1/2 (Cmax - Cmin) V^2, and so
 * does the direct integral of V I over the cycle (no leakage: the energy balance). */
static void test_paper_numbers(void **state) {
  (void)state;
  model m = paper_model();
  trace tr = make_trace(&m);
  deap_measure_result r;
  deap_error err;
  int rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  assert_within(&r.capacitance_max_F, 80.2e-12, 4, 1e-3 * 80.2e-12, "Cmax");
  assert_within(&r.capacitance_min_F, 66.2e-12, 4, 1e-3 * 66.2e-12, "Cmin");
  print_message("paper trace: Cmax %.5g +- %.2g pF, Cmin %.5g +- %.2g pF, E_cv %.5g +- %.2g uJ, "
                "E_int %.5g +- %.2g uJ, E_cq %.5g uJ\n", r.capacitance_max_F.value * 1e12,
                r.capacitance_max_F.std_error * 1e12, r.capacitance_min_F.value * 1e12,
                r.capacitance_min_F.std_error * 1e12, r.energy_converted_J.value * 1e6,
                r.energy_converted_J.std_error * 1e6, r.energy_integrated_J.value * 1e6,
                r.energy_integrated_J.std_error * 1e6, r.energy_constant_charge_J.value * 1e6);
  /* the oracle: the paper's equation 2 on its own numbers, 1/2 (80.2 - 66.2) pF (2 kV)^2 */
  const double e_paper = 0.5 * (80.2e-12 - 66.2e-12) * 2000.0 * 2000.0;
  TU_ASSERT_REL(e_paper, 28.0e-6, 1e-12, "equation 2 on the paper's numbers");
  TU_ASSERT_REL(r.energy_converted_J.value, e_paper, 5e-3, "E constant voltage");
  TU_ASSERT_REL(r.energy_integrated_J.value, 28.0e-6, 5e-3, "E = -int V I dt");
  /* constant charge from Cmax V: 1/2 (Cmax V)^2 (1/Cmin - 1/Cmax) */
  double q = 80.2e-12 * 2000;
  TU_ASSERT_REL(r.energy_constant_charge_J.value, 0.5 * q * q * (1 / 66.2e-12 - 1 / 80.2e-12),
                5e-3, "E constant charge");
  TU_ASSERT_REL(r.charge_moved_C.value, 14e-12 * 2000, 5e-3, "charge moved");
  TU_ASSERT_REL(r.voltage_active_V, 2000, 1e-5, "active voltage");
  TU_ASSERT_REL(r.current_offset_A[0], 50e-9 + 1e-6 * 2.25e-3, 0.2, "offset before");
  TU_ASSERT_REL(r.current_noise_A, 20e-9, 0.1, "noise from the quiet segments");
  assert_true(r.capacitance_max_F.std_error > 0);
  assert_true(fabs(r.leakage_conductance_S.value) <= 4 * r.leakage_conductance_S.std_error +
                                                         1e-12);
  trace_free(&tr);
}

/* A film that expands under voltage (C rises from 66.2 to 80.2 pF during the active phase):
 * the energies are signed as simulate's, -28.0 uJ at constant voltage (oracle: equation 2 with
 * the start and end capacitances), never +28. */
static void test_expanding_film_negative_energy(void **state) {
  (void)state;
  model m = paper_model();
  m.c_max = 66.2e-12, m.c_min = 80.2e-12; /* start, end */
  trace tr = make_trace(&m);
  deap_measure_result r;
  deap_error err;
  int rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  TU_ASSERT_REL(r.capacitance_start_F.value, 66.2e-12, 1e-3, "C at start");
  TU_ASSERT_REL(r.capacitance_end_F.value, 80.2e-12, 1e-3, "C at end");
  const double e_truth = 0.5 * (66.2e-12 - 80.2e-12) * 2000.0 * 2000.0;
  TU_ASSERT_REL(r.energy_converted_J.value, e_truth, 5e-3, "E constant voltage, signed");
  assert_true(r.energy_converted_J.value < 0 && r.energy_constant_charge_J.value < 0);
  double q = 66.2e-12 * 2000;
  TU_ASSERT_REL(r.energy_constant_charge_J.value, 0.5 * q * q * (1 / 80.2e-12 - 1 / 66.2e-12),
                5e-3, "E constant charge, signed");
  TU_ASSERT_REL(r.energy_integrated_J.value, e_truth, 5e-3, "-int V I dt agrees in sign");
  trace_free(&tr);
}

/* A leaky film (G = 2 nS: Rp 500 MOhm): the charge imbalance gives G back, the capacitances stay
 * right, and the integral is the conversion minus the leakage loss G int V^2 dt. */
static void test_leakage(void **state) {
  (void)state;
  model m = paper_model();
  m.leak_S = 2e-9;
  trace tr = make_trace(&m);
  deap_measure_result r;
  deap_error err;
  int rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  TU_ASSERT_REL(r.leakage_conductance_S.value, 2e-9, 0.02, "G");
  TU_ASSERT_REL(r.leakage_current_A.value, 4e-6, 0.02, "leakage current at 2 kV");
  TU_ASSERT_REL(r.capacitance_max_F.value, 80.2e-12, 2e-3, "Cmax with leakage");
  TU_ASSERT_REL(r.capacitance_min_F.value, 66.2e-12, 2e-3, "Cmin with leakage");
  double w2 = 0;
  for (size_t k = 1; k < tr.n; ++k)
    w2 += 0.5 * (tr.v[k] * tr.v[k] + tr.v[k - 1] * tr.v[k - 1]) * (tr.t[k] - tr.t[k - 1]);
  TU_ASSERT_REL(r.energy_integrated_J.value, 28.0e-6 - 2e-9 * w2, 5e-3, "E net of leakage");
  trace_free(&tr);
}

/* Loud noise (2 uA): the values lie within their stated errors, and the stated error matches
 * the spread over independent noise realisations (an oracle independent of the Monte Carlo). */
static void test_noise_uncertainty(void **state) {
  (void)state;
  enum { REAL = 24 };
  double c[REAL], sd_stated = 0;
  for (int k = 0; k < REAL; ++k) {
    model m = paper_model();
    m.noise = 2e-6;
    m.seed = 100 + (unsigned long)k;
    trace tr = make_trace(&m);
    deap_measure_result r;
    deap_error err;
    deap_measure_options o = deap_measure_default_options();
    o.mc_draws = 60;
    int rc = deap_measure_arrays("noisy", tr.n, tr.t, tr.v, tr.i, &o, &r, &err);
    if (rc) fail_msg("%s", err.message);
    assert_within(&r.capacitance_max_F, 80.2e-12, 4.5, 1e-15, "Cmax, noisy");
    assert_within(&r.energy_converted_J, 28e-6, 4.5, 1e-9, "E, noisy");
    c[k] = r.capacitance_max_F.value;
    sd_stated += r.capacitance_max_F.std_error / REAL;
    trace_free(&tr);
  }
  double mean = 0, var = 0;
  for (int k = 0; k < REAL; ++k) mean += c[k] / REAL;
  for (int k = 0; k < REAL; ++k) var += (c[k] - mean) * (c[k] - mean) / (REAL - 1);
  double ratio = sqrt(var) / sd_stated;
  print_message("Cmax spread over %d realisations %.3g F, stated %.3g F (ratio %.3g)\n", REAL,
                sqrt(var), sd_stated, ratio);
  if (!(ratio > 0.7 && ratio < 1.4))
    fail_msg("spread %.3g F over %d realisations vs stated %.3g F (ratio %.3g)", sqrt(var), REAL,
             sd_stated, ratio);
}

/* Bad traces: each refused with DEAP_EDATA, naming the row and what was expected. */
static void expect_refused(const trace *tr, const char *needle) {
  deap_measure_result r;
  deap_error err;
  int rc = measure(tr, &r, &err);
  assert_int_equal(rc, DEAP_EDATA);
  if (!strstr(err.message, needle)) fail_msg("message '%s' lacks '%s'", err.message, needle);
  assert_true(err.line > 0 || strstr(needle, "time"));
}

static void test_bad_traces(void **state) {
  (void)state;
  model m = paper_model();
  trace tr = make_trace(&m);
  size_t n = tr.n;
  double *v0 = malloc(n * sizeof *v0), *i0 = malloc(n * sizeof *i0);
  memcpy(v0, tr.v, n * sizeof *v0), memcpy(i0, tr.i, n * sizeof *i0);
  /* no active phase: the voltage ramps up and down, never holds */
  for (size_t k = 0; k < n; ++k) tr.v[k] = 2000 * (1 - fabs(2 * (double)k / (double)n - 1));
  for (size_t k = 0; k < n / 10; ++k) tr.v[k] = 0;
  for (size_t k = n - n / 10; k < n; ++k) tr.v[k] = 0;
  expect_refused(&tr, "no active phase");
  memcpy(tr.v, v0, n * sizeof *v0);
  /* saturated current: clipped at +1 mA during the charge pulse */
  for (size_t k = 0; k < n; ++k) tr.i[k] = fmin(i0[k], 1e-3);
  expect_refused(&tr, "saturated");
  /* no signal: the current channel holds only its noise and offset */
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  for (size_t k = 0; k < n; ++k) tr.i[k] = 50e-9 + gsl_ran_gaussian(rng, 20e-9);
  gsl_rng_free(rng);
  expect_refused(&tr, "no signal");
  memcpy(tr.i, i0, n * sizeof *i0);
  /* no quiet segment after the discharge: the trace ends 10 rows into it */
  trace cut = {.n = 7990, .t = tr.t, .v = tr.v, .i = tr.i};
  expect_refused(&cut, "no quiet segment after the discharge");
  /* the segment after the discharge not quiet: a 5 uA pulse 200 rows before the end */
  for (size_t k = n - 200; k < n - 190; ++k) tr.i[k] += 5e-6;
  expect_refused(&tr, "not quiet");
  memcpy(tr.i, i0, n * sizeof *i0);
  /* one glitch sample (500 uA) in the active phase */
  tr.i[6000] = 5e-4;
  expect_refused(&tr, "glitch");
  memcpy(tr.i, i0, n * sizeof *i0);
  /* no plateau: the voltage creeps up and down, flat within the tolerance for a few dozen
   * rows at its top (under 20 % of the charged rows) */
  for (size_t k = 0; k < n; ++k) {
    double x = ((double)k - 0.5 * (double)n) / (0.3 * (double)n);
    tr.v[k] = fabs(x) < 1 ? 2000 * (1 - x * x) : 0;
  }
  expect_refused(&tr, "no active phase");
  memcpy(tr.v, v0, n * sizeof *v0);
  /* time going backwards (the reader's row check) */
  tr.t[n / 2] = tr.t[n / 2 - 2];
  deap_measure_result r;
  deap_error err;
  assert_int_equal(measure(&tr, &r, &err), DEAP_EDATA);
  assert_non_null(strstr(err.message, "strictly increasing"));
  assert_int_equal(err.line, (long)(n / 2) + 1);
  free(v0), free(i0);
  trace_free(&tr);
}

/* Two and three cycles in one trace: each measured on its own part (split midway through the
 * rests), 80.2 / 66.2 pF and 28.0 uJ each within 4 stated errors, the parts' lines adjoining;
 * not one cycle with the whole trace's integral. 17 cycles (over DEAP_MEASURE_MAX_CYCLES) are
 * refused naming the second charge's line. */
static void test_several_cycles_each_measured(void **state) {
  (void)state;
  model m = paper_model();
  const double drift = m.drift; /* over the whole trace, not restarted with each copy */
  m.drift = 0;
  trace one = make_trace(&m);
  const int counts[3] = {2, 3, DEAP_MEASURE_MAX_CYCLES + 1};
  for (int w = 0; w < 3; ++w) {
    const int cycles = counts[w];
    size_t n = one.n * (size_t)cycles;
    trace tr = {.n = n, .t = malloc(n * sizeof(double)), .v = malloc(n * sizeof(double)),
                .i = malloc(n * sizeof(double))};
    for (size_t k = 0; k < n; ++k) {
      size_t c = k / one.n, j = k % one.n;
      tr.t[k] = one.t[j] + (double)c * one.t[one.n - 1] + (double)c * m.dt;
      tr.v[k] = one.v[j], tr.i[k] = one.i[j] + drift * tr.t[k];
    }
    deap_measure_result *r = calloc(1, sizeof *r);
    deap_error err;
    deap_measure_options o = deap_measure_default_options();
    o.mc_draws = 40;
    int rc = deap_measure_arrays("cycles", tr.n, tr.t, tr.v, tr.i, &o, r, &err);
    if (cycles > DEAP_MEASURE_MAX_CYCLES) {
      assert_int_equal(rc, DEAP_EDATA);
      if (!strstr(err.message, "cycles in one trace")) fail_msg("%s", err.message);
      size_t second = one.n; /* the second cycle's first row above 20 % of 2 kV */
      while (tr.v[second] <= 400) ++second;
      assert_int_equal(err.line, (long)second + 1);
    } else {
      if (rc) fail_msg("%d cycles: %s", cycles, err.message);
      assert_int_equal(r->n_cycles, (size_t)cycles);
      if (!strstr(r->notes, "cycles")) fail_msg("notes: %s", r->notes);
      for (int c = 0; c < cycles; ++c) {
        const deap_measure_cycle *y = &r->cycles[c];
        assert_within(&y->capacitance_start_F, 80.2e-12, 4, 0, "cycle C start");
        assert_within(&y->capacitance_end_F, 66.2e-12, 4, 0, "cycle C end");
        assert_within(&y->energy_converted_J, 28.0e-6, 4, 0, "cycle energy");
        assert_within(&y->energy_integrated_J, 28.0e-6, 4, 0, "cycle -int V I dt");
        assert_int_equal(y->first_line, c ? r->cycles[c - 1].last_line + 1 : 1);
      }
      assert_int_equal(r->cycles[cycles - 1].last_line, (long)n);
      TU_ASSERT_REL(r->capacitance_start_F.value, r->cycles[0].capacitance_start_F.value, 0,
                    "the result is the first cycle's");
    }
    free(r);
    trace_free(&tr);
  }
  trace_free(&one);
}

/* The charge starts at the first sample (no quiet rows before it, the paper's style): the
 * offset comes from the segment after the discharge, the notes say so, and 80.2 / 66.2 pF,
 * 28.0 uJ come back within 4 stated standard errors (the closed-form truth). */
static void test_charge_at_t0(void **state) {
  (void)state;
  model m = bundled_model();
  m.no_head = 1, m.drift = 0;
  trace tr = make_trace(&m);
  assert_true(tr.v[0] > 0.02 * 2000); /* charged on the first row */
  deap_measure_result r;
  deap_error err;
  int rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  if (!strstr(r.notes, "no quiet segment before the charge")) fail_msg("notes: %s", r.notes);
  assert_int_equal(r.quiet_rows[0], 0);
  assert_within(&r.capacitance_start_F, 80.2e-12, 4, 0, "Cmax, charge at t = 0");
  assert_within(&r.capacitance_end_F, 66.2e-12, 4, 0, "Cmin, charge at t = 0");
  assert_within(&r.energy_converted_J, 28.0e-6, 4, 0, "E, charge at t = 0");
  assert_true(fabs(r.leakage_conductance_S.value) <= 4 * r.leakage_conductance_S.std_error);
  trace_free(&tr);
}

/* Non-uniform sampling (every row moved by up to 40 % of the 20 us step): Cmax, Cmin, the
 * energy and -int V I dt within 4 stated errors of the closed form (it gave 80.551 / 67.823
 * pF, 25.46 uJ against an integral of 34.50 uJ). */
static void test_nonuniform_sampling(void **state) {
  (void)state;
  model m = bundled_model();
  m.jitter = 0.4;
  trace tr = make_trace(&m);
  deap_measure_result r;
  deap_error err;
  int rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  assert_within(&r.capacitance_start_F, 80.2e-12, 4, 0, "Cmax, non-uniform");
  assert_within(&r.capacitance_end_F, 66.2e-12, 4, 0, "Cmin, non-uniform");
  assert_within(&r.energy_converted_J, 28.0e-6, 4, 0, "E, non-uniform");
  assert_within(&r.energy_integrated_J, 28.0e-6, 4, 0, "-int V I dt, non-uniform");
  trace_free(&tr);
}

/* A slow s-curve charging ramp (raised cosine over 24 ms, 12 tau of 2 ms): the voltage leaves
 * 0 some 2 ms before it reaches 2 % of its peak (more than a tenth of the quiet head), so the quiet head must end before it moves (the head is then
 * quiet, no fallback note); Cmax, Cmin, the energy within 4 stated errors of the closed form
 * and the leakage within 4 of 0 (it read -1.25 nA and the energy -2.8 %). */
static void test_s_curve_charge(void **state) {
  (void)state;
  model m = bundled_model();
  m.s_curve = 1, m.tau = 2e-3, m.v_noise = 0.5; /* a recorder's voltage noise: a noise-free
                                                    plateau at the peak would read as clipped */
  trace tr = make_trace(&m);
  deap_measure_result r;
  deap_error err;
  int rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  if (strstr(r.notes, "not quiet") || r.quiet_rows[0] == 0) fail_msg("notes: %s", r.notes);
  assert_within(&r.capacitance_start_F, 80.2e-12, 4, 0, "Cmax, s-curve charge");
  assert_within(&r.capacitance_end_F, 66.2e-12, 4, 0, "Cmin, s-curve charge");
  assert_within(&r.energy_converted_J, 28.0e-6, 4, 0, "E, s-curve charge");
  assert_within(&r.leakage_conductance_S, 0, 4, 0, "G, s-curve charge");
  trace_free(&tr);
}

/* Coverage of the stated errors. Closed-form truth (Cmax 80.2 pF, Cmin 66.2 pF: the RC charge
 * holds q = Cmax V, the discharge q = Cmin V), the bundled trace's timing, 20 nA current noise;
 * the same 100 seeds in every case: sample phase 0, 0.1, 0.5, 0.9 of a 20 us step,
 * 40 and 80 us sampling, 1 % (20 V) voltage noise; z = (value - truth) / stderr. Over all
 * cases (1400 values): RMS z within 0.9 to 1.1 and at least 93.5 % inside the stated 95 %
 * interval. Per case and quantity: RMS z within 0.8 to 1.2 and at least 90 of 100 inside. The
 * leakage conductance (truth 0): at least 95 % inside over all cases, RMS z at most 1.2 per
 * case (its error is conservative, see below). The bounds are what a calibrated error passes: with exact errors the RMS z of 100 seeds scatters
 * by 0.07 and the count inside a 95 % interval by 2.2 (binomial), so "95 of 100" alone fails
 * about half the time; pooled, RMS z scatters by 0.027 and the share inside by 0.6 %. The
 * Monte Carlo behind each stated error has 50 draws. */
static void test_coverage(void **state) {
  (void)state;
  enum { SEEDS = 100 };
  struct {
    const char *name;
    double phase, dt, v_noise;
  } cases[] = {{"phase 0", 0, 20e-6, 0},     {"phase 0.1", 0.1, 20e-6, 0},
               {"phase 0.5", 0.5, 20e-6, 0}, {"phase 0.9", 0.9, 20e-6, 0},
               {"40 us", 0.3, 40e-6, 0},     {"80 us", 0.7, 80e-6, 0},
               {"1 % voltage noise", 0.5, 20e-6, 20}};
  const size_t n_cases = sizeof cases / sizeof cases[0];
  const double truth[2] = {80.2e-12, 66.2e-12};
  int inside_all = 0, g_inside = 0;
  double z2_all = 0;
  for (size_t c = 0; c < n_cases; ++c) {
    int inside[2] = {0, 0};
    double z2[2] = {0, 0}, zm[2] = {0, 0}, zg2 = 0;
    for (int seed = 0; seed < SEEDS; ++seed) {
      model m = bundled_model();
      m.phase = cases[c].phase, m.dt = cases[c].dt, m.v_noise = cases[c].v_noise;
      m.seed = 1000 + (unsigned long)seed;
      trace tr = make_trace(&m);
      deap_measure_options o = deap_measure_default_options();
      o.mc_draws = 50;
      o.seed = 77 + (unsigned long)seed;
      deap_measure_result r;
      deap_error err;
      if (deap_measure_arrays("coverage", tr.n, tr.t, tr.v, tr.i, &o, &r, &err))
        fail_msg("%s seed %d: %s", cases[c].name, seed, err.message);
      const deap_estimate *e[2] = {&r.capacitance_start_F, &r.capacitance_end_F};
      double zg = r.leakage_conductance_S.value / r.leakage_conductance_S.std_error; /* G 0 */
      zg2 += zg * zg / SEEDS, g_inside += fabs(zg) <= 1.96;
      for (int q = 0; q < 2; ++q) {
        double z = (e[q]->value - truth[q]) / e[q]->std_error;
        z2[q] += z * z / SEEDS, zm[q] += z / SEEDS;
        inside[q] += truth[q] >= e[q]->ci95[0] && truth[q] <= e[q]->ci95[1];
      }
      trace_free(&tr);
    }
    print_message("%-18s G:    RMS z %.3f\n", cases[c].name, sqrt(zg2));
    if (!(sqrt(zg2) <= 1.2)) fail_msg("%s, G: RMS z %.3f", cases[c].name, sqrt(zg2));
    for (int q = 0; q < 2; ++q) {
      print_message("%-18s %s: %3d of %d inside the 95 %% interval, RMS z %.3f, mean z %+.3f\n",
                    cases[c].name, q ? "Cmin" : "Cmax", inside[q], SEEDS, sqrt(z2[q]), zm[q]);
      if (inside[q] < 90 || !(sqrt(z2[q]) >= 0.8 && sqrt(z2[q]) <= 1.2))
        fail_msg("%s, %s: %d of %d inside, RMS z %.3f", cases[c].name, q ? "Cmin" : "Cmax",
                 inside[q], SEEDS, sqrt(z2[q]));
      inside_all += inside[q], z2_all += z2[q] / (double)(2 * n_cases);
    }
  }
  double share = (double)inside_all / (double)(2 * SEEDS * n_cases);
  print_message("all cases: %.1f %% inside, RMS z %.3f\n", 100 * share, sqrt(z2_all));
  if (!(share >= 0.935) || !(sqrt(z2_all) >= 0.9 && sqrt(z2_all) <= 1.1))
    fail_msg("%.1f %% of the values inside their 95 %% interval, RMS z %.3f", 100 * share,
             sqrt(z2_all));
  /* the leakage's error, with the uniform term for where the discharge step falls, is on the
   * safe side (RMS z 0.5-1.1): at least 95 % inside, none optimistic beyond RMS z 1.2 */
  double g_share = (double)g_inside / (double)(SEEDS * n_cases);
  print_message("leakage G (truth 0): %.1f %% inside\n", 100 * g_share);
  if (!(g_share >= 0.95)) fail_msg("G: %.1f %% inside its 95 %% interval", 100 * g_share);
}

/* Options out of range: --draws 0 and 1 (the errors are the spread of the draws) and an absurd
 * shunt (1e308 ohm gave "-nan uJ") are refused with DEAP_EINVAL; a unipolar voltage recorder
 * (negative readings clipped to exactly 0 V at rest) is not "saturated"; a current quantised
 * to 1 uA (quiet noise 0) gets its resolution as the noise floor and non-zero errors; a
 * negative leakage conductance beyond its error (a -200 nA dip in the offset during the cycle)
 * carries a warning. */
static void test_refusals_and_flags(void **state) {
  (void)state;
  model m = paper_model();
  trace tr = make_trace(&m);
  deap_measure_result r;
  deap_error err;
  deap_measure_options o = deap_measure_default_options();
  for (int d = 0; d < 2; ++d) {
    o.mc_draws = d;
    assert_int_equal(deap_measure_arrays("t", tr.n, tr.t, tr.v, tr.i, &o, &r, &err),
                     DEAP_EINVAL);
    assert_non_null(strstr(err.message, "expected 2 to 100000"));
  }
  o = deap_measure_default_options();
  o.shunt_ohm = 1e308;
  assert_int_equal(deap_measure_read("/nonexistent.csv", &o, &r, &err), DEAP_EINVAL);
  assert_non_null(strstr(err.message, "shunt resistance"));
  /* unipolar voltage recorder */
  model mv = paper_model();
  mv.v_noise = 0.5;
  trace tv = make_trace(&mv);
  for (size_t k = 0; k < tv.n; ++k) tv.v[k] = fmax(tv.v[k], 0);
  int rc = measure(&tv, &r, &err);
  if (rc) fail_msg("unipolar voltage: %s", err.message);
  trace_free(&tv);
  /* current quantised to 1 uA */
  model mq = paper_model();
  mq.i_step = 1e-6;
  trace tq = make_trace(&mq);
  rc = measure(&tq, &r, &err);
  if (rc) fail_msg("quantised current: %s", err.message);
  if (!strstr(r.notes, "resolution")) fail_msg("notes: %s", r.notes);
  TU_ASSERT_REL(r.current_noise_A, 1e-6 / sqrt(12.0), 1e-6, "noise floor");
  assert_true(r.capacitance_max_F.std_error > 0);
  assert_within(&r.capacitance_max_F, 80.2e-12, 3, 0, "Cmax, quantised current");
  assert_within(&r.capacitance_min_F, 66.2e-12, 3, 0, "Cmin, quantised current");
  assert_within(&r.energy_converted_J, 28.0e-6, 3, 0, "E, quantised current");
  print_message("1 uA current steps: Cmax %.5g +- %.2g pF, Cmin %.5g +- %.2g pF\n",
                r.capacitance_max_F.value * 1e12, r.capacitance_max_F.std_error * 1e12,
                r.capacitance_min_F.value * 1e12, r.capacitance_min_F.std_error * 1e12);
  trace_free(&tq);
  /* the offset dips by 200 nA during the cycle */
  rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  assert_int_equal(r.warnings[0], '\0');
  for (size_t k = 0; k < tr.n; ++k)
    if (tr.t[k] > 4.8e-3 && tr.t[k] < 20e-3) tr.i[k] -= 200e-9;
  rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  if (!strstr(r.warnings, "negative leakage")) fail_msg("warnings: '%s'", r.warnings);
  assert_true(r.leakage_conductance_S.value < -3 * r.leakage_conductance_S.std_error);
  trace_free(&tr);
}

/* A trace file with a shunt voltage, read by the CLI: the numbers, the JSON keys, exit 3 and an
 * empty stdout for a bad file. */
static void write_csv(const char *path, const trace *tr, double shunt, int backwards_at) {
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "time [ms],voltage [kV],%s\n", shunt > 0 ? "shunt voltage [mV]" : "current [uA]");
  for (size_t k = 0; k < tr->n; ++k) {
    double t = (int)k == backwards_at ? tr->t[k - 2] : tr->t[k];
    double i = shunt > 0 ? tr->i[k] * shunt * 1e3 : tr->i[k] * 1e6;
    fprintf(f, "%.10g,%.10g,%.10g\n", t * 1e3, tr->v[k] * 1e-3, i);
  }
  fclose(f);
}

/* `deapfit measure path` with stdout into a file of dir, stderr dropped: the exit status; the
 * stdout the command wrote into out. */
static int run_stdout_to(const char *dir, const char *path, char *out, size_t n) {
  char cmd[1400], so[600];
  snprintf(so, sizeof so, "%s/stdout.txt", dir);
  snprintf(cmd, sizeof cmd, "('%s' measure '%s' >'%s' 2>/dev/null)", DEAP_CLI, path, so);
  int rc = tu_run(cmd, NULL, 0);
  FILE *f = fopen(so, "r");
  assert_non_null(f);
  size_t got = fread(out, 1, n - 1, f);
  out[got] = '\0';
  fclose(f);
  return rc;
}

static void test_cli(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  char path[512], cmd[1400], out[16384];
  model m = paper_model();
  trace tr = make_trace(&m);
  snprintf(path, sizeof path, "%s/trace.csv", dir);
  write_csv(path, &tr, 1000, -1);
  snprintf(cmd, sizeof cmd, "'%s' measure '%s' --shunt 1000 --json --draws 20", DEAP_CLI, path);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  const char *keys[] = {"\"capacitance_max_F\"", "\"capacitance_min_F\"", "\"energy_converted_J\"",
                        "\"stderr\"", "\"ci95\""};
  for (size_t k = 0; k < 5; ++k)
    if (!strstr(out, keys[k])) fail_msg("no %s in\n%s", keys[k], out);
  const char *e = strstr(out, "\"energy_converted_J\"");
  const char *val = strstr(e, "\"value\":");
  assert_non_null(val);
  TU_ASSERT_REL(strtod(val + 8, NULL), 28e-6, 5e-3, "CLI energy");
  /* --compare: the simulator's values and the relative error beside the measured ones */
  snprintf(cmd, sizeof cmd, "'%s' measure '%s' --shunt 1000 --json --draws 5 --no-uncertainty "
           "--compare "
           "'%s/fits/vhb4910-synthetic.json' '%s/datasets/scenes/paper-experiment-lp4.json'",
           DEAP_CLI, path, DEAP_SOURCE_DIR, DEAP_SOURCE_DIR);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  const char *cmp = strstr(out, "\"compare\"");
  if (!cmp || !strstr(cmp, "\"relative_error\"") || !strstr(cmp, "\"predicted\""))
    fail_msg("no compare block in\n%s", out);
  /* --draws 0 and 1, an absurd --shunt: usage errors, exit 2 */
  const char *bad_opts[] = {"--draws 0", "--draws 1", "--shunt 1e308", "--shunt 1e-9"};
  for (size_t k = 0; k < 4; ++k) {
    snprintf(cmd, sizeof cmd, "'%s' measure '%s' %s --shunt 1000", DEAP_CLI, path, bad_opts[k]);
    if (k >= 2) snprintf(cmd, sizeof cmd, "'%s' measure '%s' %s", DEAP_CLI, path, bad_opts[k]);
    int st = tu_run(cmd, out, sizeof out);
    if (st != 2) fail_msg("%s: exit %d, expected 2: %s", bad_opts[k], st, out);
  }
  /* the JSON carries the voltage noise and the warnings (none here) */
  snprintf(cmd, sizeof cmd, "'%s' measure '%s' --shunt 1000 --json --draws 20", DEAP_CLI, path);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  if (!strstr(out, "\"voltage_noise_V\"") || !strstr(out, "\"warnings\": \"\""))
    fail_msg("no voltage_noise_V or empty warnings in\n%s", out);
  /* no --shunt for a shunt column: exit 3, nothing on stdout */
  assert_int_equal(run_stdout_to(dir, path, out, sizeof out), 3);
  assert_int_equal(out[0], '\0');
  /* time going backwards: exit 3, the line named, nothing on stdout */
  write_csv(path, &tr, 0, 3000);
  snprintf(cmd, sizeof cmd, "('%s' measure '%s' >/dev/null)", DEAP_CLI, path);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  if (!strstr(out, ":3002:") || !strstr(out, "strictly increasing")) fail_msg("%s", out);
  assert_int_equal(run_stdout_to(dir, path, out, sizeof out), 3);
  assert_int_equal(out[0], '\0');
  trace_free(&tr);
  tu_rmtree(dir);
  free(dir);
}

/* A simulated cycle made a trace: quiet, an RC charge at the capacitance the simulator starts
 * the active phase with, the active samples with I = dQ/dt of the simulated charge, an RC
 * discharge at the end capacitance, quiet; 1 uA noise. measure gets the simulator's capacitances
 * and energy_converted_J back within the stated errors. */
static void test_simulated_cycle(void **state) {
  (void)state;
  deap_material mat = visco();
  deap_scene scene;
  deap_scene_default(&scene);
  enum { NS = 400 };
  deap_sim_sample *smp = calloc(NS, sizeof *smp);
  deap_sim_options so = deap_sim_default_options();
  so.buffer = smp;
  so.buffer_len = NS;
  deap_sim_result sim;
  deap_error err;
  int rc = deap_simulate(&mat, &scene, &so, &sim, &err);
  if (rc) fail_msg("simulate: %s", err.message);
  size_t a = 0, b = 0; /* active samples [a, b) */
  while (a < sim.n_samples && smp[a].phase != 1) ++a;
  b = a;
  while (b < sim.n_samples && smp[b].phase == 1) ++b;
  assert_true(b - a >= 20);
  const double volt = smp[a].voltage_V, tau = 1e-4, dtc = 1e-5, noise = 1e-6;
  const size_t nq = 300, nc = 200, na = b - a, n = 2 * nq + 2 * nc + na + nq;
  trace tr = {.n = n, .t = malloc(n * sizeof(double)), .v = malloc(n * sizeof(double)),
              .i = malloc(n * sizeof(double))};
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  gsl_rng_set(rng, 11);
  double t = 0;
  size_t k = 0;
  for (size_t j = 0; j < nq; ++j, ++k) tr.t[k] = t, tr.v[k] = tr.i[k] = 0, t += dtc;
  for (size_t j = 0; j < nc; ++j, ++k) { /* charge at C(start), the step midway between rows */
    double x = exp(-((double)j + 0.5) * dtc / tau);
    tr.t[k] = t, tr.v[k] = volt * (1 - x), tr.i[k] = smp[a].capacitance_F * volt / tau * x;
    t += dtc;
  }
  double t_a = t - smp[a].time_s;
  for (size_t j = a; j < b; ++j, ++k) {
    size_t lo = j > a ? j - 1 : j, hi = j + 1 < b ? j + 1 : j;
    tr.t[k] = smp[j].time_s + t_a, tr.v[k] = volt;
    tr.i[k] = (smp[hi].charge_C - smp[lo].charge_C) / (smp[hi].time_s - smp[lo].time_s);
  }
  t = tr.t[k - 1] + dtc;
  for (size_t j = 0; j < nc; ++j, ++k) {
    double x = exp(-((double)j + 0.5) * dtc / tau);
    tr.t[k] = t, tr.v[k] = volt * x, tr.i[k] = -smp[b - 1].capacitance_F * volt / tau * x;
    t += dtc;
  }
  for (; k < n; ++k) tr.t[k] = t, tr.v[k] = tr.i[k] = 0, t += dtc;
  for (k = 0; k < n; ++k) tr.i[k] += gsl_ran_gaussian_ziggurat(rng, noise);
  gsl_rng_free(rng);
  deap_measure_result r;
  rc = measure(&tr, &r, &err);
  if (rc) fail_msg("%s", err.message);
  assert_true(r.capacitance_max_F.std_error > 0);
  assert_within(&r.capacitance_max_F, sim.capacitance_max_F, 4, 1e-3 * sim.capacitance_max_F,
                "Cmax vs simulated");
  assert_within(&r.capacitance_min_F, sim.capacitance_min_F, 4, 1e-3 * sim.capacitance_min_F,
                "Cmin vs simulated");
  assert_within(&r.energy_converted_J, sim.energy_converted_J, 4, 2e-3 * sim.energy_converted_J,
                "energy vs simulated");
  print_message("simulated Cmax %.6g F Cmin %.6g F E %.6g J; measured %.6g +- %.2g F, %.6g +- "
                "%.2g F, %.6g +- %.2g J\n", sim.capacitance_max_F, sim.capacitance_min_F,
                sim.energy_converted_J, r.capacitance_max_F.value, r.capacitance_max_F.std_error,
                r.capacitance_min_F.value, r.capacitance_min_F.std_error,
                r.energy_converted_J.value, r.energy_converted_J.std_error);
  trace_free(&tr);
  free(smp);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_paper_numbers), cmocka_unit_test(test_expanding_film_negative_energy),
      cmocka_unit_test(test_leakage),
      cmocka_unit_test(test_noise_uncertainty), cmocka_unit_test(test_bad_traces),
      cmocka_unit_test(test_cli), cmocka_unit_test(test_simulated_cycle),
      cmocka_unit_test(test_several_cycles_each_measured), cmocka_unit_test(test_charge_at_t0),
      cmocka_unit_test(test_nonuniform_sampling), cmocka_unit_test(test_s_curve_charge),
      cmocka_unit_test(test_coverage),
      cmocka_unit_test(test_refusals_and_flags),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
