/* `--plot DIR` (cli_plot.h): the generator's figures: the cycle in two planes, the sweeps
 * (energy against pre-stretch, the operating area with each limit's boundary, power against
 * frequency) and the distribution of the harvested energy. */
#define _POSIX_C_SOURCE 200809L
#include "cli_plot_internal.h"
#include "cli.h"
#include "figure_data.h"
#include "sim_result_internal.h"
#include "uq_result_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- the generator cycle ---- */

typedef struct cycle_ctx {
  deap_sim_sample *s;
  size_t n, cap;
  int failed;
  int plane; /* 0: stretch-voltage, 1: charge-voltage */
  const char *title;
} cycle_ctx;

static int collect(const deap_sim_sample *s, void *user) {
  cycle_ctx *c = user;
  if (c->n == c->cap) {
    const size_t cap = c->cap ? 2 * c->cap : 512;
    deap_sim_sample *t = realloc(c->s, cap * sizeof *t);
    if (!t) {
      c->failed = 1;
      return 1;
    }
    c->s = t;
    c->cap = cap;
  }
  c->s[c->n++] = *s;
  return 0;
}

static void draw_cycle(const void *vctx) {
  const cycle_ctx *c = vctx;
  double *x = malloc(2 * c->n * sizeof *x);
  if (!x) return;
  double *y = x + c->n;
  for (size_t i = 0; i < c->n; i++) {
    x[i] = c->plane ? c->s[i].charge_C * 1e9 : c->s[i].stretch;
    y[i] = c->s[i].voltage_V / 1e3;
  }
  double x0, x1, y0, y1;
  cli_plot_range(x, c->n, &x0, &x1);
  cli_plot_range(y, c->n, &y0, &y1);
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.12, 0.90);
  plwind(x0, x1, y0, y1);
  plbox("bcgnst", 0, 0, "bcgnstv", 0, 0);
  plmtex("b", 3.0, 0.5, 0.5, c->plane ? "charge Q [nC]" : "stretch #gl [-]");
  plmtex("l", 3.5, 0.5, 0.5, "film voltage V [kV]");
  plmtex("t", 1.2, 0.5, 0.5, c->title);
  const char *names[] = {"stretch (no voltage)", "active (under voltage)", "return"};
  const PLINT col[] = {COL_DATA, COL_MODEL, COL_A};
  const int sym[] = {0, 0, 0};
  plwidth(3);
  for (size_t i = 0; i + 1 < c->n; i++) {
    const int ph = c->s[i + 1].phase;
    plcol0(col[ph >= 0 && ph < 3 ? ph : 0]);
    pljoin(x[i], y[i], x[i + 1], y[i + 1]);
  }
  plwidth(1.5);
  plcol0(COL_FG);
  cli_plot_legend(3, names, col, sym, PL_POSITION_BOTTOM | PL_POSITION_RIGHT);
  free(x);
}

void cli_plot_cycle(cli_plot *pl, const deap_material *mat, const deap_scene *scene,
                    const deap_sim_options *base) {
  if (!pl || !cli_plot_ok(pl)) return;
  deap_sim_options o = base ? *base : deap_sim_default_options();
  cycle_ctx c = {0};
  o.trajectory = collect;
  o.user_data = &c;
  deap_sim_result *r = calloc(1, sizeof *r);
  deap_error err;
  deap_error_clear(&err);
  const int rc = r ? deap_simulate(mat, scene, &o, r, &err) : DEAP_ENOMEM;
  if ((rc && rc != DEAP_EUNSTABLE) || c.failed || c.n < 2) {
    fprintf(stderr,
            "deapfit: --plot: no cycle figure: the simulation with a trajectory failed "
            "(%s)\n",
            rc ? err.message : "no samples");
  } else {
    char title[256], caption[384];
    snprintf(title, sizeof title, "%.40s: harvested %.4g mJ per cycle, %.4g mW", scene->name,
             r->energy_harvested_J * 1e3, r->power_W * 1e3);
    c.title = title;
    cli_plot_note(pl,
                  "cycle (%s): energy converted %.6g mJ, harvested %.6g mJ, power %.6g mW at "
                  "%.4g Hz, stretch %.4g .. %.4g, Cmax %.4g pF, Cmin %.4g pF",
                  scene->name, r->energy_converted_J * 1e3, r->energy_harvested_J * 1e3,
                  r->power_W * 1e3, 1 / r->period_s, r->stretch_min, r->stretch_max,
                  r->capacitance_max_F * 1e12, r->capacitance_min_F * 1e12);
    snprintf(caption, sizeof caption,
             "Generator cycle of scene '%s' in the stretch-voltage plane, coloured by phase "
             "(%zu samples)%s.",
             scene->name, c.n, r->completed ? "" : "; the cycle stopped early");
    cli_plot_render(pl, "cycle_stretch_voltage", caption, draw_cycle, &c);
    c.plane = 1;
    snprintf(caption, sizeof caption,
             "The same cycle in the charge-voltage plane: the enclosed area is the electrical "
             "energy converted per cycle (%.4g mJ).",
             r->energy_converted_J * 1e3);
    cli_plot_render(pl, "cycle_charge_voltage", caption, draw_cycle, &c);
  }
  free(c.s);
  free(r);
}

/* ---- sweeps: energy against pre-stretch (paper figure 5), power against frequency ---- */

typedef struct sweep_ctx {
  double x[256], y[256];
  size_t n;
  int log_x;
  const char *xlabel, *ylabel, *title;
} sweep_ctx;

static void draw_sweep(const void *vctx) {
  const sweep_ctx *c = vctx;
  double x0, x1, y0, y1;
  cli_plot_range(c->x, c->n, &x0, &x1);
  cli_plot_range(c->y, c->n, &y0, &y1);
  if (c->log_x) x0 = c->x[0], x1 = c->x[c->n - 1];
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.12, 0.90);
  plwind(x0, x1, fmin(0, y0), y1);
  plbox(c->log_x ? "bcglnst" : "bcgnst", 0, 0, "bcgnstv", 0, 0);
  plmtex("b", 3.0, 0.5, 0.5, c->xlabel);
  plmtex("l", 3.5, 0.5, 0.5, c->ylabel);
  plmtex("t", 1.2, 0.5, 0.5, c->title);
  plcol0(COL_MODEL);
  plwidth(2.5);
  plline((PLINT)c->n, c->x, c->y);
  plssym(0, 1.0);
  plpoin((PLINT)c->n, c->x, c->y, 17);
  plwidth(1.5);
}

static int column(const deap_table *t, const char *name) {
  for (size_t j = 0; j < t->n_cols; j++)
    if (!strcmp(t->columns[j], name)) return (int)j;
  return -1;
}

static double cell(const deap_table *t, size_t i, int j) {
  return j >= 0 ? t->data[i * t->n_cols + (size_t)j] : NAN;
}

/* One sweep as a curve of ycol (times scale) against xcol; infeasible points (NAN) left out. */
static void sweep_curve(cli_plot *pl, const deap_table *t, const char *xcol, const char *ycol,
                        double scale, sweep_ctx *c, const char *stem, const char *caption) {
  const int jx = column(t, xcol), jy = column(t, ycol);
  c->n = 0;
  for (size_t i = 0; jx >= 0 && jy >= 0 && i < t->n_rows && c->n < 256; i++) {
    const double x = cell(t, i, jx), y = cell(t, i, jy);
    if (!isfinite(x) || !isfinite(y) || (c->log_x && !(x > 0))) continue;
    c->x[c->n] = c->log_x ? log10(x) : x;
    c->y[c->n++] = y * scale;
  }
  if (c->n >= 2) cli_plot_render(pl, stem, caption, draw_sweep, c);
  else fprintf(stderr, "deapfit: --plot: no %s figure: fewer than 2 feasible points\n", stem);
}

/* ---- the operating area in the (lp, lact) plane (paper figure 4) ---- */

typedef struct area_ctx {
  const deap_table *t;
  size_t nx, ny;         /* pre-stretch and stretch points; row = ix * ny + iy */
  double *f;             /* nx * ny scratch for one margin */
  double op[2];          /* the scene's operating point (lp, lact) */
  double field_MV_per_m; /* the poling field at lmax */
  double lmax_rupture;   /* sqrt of the rupture area stretch */
} area_ctx;

enum { N_AREA_LIMITS = 4 };
static const char *const area_margin[N_AREA_LIMITS] = {"margin_rupture", "margin_breakdown",
                                                       "margin_pull_in", "margin_loss_of_tension"};
static const char *const area_label[N_AREA_LIMITS] = {
    "rupture", "dielectric breakdown", "pull-in",
    "loss of tension"};
static const PLINT area_colour[N_AREA_LIMITS] = {COL_MODEL, COL_A, COL_B, COL_D};
static const PLINT area_style[N_AREA_LIMITS] = {1, 2, 1, 3};
static const PLINT area_hatch_pattern[N_AREA_LIMITS] = {3, 4, 1, 2}; /* 45, -45 deg, -, | */

/* Margin j on the grid into c->f, NAN replaced by the nearest finite value along the stretch
 * axis (a point refused at its start has no pull-in or tension margin); 1 if none is finite,
 * 0 if the margin never changes sign (no boundary in the range). */
static int margin_grid(const area_ctx *c, int j) {
  int neg = 0, pos = 0;
  for (size_t ix = 0; ix < c->nx; ix++)
    for (size_t iy = 0; iy < c->ny; iy++) {
      double v = cell(c->t, ix * c->ny + iy, j);
      for (size_t d = 1; !isfinite(v) && d < c->ny; d++) {
        if (iy >= d) v = cell(c->t, ix * c->ny + iy - d, j);
        if (!isfinite(v) && iy + d < c->ny) v = cell(c->t, ix * c->ny + iy + d, j);
      }
      c->f[ix * c->ny + iy] = isfinite(v) ? v : 1;
      neg |= v < 0;
      pos |= v >= 0;
    }
  return neg && pos;
}

static PLFLT grid_at(PLINT ix, PLINT iy, PLPointer data) {
  const area_ctx *c = data;
  return c->f[(size_t)ix * c->ny + (size_t)iy];
}

static void area_axes(const area_ctx *c, double *xg, double *yg, double w[4]) {
  for (size_t ix = 0; ix < c->nx; ix++) xg[ix] = cell(c->t, ix * c->ny, 0);
  for (size_t iy = 0; iy < c->ny; iy++) yg[iy] = cell(c->t, iy, 1);
  w[0] = fmin(xg[0], c->op[0]), w[1] = fmax(xg[c->nx - 1], c->op[0]);
  w[2] = fmin(yg[0], c->op[1]), w[3] = fmax(yg[c->ny - 1], c->op[1]);
  const double px = 0.03 * (w[1] - w[0]), py = 0.03 * (w[3] - w[2]);
  w[0] -= px, w[1] += px, w[2] -= py, w[3] += 11 * py; /* the legend above the curves */
}

/* The grid's whole rectangle pale: what no limit's hatch covers is the operating area. */
static void area_background(const area_ctx *c, const double *xg, const double *yg) {
  const double xs[4] = {xg[0], xg[c->nx - 1], xg[c->nx - 1], xg[0]};
  const double ys[4] = {yg[0], yg[0], yg[c->ny - 1], yg[c->ny - 1]};
  plcol0(COL_PALE);
  plpsty(0);
  plfill(4, xs, ys);
}

/* The infeasible side of a limit (its margin < 0, in c->f) hatched in colour with pattern: the
 * region is bounded by the same interpolated zero contour as the limit's line, not by cells. */
static void area_hatch(const area_ctx *c, PLcGrid *grid, PLINT colour, PLINT pattern) {
  const PLFLT **rows = malloc(c->nx * sizeof *rows);
  if (!rows) return;
  for (size_t ix = 0; ix < c->nx; ix++) rows[ix] = c->f + ix * c->ny;
  plpsty(pattern);
  plwidth(1);
  plshade(rows, (PLINT)c->nx, (PLINT)c->ny, NULL, grid->xg[0], grid->xg[c->nx - 1], grid->yg[0],
          grid->yg[c->ny - 1], -HUGE_VAL, 0, 0, (PLFLT)colour, 1, 0, 0, 0, 0, plfill, 1, pltr1,
          grid);
  plpsty(0);
  free(rows);
}

static void draw_area(const void *vctx) {
  const area_ctx *c = vctx;
  double *xg = malloc((c->nx + c->ny) * sizeof *xg), w[4];
  if (!xg) return;
  double *yg = xg + c->nx;
  area_axes(c, xg, yg, w);
  plcol0(COL_FG);
  plvpor(0.09, 0.96, 0.12, 0.90);
  plwind(w[0], w[1], w[2], w[3]);
  area_background(c, xg, yg);
  PLcGrid grid = {.xg = xg, .yg = yg, .nx = (PLINT)c->nx, .ny = (PLINT)c->ny};
  const PLFLT level[1] = {0};
  const char *text[N_AREA_LIMITS + 2];
  char lab[N_AREA_LIMITS][96];
  PLINT opt[N_AREA_LIMITS + 2], col[N_AREA_LIMITS + 2], lsty[N_AREA_LIMITS + 2];
  PLINT fsty[N_AREA_LIMITS + 2], scol[N_AREA_LIMITS + 2],
      snum[N_AREA_LIMITS + 2];
  PLFLT lw[N_AREA_LIMITS + 2], fsc[N_AREA_LIMITS + 2], fw[N_AREA_LIMITS + 2],
      ssc[N_AREA_LIMITS + 2];
  const char *sym[N_AREA_LIMITS + 2];
  for (int k = 0; k < N_AREA_LIMITS + 2; k++) {
    opt[k] = PL_LEGEND_LINE, lsty[k] = 1, lw[k] = 3, fsty[k] = 0;
    fsc[k] = 1, fw[k] = 1, scol[k] = COL_FG, ssc[k] = 1.4, snum[k] = 1, sym[k] = "★";
  }
  for (int k = 0; k < N_AREA_LIMITS; k++) {
    const int any = margin_grid(c, column(c->t, area_margin[k]));
    if (k == 0)
      snprintf(lab[k], sizeof lab[k], "rupture (#gl#dp#u #gl#dact#u = %.3g)%s", c->lmax_rupture,
               any ? ", beyond hatched" : " (not reached)");
    else snprintf(lab[k], sizeof lab[k], "%s%s", area_label[k], any ? ", beyond hatched" : " (not reached)");
    text[k] = lab[k], col[k] = area_colour[k], lsty[k] = area_style[k];
    opt[k] = PL_LEGEND_LINE | PL_LEGEND_COLOR_BOX, fsty[k] = area_hatch_pattern[k];
    if (!any) continue;
    area_hatch(c, &grid, area_colour[k], area_hatch_pattern[k]);
    plcol0(area_colour[k]);
    pllsty(area_style[k]);
    plwidth(3);
    plfcont(grid_at, (PLPointer)c, (PLINT)c->nx, (PLINT)c->ny, 1, (PLINT)c->nx, 1, (PLINT)c->ny,
            level, 1, pltr1, &grid);
  }
  pllsty(1);
  plwidth(1.5);
  const int n = N_AREA_LIMITS + 2;
  text[n - 2] = "operating area (no hatch: every margin > 0)", opt[n - 2] = PL_LEGEND_COLOR_BOX;
  col[n - 2] = COL_PALE, fsty[n - 2] = 0;
  text[n - 1] = "the scene's operating point", opt[n - 1] = PL_LEGEND_SYMBOL, col[n - 1] = COL_FG;
  plcol0(COL_FG);
  plstring(1, &c->op[0], &c->op[1], "★");
  plbox("bcgnst", 0, 0, "bcgnstv", 0, 0);
  plmtex("b", 3.0, 0.5, 0.5, "pre-stretch #gl#dp#u [-]");
  plmtex("l", 3.0, 0.5, 0.5, "active stretch #gl#dact#u = #gl#dmax#u / #gl#dp#u [-]");
  char title[160];
  snprintf(title, sizeof title, "Operating area and failure limits at %.4g MV/m at #gl#dmax#u "
           "(paper fig. 4)", c->field_MV_per_m);
  plmtex("t", 1.2, 0.5, 0.5, title);
  PLFLT lw_, lh_;
  pllegend(&lw_, &lh_, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_TOP | PL_POSITION_RIGHT | PL_POSITION_INSIDE, 0.02, 0.03, 0.08, COL_BG,
           COL_FG, 1, 0, 0, n, opt, 1.0, 0.9, 2.0, 0.0, scol, text, col, fsty, fsc, fw, col, lsty,
           lw, scol, ssc, snum, sym);
  free(xg);
}

static void area_figure(cli_plot *pl, const deap_table *t, const deap_scene *scene) {
  size_t ny = 0;
  while (ny < t->n_rows && cell(t, ny, 0) == cell(t, 0, 0)) ny++;
  if (ny < 2 || t->n_rows % ny || t->n_rows / ny < 2) {
    fprintf(stderr, "deapfit: --plot: no operating-area figure: the sweep is not a grid of at "
                    "least 2 x 2 points\n");
    return;
  }
  area_ctx c = {.t = t, .nx = t->n_rows / ny, .ny = ny, .op = {scene->prestretch,
                                                               scene->stretch_act}};
  const double lmax = deap_scene_lmax(scene);
  c.field_MV_per_m = scene->voltage_V * lmax * lmax / scene->thickness_m / 1e6;
  c.lmax_rupture = sqrt(scene->rupture_area_stretch);
  c.f = malloc(t->n_rows * sizeof *c.f);
  if (!c.f) {
    cli_plot_fail(pl, CLI_EOUTPUT, "out of memory");
    return;
  }
  size_t feasible = 0;
  const int jf = column(t, "feasible");
  for (size_t i = 0; i < t->n_rows; i++) feasible += cell(t, i, jf) > 0.5;
  char caption[512];
  snprintf(caption, sizeof caption,
           "Operating area in the (pre-stretch, active stretch) plane: the boundary where each "
           "limit's margin crosses 0 (interpolated on a %zu x %zu grid) and the infeasible side "
           "of each limit hatched in its colour, up to that boundary; the pale unhatched region "
           "is the operating area (%zu of %zu grid points feasible), poled at the scene's %.4g MV/m at lmax; the star is the scene (lp %.4g, lact "
           "%.4g).", c.nx, c.ny, feasible, t->n_rows, c.field_MV_per_m, c.op[0], c.op[1]);
  cli_plot_render(pl, "sweep_area", caption, draw_area, &c);
  free(c.f);
}

void cli_plot_sweep_table(cli_plot *pl, deap_sweep_kind kind, const deap_table *t,
                          const deap_scene *scene) {
  if (!cli_plot_ok(pl)) return;
  if (kind == DEAP_SWEEP_AREA) {
    area_figure(pl, t, scene);
  } else if (kind == DEAP_SWEEP_PRESTRETCH) {
    sweep_ctx c = {.xlabel = "pre-stretch #gl#dp#u [-]",
                   .ylabel = "energy harvested [mJ per cycle]",
                   .title =
                       "Energy against pre-stretch (rupture limit, breakdown field; paper fig. 5)"};
    sweep_curve(pl, t, "prestretch", "energy_harvested_J", 1e3, &c, "sweep_prestretch",
                "Energy harvested per cycle against the pre-stretch, each point stretched to the "
                "rupture limit and poled at the breakdown field (the paper's figure 5).");
  } else {
    sweep_ctx f = {.log_x = 1,
                   .xlabel = "cycle frequency f [Hz] (log scale)",
                   .ylabel = "power [mW]",
                   .title = "Power against cycle frequency"};
    sweep_curve(pl, t, "frequency_Hz", "power_W", 1e3, &f, "sweep_frequency",
                "Harvested power against the cycle frequency (viscous losses grow with the "
                "rate).");
  }
}

void cli_plot_sweeps(cli_plot *pl, const deap_material *mat, const deap_scene *scene) {
  static const deap_sweep_kind kinds[] = {DEAP_SWEEP_AREA, DEAP_SWEEP_PRESTRETCH,
                                          DEAP_SWEEP_FREQUENCY};
  static const char *const names[] = {"operating-area", "pre-stretch", "frequency"};
  const deap_sweep_options so = deap_sweep_default_options();
  for (size_t k = 0; k < sizeof kinds / sizeof kinds[0] && cli_plot_ok(pl); k++) {
    deap_table t = {0};
    deap_error err;
    deap_error_clear(&err);
    if (deap_sweep(mat, scene, kinds[k], &so, &t, &err))
      fprintf(stderr, "deapfit: --plot: no %s figure: %s\n", names[k], err.message);
    else cli_plot_sweep_table(pl, kinds[k], &t, scene);
    deap_table_free(&t);
  }
}

/* ---- the distribution of the harvested energy (Monte Carlo, delta method) ---- */

int cli_plot_uq_prepare(cli_plot_uq *keep, deap_uq_options *opt) {
  if (!keep || opt->n_samples <= 0) return 0;
  keep->samples = malloc((size_t)opt->n_samples * DEAP_UQ_N_OUTPUTS * sizeof *keep->samples);
  opt->samples = keep->samples;
  return keep->samples ? 0 : -1;
}

void cli_plot_uq_free(cli_plot_uq *keep) {
  if (!keep) return;
  free(keep->res);
  free(keep->samples);
  free(keep->dist);
  keep->res = NULL;
  keep->samples = NULL;
  keep->dist = NULL;
}

#define MAX_BINS 80
#define SQRT_2PI 2.5066282746310002

typedef struct energy_ctx {
  const deap_uq_output *o;
  double scale;         /* J -> the axis unit */
  const char *unit;     /* "mJ", "uJ" */
  double lo, w;         /* first bin's left edge and bin width, axis unit */
  int n_bins;
  double density[DEAP_SAMPLE_FAILED][MAX_BINS]; /* per axis unit, by fate, stacked */
  size_t fate[DEAP_N_SAMPLE_FATES];             /* samples of each fate */
  const double *samples;                        /* n_samples rows (the rug) */
  size_t n;             /* valid samples */
  size_t n_out;         /* of them outside the axis (a long tail) */
  int n_samples;
  size_t n_failed;      /* failed to simulate (the report's count) */
  size_t n_not_run;     /* never run: the Monte Carlo stopped early */
  int has_ci;           /* a Monte Carlo 95 % interval exists */
} energy_ctx;

static void vline(double x, double y1, PLINT col, PLINT style) {
  const double xs[2] = {x, x}, ys[2] = {0, y1};
  plcol0(col);
  pllsty(style);
  plline(2, xs, ys);
  pllsty(1);
}

static void draw_energy(const void *vctx) {
  const energy_ctx *c = vctx;
  const deap_uq_output *o = c->o;
  const double s = c->scale, mu = o->value * s, sd = o->sd_delta * s;
  double x0 = c->lo, x1 = c->lo + c->n_bins * c->w, ymax = 0;
  if (isfinite(sd) && sd > 0) x0 = fmin(x0, mu - 4 * sd), x1 = fmax(x1, mu + 4 * sd);
  for (int b = 0; b < c->n_bins; b++)
    ymax = fmax(ymax, c->density[0][b] + c->density[1][b] + c->density[2][b]);
  if (isfinite(sd) && sd > 0) ymax = fmax(ymax, 1 / (sd * SQRT_2PI));
  ymax *= 1.9; /* room for the legend */
  plcol0(COL_FG);
  plvpor(0.12, 0.96, 0.12, 0.90);
  plwind(x0, x1, 0, ymax);
  static const PLINT fate_col[DEAP_SAMPLE_FAILED] = {COL_LIGHT, COL_PALE_BLUE, COL_PALE_ORANGE};
  for (int b = 0; b < c->n_bins; b++) { /* stacked: within, crossed a limit, slack */
    double y = 0;
    for (int f = 0; f < DEAP_SAMPLE_FAILED; f++) {
      if (!(c->density[f][b] > 0)) continue;
      const double l = c->lo + b * c->w, xs[4] = {l, l + c->w, l + c->w, l},
                   ys[4] = {y, y, y + c->density[f][b], y + c->density[f][b]};
      plcol0(fate_col[f]);
      plfill(4, xs, ys);
      plcol0(COL_DATA);
      plline(4, xs, ys);
      y += c->density[f][b];
    }
  }
  /* a rug: one tick per sample at its energy, so that a sparse tail (which sets the interval)
   * is seen although its bars are too low to see */
  static const PLINT rug_col[DEAP_SAMPLE_FAILED] = {COL_DATA, COL_B, COL_MODEL};
  for (int i = 0; i < c->n_samples; i++) {
    const double *row = c->samples + (size_t)i * DEAP_UQ_N_OUTPUTS;
    const deap_sample_fate f = deap_figure_sample_fate(row);
    const double e = row[DEAP_UQ_ENERGY_HARVESTED] * s;
    if (f == DEAP_SAMPLE_FAILED || e < x0 || e > x1) continue;
    const double xs[2] = {e, e}, ys[2] = {0, 0.04 * ymax};
    plcol0(rug_col[f]);
    plline(2, xs, ys);
  }
  enum { NPDF = 300 };
  double px[NPDF], py[NPDF];
  const int normal = isfinite(sd) && sd > 0;
  for (int i = 0; normal && i < NPDF; i++) {
    px[i] = x0 + (x1 - x0) * i / (NPDF - 1);
    const double z = (px[i] - mu) / sd;
    py[i] = exp(-0.5 * z * z) / (sd * SQRT_2PI);
  }
  plwidth(3);
  if (normal) {
    plcol0(COL_MODEL);
    plline(NPDF, px, py);
  }
  if (c->has_ci) {
    vline(o->ci95_mc[0] * s, ymax / 1.9, COL_A, 2);
    vline(o->ci95_mc[1] * s, ymax / 1.9, COL_A, 2);
  }
  vline(mu, ymax / 1.9, COL_FG, 1);
  plwidth(1.5);
  plcol0(COL_FG);
  plbox("bcgnst", 0, 0, "bcgnstv", 0, 0);
  char xl[96], yl[96], title[200], lab[6][128];
  snprintf(xl, sizeof xl, "energy harvested per cycle [%s]", c->unit);
  snprintf(yl, sizeof yl, "probability density [1/%s]", c->unit);
  plmtex("b", 3.0, 0.5, 0.5, xl);
  plmtex("l", 4.2, 0.5, 0.5, yl);
  if (c->has_ci)
    snprintf(title, sizeof title, "Energy harvested: %.4g %s, 95 %% interval [%.4g, %.4g] %s", mu,
             c->unit, o->ci95_mc[0] * s, o->ci95_mc[1] * s, c->unit);
  else
    snprintf(title, sizeof title, "Energy harvested: %.4g %s, no 95 %% interval (too few samples)",
             mu, c->unit);
  plmtex("t", 1.2, 0.5, 0.5, title);
  snprintf(lab[0], sizeof lab[0], "within every limit: %zu", c->fate[DEAP_SAMPLE_WITHIN]);
  snprintf(lab[1], sizeof lab[1], "cross rupture, breakdown or pull-in: %zu",
           c->fate[DEAP_SAMPLE_CROSSED]);
  snprintf(lab[2], sizeof lab[2], "lose tension (film slack): %zu", c->fate[DEAP_SAMPLE_SLACK]);
  if (c->n_not_run)
    snprintf(lab[3], sizeof lab[3], "failed to simulate: %zu of %d; %zu not run (stopped early)",
             c->n_failed, c->n_samples, c->n_not_run);
  else if (c->n_out)
    snprintf(lab[3], sizeof lab[3], "failed to simulate: %zu of %d; off the axis: %zu",
             c->n_failed, c->n_samples, c->n_out);
  else snprintf(lab[3], sizeof lab[3], "failed to simulate (not drawn): %zu of %d",
                c->n_failed, c->n_samples);
  snprintf(lab[4], sizeof lab[4], "delta method: normal, sd %.3g %s", sd, c->unit);
  snprintf(lab[5], sizeof lab[5], "%sfitted value (black) %.4g %s",
           c->has_ci ? "95 % interval (dashed); " : "", mu, c->unit);
  const char *text[7] = {lab[0], lab[1], lab[2], lab[3], lab[4], lab[5], NULL};
  PLINT opt[6] = {PL_LEGEND_COLOR_BOX, PL_LEGEND_COLOR_BOX, PL_LEGEND_COLOR_BOX, PL_LEGEND_NONE,
                  PL_LEGEND_LINE, PL_LEGEND_LINE};
  PLINT col[6] = {COL_DATA, COL_DATA, COL_DATA, COL_FG, COL_MODEL, COL_A};
  PLINT fcol[6] = {COL_LIGHT, COL_PALE_BLUE, COL_PALE_ORANGE, 0, 0, 0};
  const PLINT black[6] = {COL_FG, COL_FG, COL_FG, COL_FG, COL_FG, COL_FG};
  PLINT fsty[6] = {0}, lsty[6] = {1, 1, 1, 1, 1, 2};
  if (!c->has_ci) col[5] = COL_FG, lsty[5] = 1; /* the value's line only */
  PLFLT fsc[6] = {1, 1, 1, 1, 1, 1}, fw[6] = {1, 1, 1, 1, 1, 1}, lw[6] = {1, 1, 1, 1, 3, 3}, w, h;
  pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_TOP | PL_POSITION_RIGHT | PL_POSITION_INSIDE, 0.02, 0.03, 0.08, COL_BG,
           COL_FG, 1, 0, 0, 6, opt, 1.0, 0.9, 2.0, 0.0, black, text, fcol, fsty, fsc, fw, col, lsty,
           lw, NULL, NULL, NULL, NULL);
}

static int cmp_double(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* The interquartile range of the finite harvested energies (J); NAN when out of memory. */
static double energy_iqr(const double *samples, int n_samples) {
  double *v = malloc((size_t)n_samples * sizeof *v);
  size_t m = 0;
  for (int i = 0; v && i < n_samples; i++) {
    const double e = samples[(size_t)i * DEAP_UQ_N_OUTPUTS + DEAP_UQ_ENERGY_HARVESTED];
    if (isfinite(e)) v[m++] = e;
  }
  if (!v || m < 4) {
    free(v);
    return NAN;
  }
  qsort(v, m, sizeof *v, cmp_double);
  const double q = v[(3 * m) / 4] - v[m / 4];
  free(v);
  return q;
}

void cli_plot_energy(cli_plot *pl, const deap_uq_result *r, const double *samples) {
  if (!cli_plot_ok(pl) || !r || !samples || r->n_samples < 2) return;
  const deap_uq_output *o = &r->out[DEAP_UQ_ENERGY_HARVESTED];
  energy_ctx c = {.o = o, .n_samples = r->n_samples, .samples = samples};
  double lo = INFINITY, hi = -INFINITY;
  for (int i = 0; i < r->n_samples; i++) {
    const double e = samples[(size_t)i * DEAP_UQ_N_OUTPUTS + DEAP_UQ_ENERGY_HARVESTED];
    if (isfinite(e)) lo = fmin(lo, e), hi = fmax(hi, e), c.n++;
  }
  /* the axis: the 95 % interval and 4 delta sd about the value, half the interval's width more
   * each side; a longer tail is counted, not drawn */
  const double wci = o->ci95_mc[1] - o->ci95_mc[0], sd4 = 4 * o->sd_delta;
  double a0 = o->ci95_mc[0] - 0.5 * wci, a1 = o->ci95_mc[1] + 0.5 * wci;
  if (isfinite(sd4)) a0 = fmin(a0, o->value - sd4), a1 = fmax(a1, o->value + sd4);
  if (a1 > a0) lo = fmax(lo, a0), hi = fmin(hi, a1);
  if (c.n < 2 || !(hi > lo) || !isfinite(o->value)) {
    fprintf(stderr, "deapfit: --plot: no energy-distribution figure: fewer than 2 distinct "
                    "Monte Carlo energies\n");
    return;
  }
  const double big = fmax(fabs(lo), fabs(hi));
  c.scale = big >= 1e-3 ? 1e3 : 1e6;
  c.unit = big >= 1e-3 ? "mJ" : "uJ";
  /* Freedman-Diaconis bins (width 2 IQR / n^(1/3)), 10 to MAX_BINS over the axis */
  const double fd = 2 * energy_iqr(samples, r->n_samples) / cbrt((double)c.n);
  c.n_bins = fd > 0 ? (int)fmin(MAX_BINS, fmax(10, ceil((hi - lo) / fd))) : 10;
  c.lo = lo * c.scale;
  c.w = (hi - lo) * c.scale / c.n_bins;
  for (int i = 0; i < r->n_samples; i++) {
    const double *row = samples + (size_t)i * DEAP_UQ_N_OUTPUTS;
    const deap_sample_fate fate = deap_figure_sample_fate(row);
    c.fate[fate]++;
    const double e = row[DEAP_UQ_ENERGY_HARVESTED] * c.scale;
    if (fate == DEAP_SAMPLE_FAILED) continue;
    if (e < c.lo || e > c.lo + c.n_bins * c.w * (1 + 1e-12)) {
      c.n_out++;
      continue;
    }
    const int b = (int)fmin(c.n_bins - 1, floor((e - c.lo) / c.w));
    c.density[fate][b] += 1 / ((double)c.n * c.w);
  }
  /* a Monte Carlo that stopped early (too many failures for an interval) leaves samples that
   * never ran: they are neither failures nor energies, and there is no interval */
  const size_t n_failed = r->stopped_early ? (size_t)r->n_failed : c.fate[DEAP_SAMPLE_FAILED];
  const size_t n_not_run = c.fate[DEAP_SAMPLE_FAILED] - n_failed;
  const int has_ci = !r->stopped_early && !o->too_few_samples && isfinite(o->ci95_mc[0]);
  c.n_failed = n_failed;
  c.n_not_run = n_not_run;
  c.has_ci = has_ci;
  char ci[200], not_run[120] = "";
  if (has_ci)
    snprintf(ci, sizeof ci, "the 95 %% interval [%.4g, %.4g] %s of every sample that simulated",
             o->ci95_mc[0] * c.scale, o->ci95_mc[1] * c.scale, c.unit);
  else
    snprintf(ci, sizeof ci, "no 95 %% interval: fewer than %.0f %% of the samples simulated",
             100 * DEAP_UQ_MIN_SAMPLE_SHARE);
  if (n_not_run)
    snprintf(not_run, sizeof not_run, ", %zu not run (the Monte Carlo stopped early)", n_not_run);
  char caption[1024];
  snprintf(caption, sizeof caption,
           "Distribution of the energy harvested per cycle: histogram (density, stacked) of %zu "
           "Monte Carlo samples that simulated: %zu within every limit, %zu crossing rupture, "
           "breakdown or pull-in, %zu losing tension; %zu failed to simulate (of %d%s), %zu in a "
           "tail beyond the axis; a tick at the foot for each sample (the sparse tail); the delta "
           "method's normal (value %.4g %s, sd %.3g %s) and %s.",
           c.n, c.fate[DEAP_SAMPLE_WITHIN], c.fate[DEAP_SAMPLE_CROSSED], c.fate[DEAP_SAMPLE_SLACK],
           n_failed, r->n_samples, not_run, c.n_out, o->value * c.scale, c.unit,
           o->sd_delta * c.scale, c.unit, ci);
  if (has_ci)
    cli_plot_note(pl, "energy harvested %.6g %s, 95 %% interval [%.6g, %.6g] %s (%zu Monte Carlo "
                  "samples), delta-method sd %.4g %s", o->value * c.scale, c.unit,
                  o->ci95_mc[0] * c.scale, o->ci95_mc[1] * c.scale, c.unit, c.n,
                  o->sd_delta * c.scale, c.unit);
  else
    cli_plot_note(pl, "energy harvested %.6g %s, %s (%zu Monte Carlo samples simulated), "
                  "delta-method sd %.4g %s", o->value * c.scale, c.unit, ci, c.n,
                  o->sd_delta * c.scale, c.unit);
  cli_plot_render(pl, "energy_distribution", caption, draw_energy, &c);
}
