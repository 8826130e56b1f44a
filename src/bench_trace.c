/* Bench traces from the simulator, seeded noise on a trace, and the trace CSV.
 *
 * The simulator samples one cycle with its steps as jumps: at a voltage step (charge at the
 * start of the active phase, discharge at its end) it emits two samples at the same time, before
 * and after. A recorder sees a ramp and a current pulse instead. Each group of samples at one
 * time becomes one row, the midpoint of the ramp (every state field the mean of the first and
 * last sample of the group, the phase that of the last); other samples are rows as they are.
 *
 * Current. The charge that entered the film branch (its capacitance and the film resistance Rp
 * in parallel, what a shunt in series with the source measures) is Q = q + L, with q the film
 * charge and L the trapezoid integral of the leakage current V / Rp(l) over the samples. The
 * row current is the cell average i_k = (Qe(k+1/2) - Qe(k-1/2)) / w_k, with the cell edges
 * Qe(k+1/2) = (Q+_k + Q-_(k+1)) / 2 (Q-, Q+ the charge before and after a row's jump) and the
 * trapezoid weight w_k = (t_(k+1) - t_(k-1)) / 2 (half a step at either end, Qe(-1/2) = Q-_0,
 * Qe(n-1/2) = Q+_(n-1)). So the trapezoid integral of the current over the whole trace is the
 * simulated Q(end) - Q(start) exactly, and up to row j (at uniform steps) it is
 * (Q_(j-1) + 2 Q_j + Q_(j+1)) / 4: the charge at row j within a quarter of its second
 * difference; a jump's charge falls on its ramp row (at half the voltage), not on the rows
 * around it. A recorder runs before and after the cycle: the trace has quiet rows either side
 * (a third of the cycle's rows each, the film at rest in its first and last state, times before
 * 0 and after the cycle's end), where measure takes the current's offset. */
#include "record_internal.h" /* first: defines _GNU_SOURCE; deap__fail */
#include "deapfit/io.h"
#include "deapfit/measure.h"
#include "deapfit/record.h"
#include "internal.h"

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

void deap_trace_free(deap_trace *tr) {
  if (!tr) return;
  free(tr->time_s), free(tr->voltage_V), free(tr->current_A), free(tr->state);
  free(tr->branch_charge_C);
  memset(tr, 0, sizeof *tr);
}

static int trace_alloc(deap_trace *tr, size_t n, int with_state, deap_error *err) {
  memset(tr, 0, sizeof *tr);
  tr->time_s = malloc(n * sizeof(double));
  tr->voltage_V = malloc(n * sizeof(double));
  tr->current_A = malloc(n * sizeof(double));
  tr->state = with_state ? malloc(n * sizeof *tr->state) : NULL;
  tr->branch_charge_C = with_state ? malloc(n * sizeof(double)) : NULL;
  if (!tr->time_s || !tr->voltage_V || !tr->current_A ||
      (with_state && (!tr->state || !tr->branch_charge_C))) {
    deap_trace_free(tr);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory for a trace of %zu rows", n);
  }
  tr->n = n;
  return 0;
}

/* The midpoint of a jump from a to b: every state field their mean, the phase b's. */
static deap_sim_sample midpoint(const deap_sim_sample *a, const deap_sim_sample *b) {
  deap_sim_sample m = *b;
  m.stretch = 0.5 * (a->stretch + b->stretch);
  m.velocity = 0.5 * (a->velocity + b->velocity);
  m.voltage_V = 0.5 * (a->voltage_V + b->voltage_V);
  m.charge_C = 0.5 * (a->charge_C + b->charge_C);
  m.capacitance_F = 0.5 * (a->capacitance_F + b->capacitance_F);
  m.field_V_per_m = 0.5 * (a->field_V_per_m + b->field_V_per_m);
  m.stress_Pa = 0.5 * (a->stress_Pa + b->stress_Pa);
  m.force_N = 0.5 * (a->force_N + b->force_N);
  m.leakage_current_A = 0.5 * (a->leakage_current_A + b->leakage_current_A);
  return m;
}

/* Rows of the samples: per row its first and last sample (a group at one time). */
static size_t group_rows(const deap_sim_sample *s, size_t n, size_t *first, size_t *last) {
  size_t rows = 0;
  for (size_t j = 0; j < n;) {
    size_t e = j;
    while (e + 1 < n && s[e + 1].time_s == s[j].time_s) ++e;
    first[rows] = j, last[rows] = e, ++rows;
    j = e + 1;
  }
  return rows;
}

/* The quiet rows either side of the cycle: a third of its rows (one phase's worth), at least
 * QUIET_MIN, at the first and last step, the state held at the first and last sample. */
#define QUIET_MIN 16

/* Rows [pad, pad + rows) from the sample groups, with the charge before (qm) and after (qp)
 * each row; the leakage charge by the trapezoid rule over the samples. */
static void fill_rows(const deap_sim_sample *s, const size_t *first, const size_t *last,
                      size_t rows, size_t pad, deap_trace *out, double *qm, double *qp) {
  double leak = 0;
  for (size_t j = 0; j < rows; ++j) {
    const deap_sim_sample *a = &s[first[j]], *b = &s[last[j]];
    if (j > 0) {
      const deap_sim_sample *p = &s[last[j - 1]];
      leak += 0.5 * (p->leakage_current_A + a->leakage_current_A) * (a->time_s - p->time_s);
    }
    size_t k = pad + j;
    qm[k] = a->charge_C + leak, qp[k] = b->charge_C + leak;
    out->state[k] = first[j] == last[j] ? *a : midpoint(a, b);
    out->time_s[k] = a->time_s;
  }
  const size_t n = rows + 2 * pad, lo = pad, hi = pad + rows - 1;
  const double h0 = out->time_s[lo + 1] - out->time_s[lo];
  const double h1 = out->time_s[hi] - out->time_s[hi - 1];
  for (size_t k = 0; k < pad; ++k) {
    out->state[k] = s[first[0]], qm[k] = qp[k] = qm[lo];
    out->time_s[k] = out->time_s[lo] - (double)(pad - k) * h0;
    out->state[k].time_s = out->time_s[k];
    size_t e = hi + 1 + k;
    out->state[e] = s[last[rows - 1]], qm[e] = qp[e] = qp[hi];
    out->time_s[e] = out->time_s[hi] + (double)(k + 1) * h1;
    out->state[e].time_s = out->time_s[e];
  }
  for (size_t k = 0; k < n; ++k) {
    out->voltage_V[k] = out->state[k].voltage_V;
    out->branch_charge_C[k] = 0.5 * (qm[k] + qp[k]);
  }
}

int deap_trace_from_sim(const deap_sim_sample *s, size_t n, deap_trace *out, deap_error *err) {
  if (err) deap_error_clear(err);
  if (!out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_trace_from_sim: NULL argument");
  memset(out, 0, sizeof *out);
  if (!s || n < 3) return DEAP_FAIL(err, DEAP_EINVAL, "a trace needs at least 3 samples, got %zu", n);
  for (size_t j = 1; j < n; ++j)
    if (!(s[j].time_s >= s[j - 1].time_s) || !isfinite(s[j].time_s))
      return DEAP_FAIL(err, DEAP_EINVAL, "sample %zu at %.17g s follows one at %.17g s: expected "
                       "samples in time order", j, s[j].time_s, s[j - 1].time_s);
  size_t *first = malloc(n * sizeof *first), *last = malloc(n * sizeof *last);
  int rc = first && last ? 0 : DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  size_t rows = rc ? 0 : group_rows(s, n, first, last);
  if (!rc && rows < 3)
    rc = DEAP_FAIL(err, DEAP_EINVAL, "the samples span %zu distinct times: a trace needs 3", rows);
  size_t pad = rows / 3 > QUIET_MIN ? rows / 3 : QUIET_MIN, total = rows + 2 * pad;
  double *qm = rc ? NULL : malloc(total * sizeof *qm), *qp = rc ? NULL : malloc(total * sizeof *qp);
  if (!rc && (!qm || !qp)) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (!rc) rc = trace_alloc(out, total, 1, err);
  if (!rc) {
    fill_rows(s, first, last, rows, pad, out, qm, qp);
    for (size_t k = 0; k < total; ++k) {
      double lo = k > 0 ? 0.5 * (qp[k - 1] + qm[k]) : qm[0];
      double hi = k + 1 < total ? 0.5 * (qp[k] + qm[k + 1]) : qp[total - 1];
      double t0 = out->time_s[k > 0 ? k - 1 : 0], t1 = out->time_s[k + 1 < total ? k + 1 : k];
      out->current_A[k] = (hi - lo) / (0.5 * (t1 - t0));
    }
  }
  free(first), free(last), free(qm), free(qp);
  return rc;
}

int deap_trace_add_noise(deap_trace *tr, double current_sd_A, double voltage_sd_V,
                         unsigned long seed, deap_error *err) {
  if (err) deap_error_clear(err);
  if (!tr) return DEAP_FAIL(err, DEAP_EINVAL, "deap_trace_add_noise: NULL trace");
  if (!(current_sd_A >= 0) || !isfinite(current_sd_A) || !(voltage_sd_V >= 0) ||
      !isfinite(voltage_sd_V))
    return DEAP_FAIL(err, DEAP_EINVAL, "noise %g A, %g V: expected standard deviations >= 0",
                     current_sd_A, voltage_sd_V);
  gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
  if (!rng) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  gsl_rng_set(rng, seed);
  for (size_t k = 0; k < tr->n; ++k) {
    if (current_sd_A > 0) tr->current_A[k] += gsl_ran_gaussian_ziggurat(rng, current_sd_A);
    if (voltage_sd_V > 0) tr->voltage_V[k] += gsl_ran_gaussian_ziggurat(rng, voltage_sd_V);
  }
  gsl_rng_free(rng);
  return 0;
}

int deap_trace_read(const char *path, const deap_measure_options *opt, deap_trace *out,
                    deap_error *err) {
  if (err) deap_error_clear(err);
  if (!out || !path) return DEAP_FAIL(err, DEAP_EINVAL, "deap_trace_read: NULL argument");
  memset(out, 0, sizeof *out);
  deap_measure_options o = opt ? *opt : deap_measure_default_options();
  deap_read_options ro = deap_read_default_options();
  ro.kind = DEAP_TEST_TRACE;
  ro.shunt_ohm = o.shunt_ohm;
  ro.columns = o.columns;
  deap_record *rec = NULL;
  int rc = deap_record_read(path, &ro, &rec, err);
  if (!rc) rc = trace_alloc(out, rec->n, 0, err);
  if (!rc) {
    memcpy(out->time_s, rec->time, rec->n * sizeof(double));
    memcpy(out->voltage_V, rec->stretch, rec->n * sizeof(double));
    memcpy(out->current_A, rec->stress, rec->n * sizeof(double));
  }
  deap_record_free(rec);
  return rc;
}

int deap_trace_write_csv(const char *path, const deap_trace *tr, int overwrite,
                         deap_error *err) {
  if (err) deap_error_clear(err);
  if (!path || !tr || !tr->time_s || !tr->voltage_V || !tr->current_A)
    return DEAP_FAIL(err, DEAP_EINVAL, "deap_trace_write_csv: NULL argument");
  deap_atomic_file *f;
  int rc = deap_atomic_open(path, overwrite, &f, err);
  if (rc) return rc;
  FILE *s = deap_atomic_stream(f);
  int bad = fprintf(s, "time [s],voltage [V],current [A]%s\n",
                    tr->state ? ",phase [-],stretch [-],velocity [1/s],charge [C],"
                                "capacitance [F],field [V/m],stress [Pa],force [N],"
                                "branch charge [C]" : "") < 0;
  for (size_t k = 0; k < tr->n && !bad; ++k) {
    bad |= fprintf(s, "%.17g,%.17g,%.17g", tr->time_s[k], tr->voltage_V[k], tr->current_A[k]) < 0;
    if (tr->state) {
      const deap_sim_sample *x = &tr->state[k];
      bad |= fprintf(s, ",%d,%.12g,%.8g,%.12g,%.12g,%.8g,%.8g,%.8g,%.8g", x->phase, x->stretch,
                     x->velocity, x->charge_C, x->capacitance_F, x->field_V_per_m, x->stress_Pa,
                     x->force_N, tr->branch_charge_C[k]) < 0;
    }
    bad |= fputc('\n', s) == EOF;
  }
  /* a failed write set the stream's error flag: commit reports why and leaves nothing */
  return deap_atomic_commit(f, err);
}
