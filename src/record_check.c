/* Checks on the values of a test record, shared by files and arrays: finite values,
 * increasing time, positive stretch, the ramp-and-hold shape of a relaxation test. */
#define _GNU_SOURCE /* newlocale/strtod_l (POSIX 2008 + glibc), GNU strerror_r */
#include "record_internal.h"

#include <math.h>

/* A Yeoh fit has 3 parameters; least squares needs more rows than parameters. */
#define DEAP_MIN_ROWS 4
/* Stretch below 1 - this in a tensile test is compression, not load-cell/crosshead noise
 * (the Zhao files dip to 1 - 3e-5 at the end of unloading). */
#define DEAP_COMPRESSION_TOL 1e-3
/* Hold phase of a relaxation test: stretch within this fraction of the ramp's rise (or
 * DEAP_HOLD_TOL_MIN, whichever is larger) of its final value. The Zhao ramps overshoot the
 * hold stretch by <= 2% of the rise. */
#define DEAP_HOLD_TOL_FRAC 0.05
#define DEAP_HOLD_TOL_MIN 1e-3

static double mean(const double *x, size_t from, size_t to) {
  double s = 0;
  for (size_t i = from; i < to; ++i) s += x[i];
  return s / (double)(to - from);
}

static int check_relaxation(const deap_record *rec, const deap__check_ctx *c, int allow_nonrelaxing,
                            deap_error *err) {
  size_t n = rec->n;
  const long *line = rec->line;
  const char *w = c->unit_word;
  size_t hold_start;
  if (rec->stretch) {
    double s0 = rec->stretch[0], peak = rec->peak_stretch, s_end = rec->stretch[n - 1];
    double rise = peak - s0;
    double tol = fmax(DEAP_HOLD_TOL_FRAC * rise, DEAP_HOLD_TOL_MIN);
    if (!(rise > DEAP_HOLD_TOL_MIN))
      return deap__fail(err, DEAP_EDATA, c->path, line[0], c->col_def, c->name_def,
                       "no ramp: stretch never rises above its initial %.6g; a relaxation "
                       "test ramps to a stretch and holds it",
                       s0);
    if (rec->peak_index + 2 >= n)
      return deap__fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_def, c->name_def,
                       "no hold phase: stretch rises until the end of the test (peak %.6g on "
                       "%s %ld); a relaxation test ramps to a stretch and holds it",
                       peak, w, line[rec->peak_index]);
    if (fabs(peak - s_end) > tol)
      return deap__fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_def, c->name_def,
                       "no hold phase: stretch ends at %.6g, not held near its peak %.6g (%s "
                       "%ld); a relaxation test ramps to a stretch and holds it",
                       s_end, peak, w, line[rec->peak_index]);
    hold_start = 0;
    while (rec->stretch[hold_start] < s_end - tol) ++hold_start;
    for (size_t i = hold_start; i < n; ++i)
      if (fabs(rec->stretch[i] - s_end) > tol)
        return deap__fail(err, DEAP_EDATA, c->path, line[i], c->col_def, c->name_def,
                         "no steady hold: stretch %.6g leaves the hold level %.6g +- %.2g "
                         "reached on %s %ld",
                         rec->stretch[i], s_end, tol, w, line[hold_start]);
  } else {
    hold_start = rec->peak_index; /* without a stretch column: the stress peak ends the ramp */
    if (hold_start + 2 >= n)
      return deap__fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_load, c->name_load,
                       "no hold phase: stress peaks at the end of the test (%s %ld); a "
                       "relaxation test holds the stretch after the ramp",
                       w, line[hold_start]);
  }
  double ramp = rec->time[hold_start] - rec->time[0];
  double hold = rec->time[n - 1] - rec->time[hold_start];
  if (hold < ramp)
    return deap__fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_time, c->name_time,
                     "hold of %.6g s (%ss %ld-%ld) is shorter than the ramp of %.6g s (%ss "
                     "%ld-%ld); a relaxation test holds for longer than it ramps",
                     hold, w, line[hold_start], line[n - 1], ramp, w, line[0],
                     line[hold_start]);
  size_t nhold = n - hold_start;
  size_t k = nhold / 20;
  if (k < 1) k = 1;
  if (k > 50) k = 50;
  double first = mean(rec->stress, hold_start, hold_start + k);
  double last = mean(rec->stress, n - k, n);
  if (!(last < first) && !allow_nonrelaxing)
    return deap__fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_load, c->name_load,
                     "stress does not decrease during the hold: %.6g Pa near %s %ld, %.6g Pa "
                     "at the end; not a relaxation test (option allow_nonrelaxing accepts it)",
                     first, w, line[hold_start], last);
  return 0;
}

int deap__check_count(const deap__check_ctx *c, size_t n, long last_line, deap_error *err) {
  if (n == 0) {
    if (c->header_line > 0)
      return deap__fail(err, DEAP_EDATA, c->path, c->header_line, 0, NULL,
                       "no data rows after the header on line %ld", c->header_line);
    return deap__fail(err, DEAP_EDATA, c->path, 0, 0, NULL, "no data rows");
  }
  if (n < DEAP_MIN_ROWS)
    return deap__fail(err, DEAP_EDATA, c->path, last_line, 0, NULL,
                     "only %zu data rows; at least %d are needed (a fit needs more rows than "
                     "its 3 Yeoh parameters)",
                     n, DEAP_MIN_ROWS);
  return 0;
}

/* Value x of quantity q (0 time, 1 stretch, 2 stress) on line is finite. */
static int check_finite(const deap__check_ctx *c, int q, double x, long line, deap_error *err) {
  static const char *what[3] = {"time", "stretch", "stress"};
  const long col[3] = {c->col_time, c->col_def, c->col_load};
  const char *name[3] = {c->name_time, c->name_def, c->name_load};
  if (isfinite(x)) return 0;
  return deap__fail(err, DEAP_EDATA, c->path, line, col[q], name[q],
                   "non-finite %s %g; expected a finite number", what[q], x);
}

/* Time t on line follows t_prev on prev_line strictly. */
static int check_time_step(const deap__check_ctx *c, double t, double t_prev, long line,
                           long prev_line, deap_error *err) {
  if (t > t_prev) return 0;
  return deap__fail(err, DEAP_EDATA, c->path, line, c->col_time, c->name_time,
                   "time %.10g s %s %.10g s on %s %ld%s; time must be strictly increasing", t,
                   t == t_prev ? "equals" : "is less than", t_prev, c->unit_word, prev_line,
                   t == t_prev ? " (duplicate time stamp)" : "");
}

/* Stretch s on line is positive, and not compression unless allowed. */
static int check_stretch(const deap__check_ctx *c, double s, long line, int allow_compression,
                         deap_test_kind kind, deap_error *err) {
  if (!(s > 0))
    return deap__fail(err, DEAP_EDATA, c->path, line, c->col_def, c->name_def,
                     "stretch %.6g is not positive; expected stretch > 0 (1 = undeformed)", s);
  if (s < 1.0 - DEAP_COMPRESSION_TOL && !allow_compression)
    return deap__fail(err, DEAP_EDATA, c->path, line, c->col_def, c->name_def,
                     "stretch %.6g < 1: compression in a %s test (option allow_compression "
                     "accepts it)",
                     s, kind == DEAP_TEST_RELAXATION ? "tensile relaxation" : "tensile");
  return 0;
}

int deap__check_row(const deap__check_ctx *c, const double v[3], int has_time, int has_stretch,
                    double t_prev, long line, long prev_line, int allow_compression,
                    deap_test_kind kind, deap_error *err) {
  for (int q = 0; q < 3; ++q) {
    if ((q == 0 && !has_time) || (q == 1 && !has_stretch)) continue;
    int rc = check_finite(c, q, v[q], line, err);
    if (rc) return rc;
  }
  int rc = has_time && prev_line > 0 ? check_time_step(c, v[0], t_prev, line, prev_line, err) : 0;
  if (!rc && has_stretch && kind != DEAP_TEST_TRACE) rc = check_stretch(c, v[1], line, allow_compression, kind, err);
  return rc;
}

int deap__check_record(deap_record *rec, const deap__check_ctx *c, int allow_compression,
                       int allow_nonrelaxing, deap_error *err) {
  size_t n = rec->n;
  const long *line = rec->line;
  int rc = deap__check_count(c, n, n ? line[n - 1] : 0, err);
  if (rc) return rc;
  for (size_t i = 0; !c->rows_checked && i < n; ++i) {
    const double v[3] = {rec->time ? rec->time[i] : 0, rec->stretch ? rec->stretch[i] : 0,
                         rec->stress[i]};
    rc = deap__check_row(c, v, rec->time != NULL, rec->stretch != NULL,
                         rec->time && i ? rec->time[i - 1] : 0, line[i], i ? line[i - 1] : 0,
                         allow_compression, rec->kind, err);
    if (rc) return rc;
  }
  size_t peak = 0;
  if (rec->stretch) {
    for (size_t i = 1; i < n; ++i)
      if (rec->stretch[i] > rec->stretch[peak]) peak = i;
    rec->peak_stretch = rec->stretch[peak];
  } else {
    for (size_t i = 1; i < n; ++i)
      if (rec->stress[i] > rec->stress[peak]) peak = i;
    rec->peak_stretch = NAN;
  }
  rec->peak_index = peak;
  if (rec->kind == DEAP_TEST_RELAXATION) {
    if (!rec->time)
      return deap__fail(err, DEAP_EDATA, c->path, c->header_line, 0, NULL,
                       "a relaxation test needs a time column");
    return check_relaxation(rec, c, allow_nonrelaxing, err);
  }
  return 0;
}

int deap__check_options(const char *path, deap_test_kind kind, deap_mode mode,
                         deap_error *err) {
  if (kind != DEAP_TEST_TENSILE && kind != DEAP_TEST_RELAXATION && kind != DEAP_TEST_TRACE)
    return deap__fail(err, DEAP_EINVAL, path, 0, 0, NULL, "invalid test kind %d", (int)kind);
  if (!deap_mode_get(mode))
    return deap__fail(err, DEAP_EINVAL, path, 0, 0, NULL, "invalid deformation mode %d",
                     (int)mode);
  return 0;
}

