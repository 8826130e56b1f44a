/* Bench traces: phases, charge, capacitances, converted energy and their noise uncertainty.
 *
 * Phases come from the voltage alone: the powered part of the trace is where V exceeds 2 % of
 * its peak; the active phase is the longest run inside it where V stays within a tolerance of a
 * constant level (running mean) above 20 % of the peak; charge before it, discharge after. The
 * quiet segments are the first 90 % of the rows before the powered part and the last half of
 * the rows after it (the discharge tail settles in between).
 *
 * Current channel: offset = mean current of each quiet segment, drift = the straight line
 * between them (at their mean times), subtracted from every row. Charge Q(t) = trapezoidal
 * integral of the corrected current. Leakage is taken as ohmic, I_leak = G V: the charge not
 * returned at the end of the cycle gives G = Q(end) / int V dt, and the film charge is
 * q(t) = Q(t) - G int_0^t V dt. Then C = q / V_active at the start and end of the active phase,
 * E_cv = 1/2 (C_start - C_end) V^2 (the paper's equation 2, signed: negative for a film that
 * expands under voltage), E_cq = 1/2 Q^2 (1/C_end - 1/C_start) with Q = C_start V, and
 * E_int = -int V I dt over the whole trace.
 *
 * Uncertainty: the current noise sigma is the standard deviation of the quiet segments about
 * their means; a seeded Monte Carlo adds white Gaussian noise of that sigma to every current
 * sample, redoes the offset, drift and integrals, and takes the standard deviation of each
 * result. Correlated noise (hum, 1/f) would make these errors too small. */
#include "record_internal.h" /* first: defines _GNU_SOURCE; deap__note_add */
#include "deapfit/measure.h"
#include "deapfit/record.h"
#include "internal.h"

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define POWERED_FRACTION 0.02 /* of the peak voltage: the film is charged above it */
#define ACTIVE_LEVEL 0.2      /* an active phase sits above this fraction of the peak */
#define PLATEAU_REL_TOL 1e-3  /* of the peak voltage: plateau tolerance floor */
#define PLATEAU_NOISE_K 5.0   /* plateau tolerance in voltage noise sigmas */
#define MIN_ACTIVE_ROWS 10
#define MIN_QUIET_ROWS 8
#define SIGNAL_K 10.0         /* a current pulse stands this many noise sigmas out */
#define SATURATION_RUN 5      /* rows flat at a channel's extreme that count as clipping */

deap_measure_options deap_measure_default_options(void) {
  return (deap_measure_options){.shunt_ohm = 0, .columns = NULL, .mc_draws = 200, .seed = 1};
}

/* A trace in SI units. */
typedef struct trace {
  const char *label;
  size_t n;
  const double *t, *v, *i;
  const long *line; /* NULL: row k is line k + 1 */
} trace;

static long line_of(const trace *tr, size_t k) { return tr->line ? tr->line[k] : (long)k + 1; }

/* The phases found from the voltage. */
typedef struct phases {
  size_t head_end, tail_start;   /* quiet: [0, head_end) and [tail_start, n) */
  size_t first, last;            /* powered: [first, last] */
  size_t a0, a1;                 /* active: [a0, a1] */
  double v_active, v_peak;
} phases;

/* Results of one pass of the estimator. */
enum { R_CS, R_CE, R_CMAX, R_CMIN, R_Q0, R_DQ, R_ECV, R_ECQ, R_EINT, R_G, R_ILEAK, R_N };

static void mean_sd(const double *x, size_t from, size_t to, double *mean, double *sd) {
  double m = 0, s = 0;
  for (size_t k = from; k < to; ++k) m += x[k];
  m /= (double)(to - from);
  for (size_t k = from; k < to; ++k) s += (x[k] - m) * (x[k] - m);
  *mean = m;
  if (sd) *sd = to - from > 1 ? sqrt(s / (double)(to - from - 1)) : 0;
}

/* Longest run in [first, last] where v stays within tol of the run's running mean, at a level
 * above ACTIVE_LEVEL of the peak. Returns 0 if none has MIN_ACTIVE_ROWS rows and 1 % of the
 * rows in [first, last] (a smooth voltage peak is locally flat for a few rows). */
static int find_plateau(const double *v, size_t first, size_t last, double tol, double floor_v,
                        size_t *a0, size_t *a1) {
  size_t best0 = 0, best1 = 0, bestlen = 0;
  size_t k = first;
  while (k <= last) {
    size_t s = k;
    double sum = v[k];
    size_t j = k + 1;
    while (j <= last && fabs(v[j] - sum / (double)(j - s)) <= tol) sum += v[j++];
    size_t len = j - s;
    if (sum / (double)len > floor_v && len > bestlen) best0 = s, best1 = j - 1, bestlen = len;
    k = j;
  }
  if (bestlen < MIN_ACTIVE_ROWS || bestlen < (last - first + 1) / 100) return 0;
  *a0 = best0;
  *a1 = best1;
  return 1;
}

static int find_phases(const trace *tr, phases *ph, deap_error *err) {
  size_t n = tr->n;
  const double *v = tr->v;
  double peak = -INFINITY;
  for (size_t k = 0; k < n; ++k)
    if (v[k] > peak) peak = v[k];
  if (!(peak > 0))
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, 0), 0, "voltage",
                     "the voltage never rises above 0 V (peak %.6g V); expected a positive "
                     "poling voltage across the active area", peak);
  size_t first = n, last = 0;
  for (size_t k = 0; k < n; ++k)
    if (v[k] > POWERED_FRACTION * peak) {
      if (first == n) first = k;
      last = k;
    }
  ph->v_peak = peak;
  ph->first = first;
  ph->last = last;
  ph->head_end = (size_t)(0.9 * (double)first);
  ph->tail_start = last + 1 + (n - last - 1) / 2;
  if (ph->head_end < MIN_QUIET_ROWS || n - ph->tail_start < MIN_QUIET_ROWS) {
    int before = ph->head_end < MIN_QUIET_ROWS;
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, before ? first : last), 0, "voltage",
                     "no quiet segment %s (the voltage is above 2 %% of its %.6g V peak from "
                     "this line %s); expected the trace to %s with the film discharged for "
                     "at least %d rows, to measure the current offset",
                     before ? "before the charge" : "after the discharge", peak,
                     before ? "on" : "back", before ? "start" : "end", 2 * MIN_QUIET_ROWS);
  }
  double vm, vsd;
  mean_sd(v, 0, ph->head_end, &vm, &vsd);
  double tol = fmax(PLATEAU_NOISE_K * vsd, PLATEAU_REL_TOL * peak);
  if (!find_plateau(v, first, last, tol, ACTIVE_LEVEL * peak, &ph->a0, &ph->a1))
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, first), 0, "voltage",
                     "no active phase found between lines %ld and %ld: expected at least %d "
                     "rows (and 1 %% of the charged rows) where the voltage stays within %.3g V of a constant level above "
                     "%.0f %% of its %.6g V peak",
                     line_of(tr, first), line_of(tr, last), MIN_ACTIVE_ROWS, tol,
                     100 * ACTIVE_LEVEL, peak);
  /* The run starts while the charge still creeps up to the level (and may end on the first
   * sample of the discharge): the level is the mean of the run's second half, and its ends move
   * in to where V is at that level within half a noise sigma (or 1e-4 of the peak): C = q / V
   * is biased by the creep left at the start (a noisy sample is that close to its mean 38 % of
   * the time, so the start moves a few rows past the end of the creep). */
  double level, close = fmax(0.5 * vsd, 1e-4 * peak);
  mean_sd(v, ph->a0 + (ph->a1 - ph->a0) / 2, ph->a1 + 1, &level, NULL);
  while (ph->a0 < ph->a1 && fabs(v[ph->a0] - level) > close) ++ph->a0;
  while (ph->a1 > ph->a0 && fabs(v[ph->a1] - level) > close) --ph->a1;
  if (ph->a1 - ph->a0 + 1 < MIN_ACTIVE_ROWS)
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, ph->a0), 0, "voltage",
                     "no active phase found: the voltage plateau holds its level within %.3g V "
                     "for fewer than %d rows", close, MIN_ACTIVE_ROWS);
  mean_sd(v, ph->a0, ph->a1 + 1, &ph->v_active, NULL);
  return 0;
}

/* A channel clipped at a rail: SATURATION_RUN or more consecutive rows exactly at its maximum
 * or minimum. Only a channel that shows noise in the quiet segment is checked (a noise-free
 * channel, e.g. a simulated one, is flat on its plateau by construction). */
static int check_saturation(const trace *tr, const double *x, const char *what, const char *unit,
                            size_t head_end, deap_error *err) {
  double m, sd;
  mean_sd(x, 0, head_end, &m, &sd);
  if (!(sd > 0)) return 0;
  double hi = -INFINITY, lo = INFINITY;
  for (size_t k = 0; k < tr->n; ++k) hi = fmax(hi, x[k]), lo = fmin(lo, x[k]);
  for (size_t k = 0; k < tr->n;) {
    size_t j = k;
    if (x[k] == hi || x[k] == lo)
      while (j < tr->n && x[j] == x[k]) ++j;
    if (j - k >= SATURATION_RUN)
      return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, k), 0, what,
                       "the %s channel is flat at %.6g %s for %zu rows (lines %ld to %ld), its "
                       "%s: a saturated (clipped) channel; expected a signal within the "
                       "recorder's range", what, x[k], unit, j - k, line_of(tr, k),
                       line_of(tr, j - 1), x[k] == hi ? "maximum" : "minimum");
    k = j > k ? j : k + 1;
  }
  return 0;
}

/* One pass: offset and drift from the quiet segments, integrals, capacitances and energies of
 * the current cur into r[R_N]; ic is scratch for n values. */
static void estimate(const trace *tr, const phases *ph, const double *cur, double *ic,
                     double r[R_N], double offsets[3]) {
  size_t n = tr->n;
  const double *t = tr->t, *v = tr->v;
  double i_pre, i_post, t_pre, t_post;
  mean_sd(cur, 0, ph->head_end, &i_pre, NULL);
  mean_sd(t, 0, ph->head_end, &t_pre, NULL);
  mean_sd(cur, ph->tail_start, n, &i_post, NULL);
  mean_sd(t, ph->tail_start, n, &t_post, NULL);
  double slope = (i_post - i_pre) / (t_post - t_pre);
  for (size_t k = 0; k < n; ++k) ic[k] = cur[k] - (i_pre + slope * (t[k] - t_pre));
  if (offsets) offsets[0] = i_pre, offsets[1] = i_post, offsets[2] = slope;
  double q = 0, w = 0, e = 0, q_a0 = 0, q_a1 = 0, w_a0 = 0, w_a1 = 0;
  for (size_t k = 1; k < n; ++k) {
    double dt = t[k] - t[k - 1];
    q += 0.5 * (ic[k] + ic[k - 1]) * dt;
    w += 0.5 * (v[k] + v[k - 1]) * dt;
    e += 0.5 * (v[k] * ic[k] + v[k - 1] * ic[k - 1]) * dt;
    if (k == ph->a0) q_a0 = q, w_a0 = w;
    if (k == ph->a1) q_a1 = q, w_a1 = w;
  }
  double g = w > 0 ? q / w : 0;
  double va = ph->v_active;
  double q0 = q_a0 - g * w_a0, q1 = q_a1 - g * w_a1;
  r[R_CS] = q0 / va;
  r[R_CE] = q1 / va;
  r[R_CMAX] = fmax(r[R_CS], r[R_CE]);
  r[R_CMIN] = fmin(r[R_CS], r[R_CE]);
  r[R_Q0] = q0;
  r[R_DQ] = q0 - q1;
  /* signed as simulate's energy_converted_J: positive when the capacitance falls at constant
   * voltage (the film contracts and returns charge to the source), negative when it expands */
  r[R_ECV] = 0.5 * (r[R_CS] - r[R_CE]) * va * va;
  double qc = r[R_CS] * va;
  r[R_ECQ] = 0.5 * qc * qc * (1 / r[R_CE] - 1 / r[R_CS]);
  r[R_EINT] = -e;
  r[R_G] = g;
  r[R_ILEAK] = g * va;
}

/* The current carries a charging pulse: its corrected peak over the powered part stands out
 * of the noise, and the film charge at the start of the active phase is positive. */
static int check_signal(const trace *tr, const phases *ph, const double *ic, double sigma,
                        double q0, deap_error *err) {
  double peak = 0;
  size_t at = ph->first;
  for (size_t k = ph->first; k <= ph->last; ++k)
    if (fabs(ic[k]) > peak) peak = fabs(ic[k]), at = k;
  if (!(peak > SIGNAL_K * sigma) || peak == 0)
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, ph->first), 0, "current",
                     "the current channel carries no signal: its largest offset-corrected value "
                     "while the film is charged, %.3g A on line %ld, is within %.0f times the "
                     "%.3g A noise of the quiet segments; expected the charging and discharging "
                     "current pulses", peak, line_of(tr, at), SIGNAL_K, sigma);
  if (!(q0 > 0))
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, ph->a0), 0, "current",
                     "the film charge at the start of the active phase is %.6g C, not positive: "
                     "expected the current positive into the film while it charges (is the "
                     "channel's sign inverted?)", q0);
  return 0;
}

static deap_estimate make_estimate(double value, double sd) {
  return (deap_estimate){.value = value, .std_error = sd,
                         .ci95 = {value - 1.96 * sd, value + 1.96 * sd}};
}

/* Monte Carlo standard deviations sd[R_N] of the estimator under white current noise sigma. */
static int monte_carlo(const trace *tr, const phases *ph, double sigma, int draws,
                       unsigned long seed, double sd[R_N], deap_error *err) {
  for (int q = 0; q < R_N; ++q) sd[q] = 0;
  if (draws < 2 || !(sigma > 0)) return 0;
  size_t n = tr->n;
  double *noisy = malloc(n * sizeof *noisy), *ic = malloc(n * sizeof *ic);
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  if (!noisy || !ic || !rng) {
    free(noisy), free(ic), gsl_rng_free(rng);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory for the Monte Carlo");
  }
  gsl_rng_set(rng, seed);
  double sum[R_N] = {0}, sum2[R_N] = {0};
  for (int d = 0; d < draws; ++d) {
    for (size_t k = 0; k < n; ++k) noisy[k] = tr->i[k] + gsl_ran_gaussian_ziggurat(rng, sigma);
    double r[R_N];
    estimate(tr, ph, noisy, ic, r, NULL);
    for (int q = 0; q < R_N; ++q) sum[q] += r[q], sum2[q] += r[q] * r[q];
  }
  for (int q = 0; q < R_N; ++q) {
    double m = sum[q] / draws, var = (sum2[q] - draws * m * m) / (draws - 1);
    sd[q] = var > 0 ? sqrt(var) : 0;
  }
  free(noisy), free(ic), gsl_rng_free(rng);
  return 0;
}

/* The pooled standard deviation of the current in the two quiet segments about their means. */
static double quiet_noise(const trace *tr, const phases *ph) {
  double m1, s1, m2, s2;
  size_t n1 = ph->head_end, n2 = tr->n - ph->tail_start;
  mean_sd(tr->i, 0, n1, &m1, &s1);
  mean_sd(tr->i, ph->tail_start, tr->n, &m2, &s2);
  return sqrt(((double)(n1 - 1) * s1 * s1 + (double)(n2 - 1) * s2 * s2) / (double)(n1 + n2 - 2));
}

static void fill_result(const trace *tr, const phases *ph, const double r[R_N],
                        const double sd[R_N], const double off[3], double sigma,
                        deap_measure_result *out) {
  out->n = tr->n;
  out->charge_start = ph->first;
  out->active_start = ph->a0;
  out->active_end = ph->a1;
  out->discharge_end = ph->last;
  out->active_start_line = line_of(tr, ph->a0);
  out->active_end_line = line_of(tr, ph->a1);
  out->active_start_s = tr->t[ph->a0];
  out->active_end_s = tr->t[ph->a1];
  out->voltage_active_V = ph->v_active;
  out->voltage_peak_V = ph->v_peak;
  out->current_offset_A[0] = off[0];
  out->current_offset_A[1] = off[1];
  out->current_drift_A_per_s = off[2];
  out->current_noise_A = sigma;
  out->quiet_rows[0] = ph->head_end;
  out->quiet_rows[1] = tr->n - ph->tail_start;
  deap_estimate *dst[R_N] = {&out->capacitance_start_F, &out->capacitance_end_F,
                             &out->capacitance_max_F, &out->capacitance_min_F,
                             &out->charge_start_C, &out->charge_moved_C,
                             &out->energy_converted_J, &out->energy_constant_charge_J,
                             &out->energy_integrated_J, &out->leakage_conductance_S,
                             &out->leakage_current_A};
  for (int q = 0; q < R_N; ++q) *dst[q] = make_estimate(r[q], sd[q]);
}

static int measure_trace(const trace *tr, const deap_measure_options *o, deap_measure_result *out,
                         deap_error *err) {
  phases ph;
  int rc = find_phases(tr, &ph, err);
  if (!rc) rc = check_saturation(tr, tr->v, "voltage", "V", ph.head_end, err);
  if (!rc) rc = check_saturation(tr, tr->i, "current", "A", ph.head_end, err);
  if (rc) return rc;
  double *ic = malloc(tr->n * sizeof *ic);
  if (!ic) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  double r[R_N], off[3], sd[R_N];
  estimate(tr, &ph, tr->i, ic, r, off);
  double sigma = quiet_noise(tr, &ph);
  rc = check_signal(tr, &ph, ic, sigma, r[R_Q0], err);
  free(ic);
  if (!rc) rc = monte_carlo(tr, &ph, sigma, o->mc_draws, o->seed, sd, err);
  if (rc) return rc;
  fill_result(tr, &ph, r, sd, off, sigma, out);
  out->mc_draws = sigma > 0 ? o->mc_draws : 0;
  deap__note_add(out->notes, sizeof out->notes,
                 "current offset %.4g A before the charge, %.4g A after the discharge, linear "
                 "drift between; noise %.3g A (%zu + %zu quiet rows)",
                 off[0], off[1], sigma, out->quiet_rows[0], out->quiet_rows[1]);
  return 0;
}

static int check_options(const char *label, const deap_measure_options *o, deap_error *err) {
  if (o->mc_draws < 0 || o->mc_draws > 100000)
    return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "%d Monte Carlo draws: expected 0 to 100000", o->mc_draws);
  if (!(o->shunt_ohm >= 0) || !isfinite(o->shunt_ohm))
    return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "shunt resistance %g ohm: expected > 0 (or 0 = a current column)",
                     o->shunt_ohm);
  return 0;
}

int deap_measure_arrays(const char *label, size_t n, const double *time_s,
                        const double *voltage_V, const double *current_A,
                        const deap_measure_options *opt, deap_measure_result *out,
                        deap_error *err) {
  if (err) deap_error_clear(err);
  deap_measure_options o = opt ? *opt : deap_measure_default_options();
  if (!out || !time_s || !voltage_V || !current_A)
    return DEAP_FAIL(err, DEAP_EINVAL, "deap_measure_arrays: NULL argument");
  memset(out, 0, sizeof *out);
  int rc = check_options(label, &o, err);
  if (rc) return rc;
  if (o.shunt_ohm > 0)
    return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "arrays carry the current: shunt_ohm must be 0");
  /* the reader's row checks (finite values, time strictly increasing) on the arrays */
  deap_record *rec = NULL;
  rc = deap_record_from_arrays(label, DEAP_TEST_TRACE, DEAP_MODE_EQUIBIAXIAL, n, time_s,
                               voltage_V, current_A, &rec, err);
  if (rc) return rc;
  trace tr = {.label = label, .n = n, .t = time_s, .v = voltage_V, .i = current_A, .line = NULL};
  rc = measure_trace(&tr, &o, out, err);
  deap_record_free(rec);
  return rc;
}

int deap_measure_read(const char *path, const deap_measure_options *opt,
                      deap_measure_result *out, deap_error *err) {
  if (err) deap_error_clear(err);
  deap_measure_options o = opt ? *opt : deap_measure_default_options();
  if (!out || !path) return DEAP_FAIL(err, DEAP_EINVAL, "deap_measure_read: NULL argument");
  memset(out, 0, sizeof *out);
  int rc = check_options(path, &o, err);
  if (rc) return rc;
  deap_read_options ro = deap_read_default_options();
  ro.kind = DEAP_TEST_TRACE;
  ro.shunt_ohm = o.shunt_ohm;
  ro.columns = o.columns;
  deap_record *rec = NULL;
  rc = deap_record_read(path, &ro, &rec, err);
  if (rc) return rc;
  trace tr = {.label = path, .n = rec->n, .t = rec->time, .v = rec->stretch, .i = rec->stress,
              .line = rec->line};
  rc = measure_trace(&tr, &o, out, err);
  if (!rc && rec->notes[0]) deap__note_add(out->notes, sizeof out->notes, "%s", rec->notes);
  deap_record_free(rec);
  return rc;
}
