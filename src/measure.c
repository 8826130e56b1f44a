/* Bench traces: phases, charge, capacitances, converted energy and their noise uncertainty.
 *
 * Phases come from the voltage alone: the powered part of the trace is where V exceeds 2 % of
 * its peak (and 6 robust sigmas of the resting voltage); a charge after a rest of 8 rows or
 * more starts another cycle: the trace is split midway through each rest and every part
 * measured alone (at most DEAP_MEASURE_MAX_CYCLES). The active phase is the longest run inside the powered part where V
 * stays within a tolerance of a constant level (running mean) above 20 % of the peak, holding
 * 20 % of the powered rows at least; charge before it, discharge after. The quiet segments are
 * the first 90 % of the rows before the powered part (ending before the current moves) and the
 * last half of the rows after it (the discharge tail settles in between), each checked for rest (voltage near 0 within its
 * noise, no current pulse); without a quiet head the tail alone gives the offset.
 *
 * Current channel: offset = mean current of each quiet segment, drift = the straight line
 * between them (at their mean times), subtracted from every row. The current steps where the
 * charge and the discharge start, somewhere inside a sample interval: the trapezoid rule there
 * errs by up to half the step times the interval, so those two intervals are not integrated.
 * The charge transient is fitted as a capacitor, Q(t) - Q(first) = C_start V(t) - q(first)
 * over its rows (Deming's correction for the voltage noise), the discharge transient likewise
 * (C_end); the charge elsewhere is the Hermite-corrected trapezoid rule on the rows' own times.
 * Leakage is taken as ohmic, I_leak = G V, with G from the film charge's continuity at the
 * discharge step (taken midway through its interval). Then E_cv = 1/2 (C_start - C_end) V^2
 * (the paper's equation 2, signed: negative for a film that expands under voltage),
 * E_cq = 1/2 Q^2 (1/C_end - 1/C_start) with Q = C_start V, and E_int = -int V I dt over the
 * whole trace (the two step intervals bridged by the capacitor).
 *
 * Uncertainty: the current and voltage noise sigmas are the standard deviations of the quiet
 * segments about their means, floored at each channel's quantisation (step / sqrt 12); a seeded
 * Monte Carlo adds white Gaussian noise of those sigmas to every sample, redoes the offset,
 * drift, fits and integrals on the same phases, and takes the standard deviation of each
 * result; where the discharge step falls in its interval adds a uniform term to G; a current
 * quantised more coarsely than its noise adds the effect of an offset of step / sqrt 12 on the
 * quiet segments' level and on the active phase's current. Correlated noise (hum, 1/f) would make these errors too small. */
#include "record_internal.h" /* first: defines _GNU_SOURCE; deap__note_add */
#include "deapfit/measure.h"
#include "deapfit/record.h"
#include "internal.h"
#include "measure_internal.h"

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdint.h>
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
#define PLATEAU_SHARE 0.2     /* an active phase holds this share of the charged rows at least */
#define QUIET_V_K 5.0         /* a quiet voltage's mean lies within this many standard errors */
#define QUIET_I_K 8.0         /* a quiet current stays within this many robust sigmas */
#define GLITCH_K 20.0         /* a one-row current spike this many noise sigmas out: a glitch */
#define RESOLVED_K 20.0       /* a current is resolved where it stands this many sigmas out */
#define SHUNT_MIN_OHM 1e-6    /* a current shunt's plausible range, ohm */
#define SHUNT_MAX_OHM 1e12

deap_measure_options deap_measure_default_options(void) {
  return (deap_measure_options){.shunt_ohm = 0, .columns = NULL, .mc_draws = 200, .seed = 1};
}

/* A trace in SI units. */
typedef struct trace {
  const char *label;
  size_t n;
  const double *t, *v, *i;
  const long *line; /* NULL: row k is line line0 + k + 1 */
  long line0;
} trace;

static long line_of(const trace *tr, size_t k) {
  return tr->line ? tr->line[k] : tr->line0 + (long)k + 1;
}

/* The phases found from the voltage. */
typedef struct phases {
  size_t head_end, tail_start;   /* quiet: [0, head_end) (0: none used) and [tail_start, n) */
  size_t first, last;            /* powered: [first, last] */
  size_t a0, a1;                 /* active: [a0, a1] */
  size_t p, d0, d1;              /* discharge step between rows p and d0 = p + 1; discharge
                                    transient fitted over [d0, d1] */
  double v_active, v_peak;
  double v_noise;                /* voltage noise sigma of the quiet segments, V */
  double i_noise;                /* current noise sigma (floored at the resolution), A */
  unsigned char *resolved;       /* 2 n: per interval, current and V I resolved by the
                                    sampling (integrate) */
} phases;

/* Results of one pass of the estimator. */
enum { R_CS, R_CE, R_CMAX, R_CMIN, R_Q0, R_DQ, R_ECV, R_ECQ, R_EINT, R_G, R_ILEAK, R_CHV, R_CPS,
       R_ESTEP, R_EPLAT, R_N };


/* The pooled standard deviation of x in the quiet segments about their means. */
static double pooled_sd(const double *x, const phases *ph, size_t n) {
  double m1, s1 = 0, m2, s2;
  size_t n1 = ph->head_end, n2 = n - ph->tail_start;
  if (n1 > 1) deap__trace_mean_sd(x, 0, n1, &m1, &s1);
  deap__trace_mean_sd(x, ph->tail_start, n, &m2, &s2);
  double dof = (double)(n1 > 1 ? n1 - 1 : 0) + (double)(n2 - 1);
  return sqrt(((n1 > 1 ? (double)(n1 - 1) * s1 * s1 : 0) + (double)(n2 - 1) * s2 * s2) / dof);
}

/* Longest run in [first, last] where v stays within tol of the run's running mean, at a level
 * above ACTIVE_LEVEL of the peak. Returns 0 if none has MIN_ACTIVE_ROWS rows and
 * PLATEAU_SHARE of the rows in [first, last] (a smooth voltage peak is locally flat for a
 * few rows: that is not an active phase). */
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
  if (bestlen < MIN_ACTIVE_ROWS || (double)bestlen < PLATEAU_SHARE * (double)(last - first + 1))
    return 0;
  *a0 = best0;
  *a1 = best1;
  return 1;
}

/* A quiet segment [from, to): the voltage at rest (its mean within QUIET_V_K sigma of 0, or
 * 1e-3 of the peak) and no current pulse (no row further than QUIET_I_K robust sigmas from
 * the median). Returns 0, or the row of the first offence + 1 into *bad. */
static int quiet_ok(const trace *tr, size_t from, size_t to, double peak, double res_i,
                    size_t *bad, double *scratch) {
  double vm, vsd;
  deap__trace_mean_sd(tr->v, from, to, &vm, &vsd);
  if (fabs(vm) > fmax(QUIET_V_K * vsd / sqrt((double)(to - from)) + 3 * vsd, 1e-3 * peak)) {
    size_t k = from;
    while (k + 1 < to && fabs(tr->v[k]) <= fabs(vm)) ++k;
    *bad = k;
    return 0;
  }
  size_t m = to - from;
  for (size_t k = 0; k < m; ++k) scratch[k] = tr->i[from + k];
  qsort(scratch, m, sizeof *scratch, deap__trace_cmp);
  double med = scratch[m / 2];
  for (size_t k = 0; k < m; ++k) scratch[k] = fabs(tr->i[from + k] - med);
  qsort(scratch, m, sizeof *scratch, deap__trace_cmp);
  double rob = fmax(1.4826 * scratch[m / 2], res_i);
  for (size_t k = from; k < to; ++k)
    if (fabs(tr->i[k] - med) > QUIET_I_K * rob) {
      *bad = k;
      return 0;
    }
  return 1;
}

/* Powered runs (V above POWERED_FRACTION of the peak) separated by at least MIN_QUIET_ROWS rows
 * below it: each is one cycle. Returns their count, the first row of the first MAX_LISTED in
 * starts. */
#define MAX_LISTED (DEAP_MEASURE_MAX_CYCLES + 1)
static size_t count_cycles(const double *v, size_t n, double peak, double powered,
                           size_t starts[MAX_LISTED]) {
  size_t cycles = 0, below = 0;
  int rested = 1;
  for (size_t k = 0; k < n; ++k) {
    below = v[k] < powered ? below + 1 : 0;
    if (below >= MIN_QUIET_ROWS) rested = 1;
    if (v[k] > ACTIVE_LEVEL * peak && rested) {
      if (cycles < MAX_LISTED) starts[cycles] = k;
      ++cycles, rested = 0;
    }
  }
  return cycles;
}

/* The voltage noise at rest, for the powered threshold: the robust sigma (1.4826 MAD) of the
 * first and last 5 % of the rows (at least MIN_QUIET_ROWS each). */
static double rest_noise(const double *v, size_t n, double *scratch);

static double rest_noise(const double *v, size_t n, double *scratch) {
  size_t m = n / 20 > MIN_QUIET_ROWS ? n / 20 : MIN_QUIET_ROWS;
  if (2 * m > n) return 0;
  /* the smaller of the two ends: one of them may be charged */
  return fmin(deap__trace_robust_sd(v, m, scratch), deap__trace_robust_sd(v + n - m, m, scratch));
}

/* The quiet head: the first 90 % of the rows before the powered row first, ending two rows
 * before the current leaves the band of the head's first half by QUIET_I_K robust sigmas (a
 * slow charge moves the current long before the voltage reaches 2 % of its peak). */
static size_t head_end(const trace *tr, size_t first, double res_i, double *scratch) {
  const double *i = tr->i;
  const size_t end = (size_t)(0.9 * (double)first), half = end / 2;
  if (half < MIN_QUIET_ROWS) return end;
  for (size_t k = 0; k < half; ++k) scratch[k] = i[k];
  qsort(scratch, half, sizeof *scratch, deap__trace_cmp);
  const double med = scratch[half / 2];
  const double rob = fmax(deap__trace_robust_sd(i, half, scratch), res_i);
  for (size_t k = half; k < end; ++k)
    if (fabs(i[k] - med) > QUIET_I_K * rob) return k > 2 ? k - 2 : 0;
  return end;
}

static int find_phases(const trace *tr, phases *ph, char *notes, size_t notes_n,
                       deap_error *err) {
  size_t n = tr->n;
  const double *v = tr->v;
  double peak = -INFINITY;
  for (size_t k = 0; k < n; ++k)
    if (v[k] > peak) peak = v[k];
  if (!(peak > 0))
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, 0), 0, "voltage",
                     "the voltage never rises above 0 V (peak %.6g V); expected a positive "
                     "poling voltage across the active area", peak);
  double *scratch = malloc(n * sizeof *scratch);
  if (!scratch) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  /* powered: above 2 % of the peak and clear of the resting voltage's noise */
  const double powered = fmax(POWERED_FRACTION * peak, 6 * rest_noise(v, n, scratch));
  size_t starts[MAX_LISTED], cycles = count_cycles(v, n, peak, powered, starts);
  if (cycles > 1) free(scratch);
  if (cycles > 1) /* more than DEAP_MEASURE_MAX_CYCLES: measure_trace splits the others */
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, starts[1]), 0, "voltage",
                     "%s%zu cycles in one trace (charges starting on lines %ld, %ld, ...): "
                     "expected at most %d; cut the trace and measure the parts",
                     cycles >= MAX_LISTED ? "over " : "", cycles >= MAX_LISTED ? cycles - 1 :
                     cycles, line_of(tr, starts[0]), line_of(tr, starts[1]),
                     DEAP_MEASURE_MAX_CYCLES);
  size_t first = n, last = 0;
  for (size_t k = 0; k < n; ++k)
    if (v[k] > powered) {
      if (first == n) first = k;
      last = k;
    }
  ph->v_peak = peak;
  ph->first = first;
  ph->last = last;
  double res_i = deap__trace_resolution(tr->i, n);
  ph->head_end = head_end(tr, first, res_i, scratch);
  ph->tail_start = last + 1 + (n - last - 1) / 2;
  size_t bad = 0;
  int tail_ok = n - ph->tail_start >= MIN_QUIET_ROWS &&
                quiet_ok(tr, ph->tail_start, n, peak, res_i, &bad, scratch);
  size_t bad_tail = bad;
  int head_ok = ph->head_end >= MIN_QUIET_ROWS &&
                quiet_ok(tr, 0, ph->head_end, peak, res_i, &bad, scratch);
  free(scratch);
  if (n - ph->tail_start < MIN_QUIET_ROWS)
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, last), 0, "voltage",
                     "no quiet segment after the discharge (the voltage is above 2 %% of its "
                     "%.6g V peak until this line); expected the trace to end with the film "
                     "discharged for at least %d rows, to measure the current offset", peak,
                     2 * MIN_QUIET_ROWS);
  if (!tail_ok)
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, bad_tail), 0, NULL,
                     "the segment after the discharge (lines %ld to %ld) is not quiet: a current "
                     "pulse or a voltage off 0 on this line; expected the film at rest there "
                     "(voltage near 0 within its noise, no current pulse), to measure the "
                     "current offset", line_of(tr, ph->tail_start), line_of(tr, n - 1));
  if (!head_ok) {
    if (ph->head_end >= MIN_QUIET_ROWS)
      deap__note_add(notes, notes_n, "the rows before the charge (lines %ld to %ld) are not quiet "
                     "(line %ld): current offset from the segment after the discharge only, no "
                     "drift", line_of(tr, 0), line_of(tr, ph->head_end - 1), line_of(tr, bad));
    else
      deap__note_add(notes, notes_n, "no quiet segment before the charge (it starts on line %ld): "
                     "current offset from the segment after the discharge only, no drift",
                     line_of(tr, first));
    ph->head_end = 0;
  }
  ph->v_noise = pooled_sd(v, ph, n);
  double vsd = ph->v_noise;
  double tol = fmax(PLATEAU_NOISE_K * vsd, PLATEAU_REL_TOL * peak);
  if (!find_plateau(v, first, last, tol, ACTIVE_LEVEL * peak, &ph->a0, &ph->a1))
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, first), 0, "voltage",
                     "no active phase found between lines %ld and %ld: expected at least %d "
                     "rows (and %.0f %% of the charged rows) where the voltage stays within "
                     "%.3g V of a constant level above %.0f %% of its %.6g V peak",
                     line_of(tr, first), line_of(tr, last), MIN_ACTIVE_ROWS,
                     100 * PLATEAU_SHARE, tol, 100 * ACTIVE_LEVEL, peak);
  /* The run starts while the charge still creeps up to the level (and may end on the first
   * sample of the discharge): the level is the mean of the run's second half, and its ends move
   * in to where V is at that level within half a noise sigma (or 1e-4 of the peak). */
  double level, close = fmax(0.5 * vsd, 1e-4 * peak);
  deap__trace_mean_sd(v, ph->a0 + (ph->a1 - ph->a0) / 2, ph->a1 + 1, &level, NULL);
  while (ph->a0 < ph->a1 && fabs(v[ph->a0] - level) > close) ++ph->a0;
  while (ph->a1 > ph->a0 && fabs(v[ph->a1] - level) > close) --ph->a1;
  if (ph->a1 - ph->a0 + 1 < MIN_ACTIVE_ROWS)
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, ph->a0), 0, "voltage",
                     "no active phase found: the voltage plateau holds its level within %.3g V "
                     "for fewer than %d rows", close, MIN_ACTIVE_ROWS);
  deap__trace_mean_sd(v, ph->a0, ph->a1 + 1, &ph->v_active, NULL);
  /* the discharge step: after the last row still at the level (within the plateau tolerance) */
  ph->p = ph->a1;
  while (ph->p + 1 < n && v[ph->p + 1] >= level - tol) ++ph->p;
  /* a sample on the step itself reads the level with the discharge current: the step lies
   * before it (the current jumps by over 10 times its last changes and a tenth of the largest
   * current pulse, which noise never does) */
  if (ph->p >= ph->a0 + 3) {
    const double *i = tr->i;
    size_t q = ph->p;
    double before = fmax(fabs(i[q - 1] - i[q - 2]), fabs(i[q - 2] - i[q - 3])), pulse = 0;
    for (size_t k = first; k <= last; ++k) pulse = fmax(pulse, fabs(i[k]));
    if (fabs(i[q] - i[q - 1]) > fmax(10 * before, 0.1 * pulse)) --ph->p;
  }
  ph->d0 = ph->p + 1;
  size_t span = last + 1 > ph->d0 ? last + 1 - ph->d0 : 1;
  ph->d1 = last + 1 + span;
  if (ph->d1 >= ph->tail_start) ph->d1 = ph->tail_start - 1;
  if (ph->a0 < first + 1 || ph->d1 < ph->d0 + 1 || ph->d0 >= n)
    return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, ph->a0 < first + 1 ? first : last),
                     0, "voltage",
                     "the %s transient has fewer than 2 rows: expected the voltage sampled while "
                     "it %s", ph->a0 < first + 1 ? "charging" : "discharging",
                     ph->a0 < first + 1 ? "rises to the plateau" : "falls from the plateau");
  return 0;
}

/* A channel clipped at a rail: SATURATION_RUN or more consecutive rows exactly at its maximum
 * or minimum, away from the resting level of the quiet segments (a channel flat at rest, e.g.
 * a noise-free 0 V, is not clipped). Only a channel that shows noise in the quiet segment is
 * checked (a noise-free channel, e.g. a simulated one, is flat on its plateau by
 * construction). */
static int check_saturation(const trace *tr, const phases *ph, const double *x, const char *what,
                            const char *unit, double sd, double res, deap_error *err) {
  if (!(sd > 0)) return 0;
  double rest, hi = -INFINITY, lo = INFINITY;
  deap__trace_mean_sd(x, ph->tail_start, tr->n, &rest, NULL);
  for (size_t k = 0; k < tr->n; ++k) hi = fmax(hi, x[k]), lo = fmin(lo, x[k]);
  for (size_t k = 0; k < tr->n;) {
    size_t j = k;
    if ((x[k] == hi || x[k] == lo) && fabs(x[k] - rest) > 6 * sd + res)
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

/* A single-sample current spike: a row further than GLITCH_K noise sigmas from the mean of its
 * neighbours, which agree with each other, while the voltage does not move (a charge pulse
 * moves the voltage; a simulated step's ramp row is such a pulse). */
static int check_glitch(const trace *tr, const phases *ph, double sigma_i, deap_error *err) {
  const double *v = tr->v, *i = tr->i;
  double vmove = fmax(10 * ph->v_noise, 1e-3 * ph->v_peak);
  for (size_t k = 1; k + 1 < tr->n; ++k) {
    double d = i[k] - 0.5 * (i[k - 1] + i[k + 1]);
    if (fabs(d) > GLITCH_K * sigma_i && fabs(d) > 4 * fabs(i[k + 1] - i[k - 1]) &&
        fabs(v[k + 1] - v[k - 1]) < vmove && fabs(v[k] - 0.5 * (v[k - 1] + v[k + 1])) < vmove)
      return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, k), 0, "current",
                       "a single-sample current spike of %.4g A (its neighbours %.4g A and %.4g A, "
                       "the voltage steady at %.6g V): a glitch, %.0f times the %.3g A noise; "
                       "expected a current that moves with the voltage (repair or drop the row)",
                       i[k], i[k - 1], i[k + 1], v[k], fabs(d) / sigma_i, sigma_i);
  }
  return 0;
}

/* One pass on the channels v, cur: offset and drift from the quiet segments, the charge and
 * discharge transients fitted as a capacitor, the leakage from the charge balance, and the
 * capacitances and energies into r[R_N]; sv2 the voltage noise variance the pass sees;
 * work is scratch for 6 n values (the corrected current first); offsets gets the current's offset and drift. The leakage's
 * sampling term (where the discharge step falls in its interval) into *g_sampling. */
static void estimate(const trace *tr, const phases *ph, const double *v, const double *cur,
                     double sv2, double *work, double r[R_N], double offsets[3],
                     double *g_sampling) {
  size_t n = tr->n;
  const double *t = tr->t;
  double *ic = work, *Q = work + n, *W = work + 2 * n, *y = work + 3 * n;
  double i_pre, i_post, t_pre, t_post, slope = 0;
  deap__trace_mean_sd(cur, ph->tail_start, n, &i_post, NULL);
  deap__trace_mean_sd(t, ph->tail_start, n, &t_post, NULL);
  if (ph->head_end > 0) {
    deap__trace_mean_sd(cur, 0, ph->head_end, &i_pre, NULL);
    deap__trace_mean_sd(t, 0, ph->head_end, &t_pre, NULL);
    slope = (i_post - i_pre) / (t_post - t_pre);
  } else
    i_pre = i_post, t_pre = t_post;
  for (size_t k = 0; k < n; ++k) ic[k] = cur[k] - (i_pre + slope * (t[k] - t_pre));
  if (offsets) offsets[0] = i_pre, offsets[1] = i_post, offsets[2] = slope;
  /* Q, W: trapezoid integrals of ic and v from row `first`. The current steps at the charge's
   * start and at the discharge's start fall somewhere inside a sample interval, where the
   * trapezoid rule errs by up to half the step times the interval (the charge read would
   * depend on the sample phase): those two intervals are left out and bridged by the capacitor
   * q = C V of the adjoining transient, fitted over its rows. */
  const size_t f = ph->first, a0 = ph->a0, p = ph->p, d0 = ph->d0, d1 = ph->d1;
  double *d = y, *E = work + 4 * n, *vi = work + 5 * n;
  for (size_t k = f; k < n; ++k) vi[k] = v[k] * ic[k];
  /* [f, p]: charge and active phase; [d0, n): discharge and tail; Q, E continue across the
   * step only by the bridge below (Q[d0] is set to Q[p] there, a placeholder) */
  const int set = offsets != NULL;
  const double fl = RESOLVED_K * ph->i_noise, fl_vi = fl * ph->v_peak;
  deap__trace_integrate(t, ic, f, p, fl, d, ph->resolved, set, Q);
  deap__trace_integrate(t, vi, f, p, fl_vi, d, ph->resolved + n, set, E);
  deap__trace_integrate(t, ic, d0, n - 1, fl, d, ph->resolved, set, Q);
  deap__trace_integrate(t, vi, d0, n - 1, fl_vi, d, ph->resolved + n, set, E);
  for (size_t k = d0; k < n; ++k) Q[k] += Q[p], E[k] += E[p];
  W[f] = 0;
  for (size_t k = f + 1; k < n; ++k) W[k] = W[k - 1] + 0.5 * (v[k] + v[k - 1]) * (t[k] - t[k - 1]);
  const double e_to_p = E[p], e_d0_end = E[n - 1] - E[d0];
  const double h = t[d0] - t[p], va = ph->v_active;
  double g = 0, cc = NAN, cd = NAN, q_first = NAN, q_d0 = NAN;
  /* with a high-voltage phase the film expands while it charges: the capacitor is fitted over
   * the charge's rows up to a quarter of the peak voltage only (where the Maxwell stress,
   * 1/16 of its peak, has barely moved it), for the film charge's offset q_first (up to half
   * the peak, lp4's leakage read 0.17 pS spurious, +0.25 % on the plateau's start) */
  size_t khv, kps, fit_end = a0;
  deap__trace_named_rows(tr->v, tr->i, ph->first, ph->a0, ph->a1, ph->v_peak, ph->v_active,
                         ph->i_noise, &khv, &kps);
  if (khv != SIZE_MAX) {
    fit_end = f + 1;
    while (fit_end + 1 < khv && tr->v[fit_end + 1] <= 0.25 * ph->v_peak) ++fit_end;
  }
  for (int it = 0; it < 3; ++it) {
    double b;
    for (size_t k = f; k <= fit_end; ++k) y[k] = Q[k] - g * W[k];
    deap__trace_fit_line(v, y, f, fit_end, sv2, &cc, &b);
    q_first = -b;
    for (size_t k = d0; k <= d1; ++k) y[k] = (Q[k] - Q[d0]) - g * (W[k] - W[d0]);
    deap__trace_fit_line(v, y, d0, d1, sv2, &cd, &b);
    q_d0 = -b;
    /* the film charge is continuous at the discharge step, taken midway through [p, d0]: the
     * charge integrated from the start, less the leakage g W, equals cd va there */
    g = (q_first + Q[p] + ic[p] * 0.5 * h - cd * va) / (W[p] + v[p] * 0.5 * h);
  }
  *g_sampling = fabs(ic[p] - g * v[p]) * h / sqrt(12.0) / (W[p] + v[p] * 0.5 * h);
  /* -int V I dt: the charge's start bridged by the capacitor (int V dq = q^2 / 2C), the
   * discharge step by the active current up to its middle and the capacitor after it */
  double e_step = va * ic[p] * 0.5 * h + (q_d0 * q_d0 - cd * va * cd * va) / (2 * cd) +
                  g * 0.5 * (va * va + v[d0] * v[d0]) * 0.5 * h;
  double e_total = q_first * q_first / (2 * cc) + e_to_p + e_step + e_d0_end;
  r[R_CS] = cc;
  r[R_CE] = cd;
  r[R_CMAX] = fmax(cc, cd);
  r[R_CMIN] = fmin(cc, cd);
  r[R_Q0] = cc * va;
  r[R_DQ] = (cc - cd) * va;
  /* signed as simulate's energy_converted_J: positive when the capacitance falls at constant
   * voltage (the film contracts and returns charge to the source), negative when it expands */
  r[R_ECV] = 0.5 * (cc - cd) * va * va;
  double qc = cc * va;
  r[R_ECQ] = 0.5 * qc * qc * (1 / cd - 1 / cc);
  r[R_EINT] = -e_total;
  r[R_G] = g;
  r[R_ILEAK] = g * va;
  /* the named capacitances: the film charge over the voltage at the last row
   * of the high-voltage phase and at the plateau's first settled row; with a high-voltage
   * phase the active phase starts at 4 kV's capacitance (as simulate's Cmax) and its
   * conversion splits into the step's, 1/2 V^2 (C_hv - C_ps) at the plateau voltage, and the
   * plateau's, 1/2 V^2 (C_ps - C_end) */
  /* the film charge at row k: the charge transient's offset, the charge integrated since, less
   * the leakage */
#define FILM_Q(k) (q_first + Q[k] - g * W[k])
  const double cps = FILM_Q(kps) / v[kps];
  const double chv = khv == SIZE_MAX ? cc : FILM_Q(khv) / v[khv];
#undef FILM_Q
  r[R_CPS] = khv == SIZE_MAX ? cc : cps;
  r[R_CHV] = chv;
  if (khv != SIZE_MAX) {
    r[R_CS] = chv;
    r[R_CMAX] = fmax(chv, cd);
    r[R_CMIN] = fmin(chv, cd);
    r[R_Q0] = chv * va;
    r[R_DQ] = (chv - cd) * va;
    r[R_ECV] = 0.5 * (chv - cd) * va * va;
    qc = chv * va;
    r[R_ECQ] = 0.5 * qc * qc * (1 / cd - 1 / chv);
  }
  r[R_ESTEP] = 0.5 * (r[R_CHV] - r[R_CPS]) * va * va;
  r[R_EPLAT] = 0.5 * (r[R_CPS] - cd) * va * va;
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

/* Monte Carlo standard deviations sd[R_N] of the estimator under white noise of sigma_i on the
 * current and sigma_v on the voltage (draws >= 2). */
static int monte_carlo(const trace *tr, const phases *ph, double sigma_i, double sigma_v,
                       int draws, unsigned long seed, double sd[R_N], deap_error *err) {
  for (int q = 0; q < R_N; ++q) sd[q] = 0;
  size_t n = tr->n;
  double *ni = malloc(n * sizeof *ni), *nv = malloc(n * sizeof *nv);
  double *work = malloc(6 * n * sizeof *work);
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  if (!ni || !nv || !work || !rng) {
    free(ni), free(nv), free(work), gsl_rng_free(rng);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory for the Monte Carlo");
  }
  gsl_rng_set(rng, seed);
  double sum[R_N] = {0}, sum2[R_N] = {0}, gs;
  for (int d = 0; d < draws; ++d) {
    for (size_t k = 0; k < n; ++k) {
      ni[k] = tr->i[k] + (sigma_i > 0 ? gsl_ran_gaussian_ziggurat(rng, sigma_i) : 0);
      nv[k] = tr->v[k] + (sigma_v > 0 ? gsl_ran_gaussian_ziggurat(rng, sigma_v) : 0);
    }
    double r[R_N];
    /* the draws carry the trace's own voltage noise and the added one */
    estimate(tr, ph, nv, ni, 2 * sigma_v * sigma_v, work, r, NULL, &gs);
    for (int q = 0; q < R_N; ++q) sum[q] += r[q], sum2[q] += r[q] * r[q];
  }
  for (int q = 0; q < R_N; ++q) {
    double m = sum[q] / draws, var = (sum2[q] - draws * m * m) / (draws - 1);
    sd[q] = var > 0 ? sqrt(var) : 0;
  }
  free(ni), free(nv), free(work), gsl_rng_free(rng);
  return 0;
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
                             &out->leakage_current_A, &out->capacitance_hv_end_F,
                             &out->capacitance_plateau_start_F, &out->energy_step_J,
                             &out->energy_plateau_J};
  for (int q = 0; q < R_N; ++q) *dst[q] = make_estimate(r[q], sd[q]);
}

static int measure_phases(const trace *tr, const deap_measure_options *o, phases *php,
                          deap_measure_result *out, deap_error *err);

static int measure_one(const trace *tr, const deap_measure_options *o, deap_measure_result *out,
                       deap_error *err) {
  phases ph;
  int rc = find_phases(tr, &ph, out->notes, sizeof out->notes, err);
  if (rc) return rc;
  ph.resolved = calloc(2 * tr->n, 1);
  if (!ph.resolved) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  rc = measure_phases(tr, o, &ph, out, err);
  free(ph.resolved);
  out->n_cycles = 1;
  return rc;
}

/* Cycles of the trace (count_cycles) and the rows where each ends: bounds[c] is the first row
 * of cycle c + 1, midway through the rest between the powered runs. Returns the count. */
static size_t split_cycles(const trace *tr, size_t bounds[MAX_LISTED], double *scratch) {
  const size_t n = tr->n;
  const double *v = tr->v;
  double peak = -INFINITY;
  for (size_t k = 0; k < n; ++k) peak = fmax(peak, v[k]);
  if (!(peak > 0)) return 1;
  const double powered = fmax(POWERED_FRACTION * peak, 6 * rest_noise(v, n, scratch));
  size_t starts[MAX_LISTED], cycles = count_cycles(v, n, peak, powered, starts);
  for (size_t c = 0; c + 1 < cycles && c + 1 < MAX_LISTED; ++c) {
    size_t s = starts[c + 1], e = s;
    while (s > 0 && v[s - 1] > powered) --s;      /* the next charge's first powered row */
    e = s;
    while (e > starts[c] && !(v[e - 1] > powered)) --e; /* after this cycle's last one */
    bounds[c] = (e + s) / 2;
  }
  return cycles;
}

static int measure_trace(const trace *tr, const deap_measure_options *o, deap_measure_result *out,
                         deap_error *err) {
  double *scratch = malloc(tr->n * sizeof *scratch);
  if (!scratch) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  size_t bounds[MAX_LISTED], cycles = split_cycles(tr, bounds, scratch);
  free(scratch);
  if (cycles <= 1 || cycles > DEAP_MEASURE_MAX_CYCLES) return measure_one(tr, o, out, err);
  deap_measure_result *one = malloc(sizeof *one);
  if (!one) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  deap_measure_cycle list[DEAP_MEASURE_MAX_CYCLES];
  int rc = 0;
  for (size_t c = 0; c < cycles && !rc; ++c) {
    size_t a = c ? bounds[c - 1] : 0, b = c + 1 < cycles ? bounds[c] : tr->n;
    trace part = {.label = tr->label, .n = b - a, .t = tr->t + a, .v = tr->v + a,
                  .i = tr->i + a, .line = tr->line ? tr->line + a : NULL,
                  .line0 = tr->line0 + (long)a};
    memset(one, 0, sizeof *one);
    rc = measure_one(&part, o, one, err);
    if (rc) break;
    list[c] = (deap_measure_cycle){.first_line = line_of(&part, 0),
                                   .last_line = line_of(&part, part.n - 1),
                                   .capacitance_start_F = one->capacitance_start_F,
                                   .capacitance_end_F = one->capacitance_end_F,
                                   .energy_converted_J = one->energy_converted_J,
                                   .energy_integrated_J = one->energy_integrated_J,
                                   .leakage_conductance_S = one->leakage_conductance_S};
    if (c == 0) {
      *out = *one;
      out->warnings[0] = '\0';
    }
    if (one->warnings[0])
      deap__note_add(out->warnings, sizeof out->warnings, "cycle %zu: %s", c + 1, one->warnings);
  }
  free(one);
  if (rc) return rc;
  out->n = tr->n;
  out->n_cycles = cycles;
  memcpy(out->cycles, list, cycles * sizeof *list);
  char first[512];
  snprintf(first, sizeof first, "%s", out->notes);
  out->notes[0] = '\0';
  deap__note_add(out->notes, sizeof out->notes, "%zu cycles (a rest between charges), each "
                 "measured on its own part of the trace (cycles); the values are the first "
                 "cycle's, lines %ld to %ld", cycles, list[0].first_line, list[0].last_line);
  deap__note_add(out->notes, sizeof out->notes, "%s", first);
  return 0;
}

static int measure_phases(const trace *tr, const deap_measure_options *o, phases *php,
                          deap_measure_result *out, deap_error *err) {
  phases ph = *php;
  int rc;
  /* the noise model: white noise of each channel's quiet-segment sigma, floored at its
   * quantisation (step / sqrt 12: a channel quantised more coarsely than its noise shows a
   * sigma of 0) */
  const double res_i = deap__trace_resolution(tr->i, tr->n), res_v = deap__trace_resolution(tr->v, tr->n);
  double sigma_meas = pooled_sd(tr->i, &ph, tr->n);
  double sigma = fmax(sigma_meas, res_i / sqrt(12.0));
  double sigma_v = fmax(ph.v_noise, res_v / sqrt(12.0));
  if (sigma_meas < res_i / sqrt(12.0))
    deap__note_add(out->notes, sizeof out->notes, "current noise %.3g A below the channel's "
                   "%.3g A resolution: taken as resolution / sqrt 12", sigma_meas, res_i);
  ph.i_noise = sigma;
  rc = check_saturation(tr, &ph, tr->v, "voltage", "V", ph.v_noise, res_v, err);
  if (!rc) rc = check_saturation(tr, &ph, tr->i, "current", "A", sigma_meas, res_i, err);
  if (!rc) rc = check_glitch(tr, &ph, sigma, err);
  if (rc) return rc;
  double *work = malloc(6 * tr->n * sizeof *work);
  if (!work) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  double r[R_N], off[3], sd[R_N], g_samp = 0;
  estimate(tr, &ph, tr->v, tr->i, ph.v_noise * ph.v_noise, work, r, off, &g_samp);
  rc = check_signal(tr, &ph, work, sigma, r[R_Q0], err);
  free(work);
  if (!rc) rc = monte_carlo(tr, &ph, sigma, sigma_v, o->mc_draws, o->seed, sd, err);
  if (rc) return rc;
  for (int q = 0; q < R_N; ++q)
    if (!isfinite(r[q]) || !isfinite(sd[q]))
      return deap__fail(err, DEAP_EDATA, tr->label, line_of(tr, ph.a0), 0, NULL,
                       "the measurement is not finite (capacitance %.4g F, energy %.4g J): the "
                       "current or voltage is out of any usable range", r[R_CS], r[R_EINT]);
  /* a current quantised more coarsely than its noise (undithered) reads a near-constant
   * current with an error that does not average out: the quiet segments' offset and the
   * active phase's current are each unknown within a step, a systematic uncertainty of
   * resolution / sqrt 12 on each (the active one masquerades as leakage); their effect on
   * every result by one more pass each, added in quadrature */
  if (sigma_meas < res_i) {
    double *ishift = malloc(tr->n * sizeof *ishift), *w2 = malloc(6 * tr->n * sizeof *w2);
    if (!ishift || !w2) {
      free(ishift), free(w2);
      return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    }
    const double delta = res_i / sqrt(12.0);
    const size_t from[2] = {ph.first, ph.a0}, to[2] = {ph.tail_start, ph.p + 1};
    for (int w = 0; w < 2; ++w) {
      for (size_t k = 0; k < tr->n; ++k) ishift[k] = tr->i[k];
      for (size_t k = from[w]; k < to[w]; ++k) ishift[k] += delta;
      double r2[R_N], gs;
      estimate(tr, &ph, tr->v, ishift, ph.v_noise * ph.v_noise, w2, r2, NULL, &gs);
      for (int q = 0; q < R_N; ++q) sd[q] = hypot(sd[q], r2[q] - r[q]);
    }
    free(ishift), free(w2);
  }
  /* where the discharge step falls inside its sample interval is not in the samples: a
   * uniform uncertainty over the interval, on the leakage and what it feeds */
  sd[R_G] = hypot(sd[R_G], g_samp);
  sd[R_ILEAK] = hypot(sd[R_ILEAK], g_samp * ph.v_active);
  fill_result(tr, &ph, r, sd, off, sigma, out);
  out->mc_draws = o->mc_draws;
  out->voltage_noise_V = sigma_v;
  if (ph.head_end > 0)
    deap__note_add(out->notes, sizeof out->notes,
                   "current offset %.4g A before the charge, %.4g A after the discharge, linear "
                   "drift between; noise %.3g A, voltage noise %.3g V (%zu + %zu quiet rows)",
                   off[0], off[1], sigma, sigma_v, out->quiet_rows[0], out->quiet_rows[1]);
  else
    deap__note_add(out->notes, sizeof out->notes,
                   "current offset %.4g A (after the discharge, %zu quiet rows); noise %.3g A, "
                   "voltage noise %.3g V", off[1], out->quiet_rows[1], sigma, sigma_v);
  if (r[R_G] < -3 * sd[R_G])
    deap__note_add(out->warnings, sizeof out->warnings,
                   "negative leakage conductance %.4g S, %.1f standard errors below 0: more "
                   "charge came back than went in; the current's offset or drift differs from "
                   "what the quiet segments say, or the trace holds more than one cycle",
                   r[R_G], -r[R_G] / sd[R_G]);
  return 0;
}

static int check_options(const char *label, const deap_measure_options *o, deap_error *err) {
  if (o->mc_draws < 2 || o->mc_draws > 100000)
    return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "%d Monte Carlo draws: expected 2 to 100000 (the standard errors are the "
                     "spread of the draws)", o->mc_draws);
  if (!(o->shunt_ohm == 0 || (o->shunt_ohm >= SHUNT_MIN_OHM && o->shunt_ohm <= SHUNT_MAX_OHM)))
    return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "shunt resistance %g ohm: expected %g to %g ohm (or 0 = a current column)",
                     o->shunt_ohm, SHUNT_MIN_OHM, SHUNT_MAX_OHM);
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
  trace tr = {.label = label, .n = n, .t = time_s, .v = voltage_V, .i = current_A, .line = NULL,
              .line0 = 0};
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
              .line = rec->line, .line0 = 0};
  rc = measure_trace(&tr, &o, out, err);
  if (!rc && rec->notes[0]) deap__note_add(out->notes, sizeof out->notes, "%s", rec->notes);
  deap_record_free(rec);
  return rc;
}
