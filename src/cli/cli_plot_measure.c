/* `deapfit measure TRACE.csv --plot DIR` (cli_plot.h): the trace with the detected phases and the
 * voltage against the film charge. The charge is redrawn here from the same trace and the
 * result's own offset, drift and leakage (src/measure.c explains them), for display only. */
#define _POSIX_C_SOURCE 200809L
#include "cli_plot_internal.h"
#include "cli.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct trace_ctx {
  const deap_measure_result *m;
  size_t n;                   /* points drawn */
  double *t, *v, *i, *base, *q; /* s, V (scaled), current and baseline (scaled), charge (scaled) */
  double vs, is, qs, ts, zs;  /* SI -> axis scales (zs: the zoomed current) */
  char vu[8], iu[8], qu[8], zu[8]; /* axis units */
  double t_edge[6];           /* quiet end, charge start, active start, active end, discharge
                                 end, quiet start (s) */
  const char *name;
} trace_ctx;

/* The prefix that puts |x| in [1, 1000): scale and unit (base "A", "C" or "V"). */
static double prefix(double x, const char *base, char *unit, size_t n) {
  static const char *const pre[] = {"", "m", "u", "n", "p"};
  int k = 0;
  while (k < 4 && fabs(x) > 0 && fabs(x) * pow(1e3, k) < 1) k++;
  if (!strcmp(base, "V") && fabs(x) >= 1e3) {
    snprintf(unit, n, "kV");
    return 1e-3;
  }
  snprintf(unit, n, "%s%s", pre[k], base);
  return pow(1e3, k);
}

/* Phases shaded over the current viewport's y range [y0, y1]. */
static void shade_phases(const trace_ctx *c, double y0, double y1) {
  static const PLINT col[5] = {COL_PALE_GREY, COL_PALE, COL_PALE_BLUE, COL_PALE, COL_PALE_GREY};
  const double *e = c->t_edge;
  const double a[5] = {c->t[0], e[1], e[2], e[3], e[5]}, b[5] = {e[0], e[2], e[3], e[4],
                                                                  c->t[c->n - 1]};
  for (int k = 0; k < 5; k++) {
    if (!(b[k] > a[k])) continue;
    const double xs[4] = {a[k], b[k], b[k], a[k]}, ys[4] = {y0, y0, y1, y1};
    plcol0(col[k]);
    plfill(4, xs, ys);
  }
}

/* The current on the scale of its offset: the quiet segments' rows set the range (the charge
 * and discharge peaks leave it), with the offset and drift line that is subtracted. */
static void draw_zoom(const trace_ctx *c, double t0, double t1) {
  double *z = malloc(2 * c->n * sizeof *z);
  if (!z) return;
  double *zb = z + c->n, lo = INFINITY, hi = -INFINITY;
  for (size_t k = 0; k < c->n; k++) {
    z[k] = c->i[k] / c->is * c->zs, zb[k] = c->base[k] / c->is * c->zs;
    if (c->t[k] <= c->t_edge[0] || c->t[k] >= c->t_edge[5])
      lo = fmin(lo, fmin(z[k], zb[k])), hi = fmax(hi, fmax(z[k], zb[k]));
  }
  if (!(hi > lo)) lo = -1, hi = 1;
  const double pad = 0.25 * (hi - lo);
  lo = fmin(lo - 2 * pad, 0), hi += pad; /* zero in view: the offset is seen against it */
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.10, 0.34);
  plwind(t0, t1, lo, hi);
  shade_phases(c, lo, hi);
  plcol0(COL_A);
  plline((PLINT)c->n, c->t, z);
  plcol0(COL_FG);
  pllsty(2);
  plwidth(2.5);
  plline((PLINT)c->n, c->t, zb);
  plwidth(1.5);
  pllsty(1);
  plbox("bcgnst", 0, 0, "bcgnstv", 0, 0);
  plmtex("b", 3.0, 0.5, 0.5, c->ts > 1 ? "time t [ms]" : "time t [s]");
  char lab[160];
  snprintf(lab, sizeof lab, "I zoomed [%s]", c->zu);
  plmtex("l", 4.2, 0.5, 0.5, lab);
  const deap_measure_result *m = c->m;
  snprintf(lab, sizeof lab, "offset %.3g %s before, %.3g %s after; drift %.3g %s/s (subtracted)",
           m->current_offset_A[0] * c->zs, c->zu, m->current_offset_A[1] * c->zs, c->zu,
           m->current_drift_A_per_s * c->zs, c->zu);
  const char *t2[1] = {lab};
  PLINT o2[1] = {PL_LEGEND_LINE}, c2[1] = {COL_FG}, s2[1] = {2};
  PLFLT w2[1] = {2.5}, w, h;
  pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_BOTTOM | PL_POSITION_RIGHT | PL_POSITION_INSIDE, 0.02, 0.04, 0.06, COL_BG,
           COL_FG, 1, 0, 0, 1, o2, 0.85, 0.85, 2.0, 0.0, c2, t2, NULL, NULL, NULL, NULL, c2, s2, w2,
           NULL, NULL, NULL, NULL);
  free(z);
}

static void draw_trace(const void *vctx) {
  const trace_ctx *c = vctx;
  double t0 = c->t[0], t1 = c->t[c->n - 1], v0, v1, i0, i1, b0, b1;
  cli_plot_range(c->v, c->n, &v0, &v1);
  cli_plot_range(c->i, c->n, &i0, &i1);
  cli_plot_range(c->base, c->n, &b0, &b1);
  i0 = fmin(i0, b0), i1 = fmax(i1, b1);
  char lab[96];
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.67, 0.92);
  plwind(t0, t1, v0, v1);
  shade_phases(c, v0, v1);
  plcol0(COL_MODEL);
  plwidth(2.5);
  plline((PLINT)c->n, c->t, c->v);
  plwidth(1.5);
  plcol0(COL_FG);
  plbox("bcgst", 0, 0, "bcgnstv", 0, 0);
  snprintf(lab, sizeof lab, "voltage V [%s]", c->vu);
  plmtex("l", 4.2, 0.5, 0.5, lab);
  char title[256];
  snprintf(title, sizeof title, "%.60s: active phase %.4g %s to %.4g %s at %.5g %s", c->name,
           c->m->active_start_s * c->ts, c->ts > 1 ? "ms" : "s", c->m->active_end_s * c->ts,
           c->ts > 1 ? "ms" : "s", c->m->voltage_active_V * c->vs, c->vu);
  plmtex("t", 1.2, 0.5, 0.5, title);
  const char *text[5] = {"quiet (current offset)", "charge and discharge", "active phase",
                         "voltage across the film", "measured current"};
  PLINT opt[5] = {PL_LEGEND_COLOR_BOX, PL_LEGEND_COLOR_BOX, PL_LEGEND_COLOR_BOX, PL_LEGEND_LINE,
                  PL_LEGEND_LINE};
  PLINT col[5] = {COL_PALE_GREY, COL_PALE, COL_PALE_BLUE, COL_MODEL, COL_A}, fsty[5] = {0},
        lsty[5] = {1, 1, 1, 1, 1}, black[5] = {COL_FG, COL_FG, COL_FG, COL_FG, COL_FG};
  PLFLT fsc[5] = {1, 1, 1, 1, 1}, fw[5] = {1, 1, 1, 1, 1}, lw[5] = {1, 1, 1, 3, 3}, w, h;
  /* under the active phase's plateau, clear of the voltage's rise and fall */
  pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_BOTTOM | PL_POSITION_LEFT | PL_POSITION_INSIDE,
           (c->t_edge[2] - t0) / (t1 - t0) + 0.01, 0.04, 0.04, COL_BG,
           COL_FG, 1, 0, 0, 5, opt, 0.75, 0.75, 1.7, 0.0, black, text, col, fsty, fsc, fw, col, lsty,
           lw, NULL, NULL, NULL, NULL);
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.39, 0.64);
  plwind(t0, t1, i0, i1);
  shade_phases(c, i0, i1);
  plcol0(COL_A);
  plline((PLINT)c->n, c->t, c->i);
  plcol0(COL_FG);
  pllsty(2);
  plwidth(2.5);
  plline((PLINT)c->n, c->t, c->base);
  plwidth(1.5);
  pllsty(1);
  plbox("bcgst", 0, 0, "bcgnstv", 0, 0);
  snprintf(lab, sizeof lab, "current I [%s]", c->iu);
  plmtex("l", 4.2, 0.5, 0.5, lab);
  draw_zoom(c, t0, t1);
}

static void draw_charge(const void *vctx) {
  const trace_ctx *c = vctx;
  double q0, q1, v0, v1;
  cli_plot_range(c->q, c->n, &q0, &q1);
  cli_plot_range(c->v, c->n, &v0, &v1);
  q0 = fmin(q0, 0), v0 = fmin(v0, 0);
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.12, 0.90);
  plwind(q0, q1, v0, v1);
  plbox("bcgnst", 0, 0, "bcgnstv", 0, 0);
  char lab[96], title[200], l0[96], l1[96];
  snprintf(lab, sizeof lab, "film charge q = Q - G ∫ V dt [%s]", c->qu);
  plmtex("b", 3.0, 0.5, 0.5, lab);
  snprintf(lab, sizeof lab, "voltage V [%s]", c->vu);
  plmtex("l", 3.5, 0.5, 0.5, lab);
  const deap_measure_result *m = c->m;
  snprintf(title, sizeof title, "Voltage against charge: Cmax %.4g pF, Cmin %.4g pF, energy %.4g uJ",
           m->capacitance_max_F.value * 1e12, m->capacitance_min_F.value * 1e12,
           m->energy_converted_J.value * 1e6);
  plmtex("t", 1.2, 0.5, 0.5, title);
  pllsty(1);
  plcol0(COL_E);
  plwidth(7);
  plline((PLINT)c->n, c->q, c->v);
  const double C[2] = {m->capacitance_start_F.value, m->capacitance_end_F.value};
  const PLINT col[2] = {COL_C, COL_B};
  for (int k = 0; k < 2; k++) { /* q = C V through the origin */
    const double xs[2] = {0, C[k] * v1 / c->vs * c->qs}, ys[2] = {0, v1};
    plcol0(col[k]);
    pllsty(2);
    plwidth(2.5);
    plline(2, xs, ys);
  }
  pllsty(1);
  plwidth(1.5);
  snprintf(l0, sizeof l0, "q = C V at the active start: %.4g pF", C[0] * 1e12);
  snprintf(l1, sizeof l1, "q = C V at the active end: %.4g pF", C[1] * 1e12);
  const char *text[3] = {"measured cycle", l0, l1};
  PLINT opt[3] = {PL_LEGEND_LINE, PL_LEGEND_LINE, PL_LEGEND_LINE};
  PLINT lc[3] = {COL_E, COL_C, COL_B}, ls[3] = {1, 2, 2}, black[3] = {COL_FG, COL_FG, COL_FG};
  PLFLT lw[3] = {7, 2.5, 2.5}, w, h;
  plcol0(COL_FG);
  pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_BOTTOM | PL_POSITION_RIGHT | PL_POSITION_INSIDE, 0.02, 0.04, 0.08, COL_BG,
           COL_FG, 1, 0, 0, 3, opt, 1.0, 0.9, 2.0, 0.0, black, text, NULL, NULL, NULL, NULL, lc, ls,
           lw, NULL, NULL, NULL, NULL);
}

static double mean_of(const double *x, size_t a, size_t b) {
  double s = 0;
  for (size_t k = a; k < b; k++) s += x[k];
  return b > a ? s / (double)(b - a) : NAN;
}

/* The drawn points (every step-th row) with the charge integrated over every row. */
static void fill_points(trace_ctx *c, const deap_record *rec, size_t step) {
  const deap_measure_result *m = c->m;
  const double *t = rec->time, *v = rec->stretch, *cur = rec->stress;
  /* no quiet rows before the charge: the offset is the tail's, without drift */
  const double t_pre = m->quiet_rows[0] ? mean_of(t, 0, m->quiet_rows[0]) : t[0];
  const double G = isfinite(m->leakage_conductance_S.value) ? m->leakage_conductance_S.value : 0;
  double Q = 0, W = 0, prev = 0;
  for (size_t k = 0; k < rec->n; k++) {
    const double base = m->current_offset_A[0] + m->current_drift_A_per_s * (t[k] - t_pre);
    const double ic = cur[k] - base;
    if (k) {
      Q += 0.5 * (ic + prev) * (t[k] - t[k - 1]);
      W += 0.5 * (v[k] + v[k - 1]) * (t[k] - t[k - 1]);
    }
    prev = ic;
    if (k % step && k + 1 != rec->n) continue;
    c->t[c->n] = t[k] * c->ts;
    c->v[c->n] = v[k] * c->vs;
    c->i[c->n] = cur[k] * c->is;
    c->base[c->n] = base * c->is;
    c->q[c->n++] = (Q - G * W) * c->qs;
  }
}

void cli_plot_measure(cli_plot *pl, const char *path, const deap_measure_options *opt,
                      const deap_measure_result *m) {
  if (!cli_plot_ok(pl)) return;
  deap_read_options ro = deap_read_default_options();
  ro.kind = DEAP_TEST_TRACE;
  ro.shunt_ohm = opt ? opt->shunt_ohm : 0;
  ro.columns = opt ? opt->columns : NULL;
  deap_record *rec = NULL;
  deap_error err;
  deap_error_clear(&err);
  if (deap_record_read(path, &ro, &rec, &err) || rec->n != m->n || rec->n < 2) {
    cli_plot_fail(pl, CLI_EINPUT, "no trace figures: %s", err.message[0] ? err.message : "rows differ");
    deap_record_free(rec);
    return;
  }
  const size_t step = rec->n / MAX_PLOT_POINTS + 1, cap = rec->n / step + 2;
  trace_ctx c = {.m = m, .name = strrchr(path, '/') ? strrchr(path, '/') + 1 : path};
  double *buf = malloc(5 * cap * sizeof *buf);
  if (!buf) {
    cli_plot_fail(pl, CLI_EOUTPUT, "out of memory");
    deap_record_free(rec);
    return;
  }
  c.t = buf, c.v = buf + cap, c.i = buf + 2 * cap, c.base = buf + 3 * cap, c.q = buf + 4 * cap;
  double imax = 0;
  for (size_t k = 0; k < rec->n; k++) imax = fmax(imax, fabs(rec->stress[k]));
  c.vs = prefix(m->voltage_peak_V, "V", c.vu, sizeof c.vu);
  c.is = prefix(imax, "A", c.iu, sizeof c.iu);
  c.zs = prefix(fmax(fabs(m->current_offset_A[0]), fabs(m->current_offset_A[1])), "A", c.zu,
                sizeof c.zu);
  c.qs = prefix(m->charge_start_C.value, "C", c.qu, sizeof c.qu);
  const double *t = rec->time;
  c.ts = t[rec->n - 1] - t[0] < 1 ? 1e3 : 1;
  const double edges[6] = {t[m->quiet_rows[0] ? m->quiet_rows[0] - 1 : 0], t[m->charge_start], t[m->active_start],
                           t[m->active_end], t[m->discharge_end],
                           t[rec->n - m->quiet_rows[1]]};
  for (int k = 0; k < 6; k++) c.t_edge[k] = edges[k] * c.ts;
  fill_points(&c, rec, step);
  char caption[512];
  snprintf(caption, sizeof caption,
           "Bench trace %s: voltage and measured current against time with the phases found "
           "(quiet segments for the current offset, charge and discharge, active phase lines "
           "%ld to %ld); the dashed line is the offset and drift subtracted from the current, "
           "shown beneath on the scale of the offset (%.3g nA before, %.3g nA after, drift %.3g "
           "nA/s).",
           path, m->active_start_line, m->active_end_line,
           m->current_offset_A[0] * 1e9, m->current_offset_A[1] * 1e9,
           m->current_drift_A_per_s * 1e9);
  cli_plot_render(pl, "measure_trace", caption, draw_trace, &c);
  snprintf(caption, sizeof caption,
           "Voltage against the film charge (offset-, drift- and leakage-corrected current "
           "integrated); the dashed lines q = C V give Cmax and Cmin, energy 1/2 (Cmax - Cmin) "
           "V^2 = %.4g uJ.", m->energy_converted_J.value * 1e6);
  cli_plot_render(pl, "measure_charge_voltage", caption, draw_charge, &c);
  free(buf);
  deap_record_free(rec);
}
