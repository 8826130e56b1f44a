/* `--plot DIR` (cli_plot.h): PLplot figures, PNG and SVG, and index.html. */
#define _POSIX_C_SOURCE 200809L
#include "cli_plot_internal.h"
#include "cli.h"
#include "figure_data.h"
#include "sim_result_internal.h"

#include <errno.h>
#include <math.h>
#include <plplot.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define MAX_FIGURES 48

typedef struct figure {
  char stem[64];
  char caption[512];
} figure;

struct cli_plot {
  char dir[900];
  char title[256];
  int force, status;
  size_t n_fig;
  figure fig[MAX_FIGURES];
  char *notes; /* '\n'-separated key numbers */
  size_t notes_len;
  char *params; /* the parameter table (HTML), or NULL */
};

static const PLINT cmap_r[] = {255, 0, 150, 213, 0, 230, 0, 204, 86, 200, 170, 205, 228, 246};
static const PLINT cmap_g[] = {255, 0, 150, 94, 114, 159, 158, 121, 180, 235, 170, 226, 228, 200};
static const PLINT cmap_b[] = {255, 0, 150, 0, 178, 0, 115, 167, 233, 215, 170, 247, 228, 170};
#define N_COLOURS ((PLINT)(sizeof cmap_r / sizeof cmap_r[0]))

int cli_plot_ok(const cli_plot *pl) { return pl && pl->status == CLI_OK; }

void cli_plot_fail(cli_plot *pl, int code, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  fprintf(stderr, "deapfit: --plot: ");
  vfprintf(stderr, fmt, ap);
  fprintf(stderr, "\n");
  va_end(ap);
  if (pl->status == CLI_OK) pl->status = code;
}

cli_plot *cli_plot_open(const char *dir, int force, const char *title) {
  if (mkdir(dir, 0777) != 0 && errno != EEXIST) {
    fprintf(stderr, "deapfit: --plot: cannot create the directory %s: %s\n", dir, strerror(errno));
    return NULL;
  }
  struct stat st;
  if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode)) {
    fprintf(stderr, "deapfit: --plot: %s is not a directory\n", dir);
    return NULL;
  }
  cli_plot *pl = calloc(1, sizeof *pl);
  if (!pl) return NULL;
  snprintf(pl->dir, sizeof pl->dir, "%s", dir);
  snprintf(pl->title, sizeof pl->title, "%s", title);
  pl->force = force;
  return pl;
}

void cli_plot_note(cli_plot *pl, const char *fmt, ...) {
  if (!pl) return;
  va_list ap;
  va_start(ap, fmt);
  const int n = vsnprintf(NULL, 0, fmt, ap);
  va_end(ap);
  char *s = n < 0 ? NULL : realloc(pl->notes, pl->notes_len + (size_t)n + 2);
  if (!s) return;
  pl->notes = s;
  va_start(ap, fmt);
  vsnprintf(s + pl->notes_len, (size_t)n + 1, fmt, ap);
  va_end(ap);
  pl->notes_len += (size_t)n;
  s[pl->notes_len++] = '\n';
  s[pl->notes_len] = '\0';
}

void cli_plot_html(cli_plot *pl, const char *html) {
  if (!pl) return;
  const size_t have = pl->params ? strlen(pl->params) : 0, add = strlen(html);
  char *s = realloc(pl->params, have + add + 1);
  if (!s) return;
  memcpy(s + have, html, add + 1);
  pl->params = s;
}

static int file_exists(const char *path) {
  struct stat st;
  return stat(path, &st) == 0;
}

/* One device: draw into a temporary beside the target, check it is not empty, rename. */
static int render_one(cli_plot *pl, const char *stem, const char *dev, const char *ext,
                      cli_draw_fn draw, const void *ctx) {
  char path[1024], tmp[1100];
  snprintf(path, sizeof path, "%s/%s.%s", pl->dir, stem, ext);
  snprintf(tmp, sizeof tmp, "%s/.%s.%s.tmp", pl->dir, stem, ext);
  if (!pl->force && file_exists(path)) {
    cli_plot_fail(pl, CLI_EOUTPUT, "%s exists; not replaced (use --force)", path);
    return -1;
  }
  plsdev(dev);
  plsfnam(tmp);
  plsetopt("geometry", "1000x720");
  plscmap0(cmap_r, cmap_g, cmap_b, N_COLOURS);
  plinit();
  pladv(0);
  plschr(0, 1.05);
  plwidth(1.5);
  draw(ctx);
  plend();
  struct stat st;
  if (stat(tmp, &st) != 0 || st.st_size == 0 || rename(tmp, path) != 0) {
    remove(tmp);
    cli_plot_fail(pl, CLI_EOUTPUT, "could not write %s", path);
    return -1;
  }
  return 0;
}

void cli_plot_render(cli_plot *pl, const char *stem, const char *caption, cli_draw_fn draw,
                   const void *ctx) {
  if (pl->status != CLI_OK) return;
  cli_progress_count("drawing figures", pl->n_fig); /* the total is not known ahead */
  if (pl->n_fig == MAX_FIGURES) {
    cli_plot_fail(pl, CLI_EOUTPUT, "more than %d figures", MAX_FIGURES);
    return;
  }
  if (render_one(pl, stem, "pngcairo", "png", draw, ctx) ||
      render_one(pl, stem, "svgcairo", "svg", draw, ctx))
    return;
  figure *f = &pl->fig[pl->n_fig++];
  snprintf(f->stem, sizeof f->stem, "%s", stem);
  snprintf(f->caption, sizeof f->caption, "%s", caption);
}

void cli_plot_range(const double *v, size_t n, double *lo, double *hi) {
  *lo = INFINITY;
  *hi = -INFINITY;
  for (size_t i = 0; i < n; i++)
    if (isfinite(v[i])) {
      *lo = fmin(*lo, v[i]);
      *hi = fmax(*hi, v[i]);
    }
  if (!(*hi >= *lo)) *lo = 0, *hi = 1;
  double pad = 0.05 * (*hi - *lo);
  if (pad == 0) pad = fabs(*hi) > 0 ? 0.05 * fabs(*hi) : 1;
  *lo -= pad;
  *hi += pad;
}

void cli_plot_legend(int n, const char *const *text, const PLINT *colours, const int *symbol,
                   PLINT position) {
  PLINT opt[8], lstyle[8], scol[8], snum[8];
  PLFLT lwidth[8], sscale[8];
  const char *sym[8];
  for (int i = 0; i < n && i < 8; i++) {
    opt[i] = symbol[i] ? PL_LEGEND_SYMBOL : PL_LEGEND_LINE;
    lstyle[i] = 1;
    lwidth[i] = 2.5;
    scol[i] = colours[i];
    snum[i] = 3;
    sscale[i] = 0.8;
    sym[i] = "•";
  }
  PLFLT w, h;
  pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX, position | PL_POSITION_INSIDE,
           position & PL_POSITION_RIGHT ? 0.07 : 0.02, position & PL_POSITION_BOTTOM ? 0.10 : 0.03,
           0.08, COL_BG, COL_FG, 1, 0, 0, n, opt, 1.0, 0.9, 2.0, 0.0, colours, text, NULL, NULL,
           NULL, NULL, colours, lstyle, lwidth, scol, sscale, snum, sym);
}

/* ---- one test file: data vs model, residuals beneath ---- */

typedef struct file_ctx {
  const deap_record *rec;
  const double *model;
  double *x, *data, *fit, *res, *lo, *hi; /* kPa, the rows drawn; lo, hi: the band (or NULL) */
  size_t n;
  int log_x; /* x holds log10(time) */
  const char *xlabel, *title, *band;
} file_ctx;

/* A band between lo and hi along the path x (which may turn back, a loading-unloading loop), as
 * one quadrilateral per step so that it never covers the inside of the loop. */
void cli_plot_band(size_t n, const double *x, const double *lo, const double *hi, PLINT colour) {
  plcol0(colour);
  for (size_t i = 0; i + 1 < n; i++) {
    if (!isfinite(lo[i]) || !isfinite(hi[i]) || !isfinite(lo[i + 1]) || !isfinite(hi[i + 1]))
      continue;
    const double xs[4] = {x[i], x[i + 1], x[i + 1], x[i]};
    const double ys[4] = {lo[i], lo[i + 1], hi[i + 1], hi[i]};
    plfill(4, xs, ys);
  }
}

static void draw_file(const void *vctx) {
  const file_ctx *c = vctx;
  double x0, x1, y0, y1, r0, r1;
  cli_plot_range(c->x, c->n, &x0, &x1);
  cli_plot_range(c->data, c->n, &y0, &y1);
  double m0, m1;
  cli_plot_range(c->fit, c->n, &m0, &m1);
  y0 = fmin(y0, m0);
  y1 = fmax(y1, m1);
  if (c->log_x) y1 += 0.4 * (y1 - y0); /* the legend above the peak, which it would hide */
  cli_plot_range(c->res, c->n, &r0, &r1);
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.38, 0.92);
  plwind(x0, x1, y0, y1);
  if (c->lo) cli_plot_band(c->n, c->x, c->lo, c->hi, COL_PALE_ORANGE);
  plcol0(COL_FG);
  plbox(c->log_x ? "bcglst" : "bcgst", 0, 0, "bcgnstv", 0, 0);
  plmtex("l", 4.2, 0.5, 0.5, "nominal stress P [kPa]");
  plmtex("t", 1.2, 0.5, 0.5, c->title);
  plcol0(COL_DATA);
  plssym(0, 0.55);
  plpoin((PLINT)c->n, c->x, c->data, 17);
  plcol0(COL_MODEL);
  plwidth(2.5);
  plline((PLINT)c->n, c->x, c->fit);
  plwidth(1.5);
  const char *text[] = {"measured", "model (fitted parameters)", c->band};
  const PLINT col[] = {COL_DATA, COL_MODEL, COL_PALE_ORANGE};
  /* relaxation: top right, above the peak (the y axis has room for it) and the relaxed tail */
  const PLINT where = PL_POSITION_TOP | (c->log_x ? PL_POSITION_RIGHT : PL_POSITION_LEFT);
  if (c->lo) {
    PLINT opt[3] = {PL_LEGEND_SYMBOL, PL_LEGEND_LINE, PL_LEGEND_COLOR_BOX}, lsty[3] = {1, 1, 1};
    PLINT fsty[3] = {0, 0, 0}, snum[3] = {3, 3, 3}, scol[3] = {COL_DATA, COL_MODEL, COL_FG};
    PLFLT lw[3] = {2.5, 2.5, 1}, fsc[3] = {1, 1, 1}, fw[3] = {1, 1, 1}, ssc[3] = {0.8, 0.8, 0.8};
    const char *sym[3] = {"•", "•", "•"};
    PLFLT w, h;
    const PLINT tcol[3] = {COL_DATA, COL_MODEL, COL_FG}; /* the pale band's label in black */
    pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX, where | PL_POSITION_INSIDE,
             c->log_x ? 0.07 : 0.02, 0.03, 0.08, COL_BG, COL_FG, 1, 0, 0, 3, opt, 1.0, 0.9, 2.0,
             0.0, tcol, text, col, fsty, fsc, fw, col, lsty, lw, scol, ssc, snum, sym);
  } else {
    const int sym[] = {1, 0};
    cli_plot_legend(2, text, col, sym, where);
  }
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.10, 0.33);
  plwind(x0, x1, r0, r1);
  plbox(c->log_x ? "bcglnst" : "bcgnst", 0, 0, "bcgnstv", 0, 3);
  plmtex("b", 3.0, 0.5, 0.5, c->xlabel);
  plmtex("l", 4.2, 0.5, 0.5, "residual [kPa]");
  plcol0(COL_A);
  plpoin((PLINT)c->n, c->x, c->res, 17);
  plcol0(COL_FG);
  const double zx[2] = {x0, x1}, zy[2] = {0, 0};
  plline(2, zx, zy);
}

static const char *base_name(const char *path) {
  const char *s = strrchr(path, '/');
  return s ? s + 1 : path;
}

void cli_plot_file(cli_plot *pl, size_t index, const deap_record *rec, const double *model,
                   const double *sd, const char *band) {
  if (!pl || pl->status != CLI_OK || rec->n == 0) return;
  const int by_stretch = rec->stretch && rec->kind == DEAP_TEST_TENSILE;
  if (!by_stretch && !rec->time) return; /* nothing to put on the horizontal axis */
  file_ctx c = {.rec = rec, .model = model, .band = band};
  const size_t cap = MAX_PLOT_POINTS;
  size_t *keep = malloc(cap * sizeof *keep);
  double *buf = malloc(6 * cap * sizeof *buf);
  if (!buf || !keep) {
    free(buf);
    free(keep);
    cli_plot_fail(pl, CLI_EOUTPUT, "out of memory");
    return;
  }
  c.x = buf, c.data = buf + cap, c.fit = buf + 2 * cap, c.res = buf + 3 * cap;
  if (sd) c.lo = buf + 4 * cap, c.hi = buf + 5 * cap;
  double ss = 0, peak = 0, half = 0; /* half: the drawn band's largest half-width (kPa) */
  for (size_t i = 0; i < rec->n; i++) {
    ss += (model[i] - rec->stress[i]) * (model[i] - rec->stress[i]);
    peak = fmax(peak, fabs(rec->stress[i]));
  }
  /* relaxation: log time, so the ramp and the first seconds are as visible as the hold; the
   * rows thinned evenly in log time, every ramp row kept (the peak as measured) */
  c.log_x = !by_stretch;
  const size_t m =
      deap_figure_thin(rec->time, rec->stretch, rec->stress, rec->n, c.log_x, cap, keep);
  for (size_t k = 0; k < m; k++) {
    const size_t i = keep[k];
    c.x[c.n] = c.log_x ? log10(rec->time[i]) : rec->stretch[i];
    c.data[c.n] = rec->stress[i] / 1e3;
    c.fit[c.n] = model[i] / 1e3;
    if (sd) {
      c.lo[c.n] = (model[i] - 1.96 * sd[i]) / 1e3, c.hi[c.n] = (model[i] + 1.96 * sd[i]) / 1e3;
      if (isfinite(c.hi[c.n] - c.lo[c.n])) half = fmax(half, 0.5 * (c.hi[c.n] - c.lo[c.n]));
    }
    c.res[c.n++] = (model[i] - rec->stress[i]) / 1e3;
  }
  const double rms = sqrt(ss / (double)rec->n);
  const char *kind = rec->kind == DEAP_TEST_RELAXATION ? "relaxation" : "tensile";
  char title[256], caption[512], stem[32], bandtext[200] = "";
  snprintf(title, sizeof title, "[%zu] %.60s: %s, %s; RMS %.3g kPa (%.2f %% of peak)", index,
           base_name(rec->path), kind, deap_mode_get(rec->mode)->name, rms / 1e3,
           peak > 0 ? 100 * rms / peak : 0.0);
  c.title = title;
  c.xlabel = by_stretch ? "stretch #gl [-]" : "time t [s] (log scale)";
  if (sd)
    snprintf(bandtext, sizeof bandtext, "; shaded: %s, half-width up to %.3g kPa", band, half);
  snprintf(caption, sizeof caption,
           "File [%zu] %s (%s, %s): measured nominal stress (%zu of %zu rows drawn%s) and the "
           "model%s; residual (model - measured) beneath; RMS %.4g kPa = %.2f %% of the peak "
           "%.4g kPa.",
           index, rec->path, kind, deap_mode_get(rec->mode)->name, c.n, rec->n,
           c.log_x && c.n < rec->n ? ", every ramp row and the hold evenly in log time" : "",
           bandtext, rms / 1e3, peak > 0 ? 100 * rms / peak : 0.0, peak / 1e3);
  snprintf(stem, sizeof stem, "file%zu_%s", index, kind);
  cli_plot_render(pl, stem, caption, draw_file, &c);
  free(buf);
  free(keep);
}

/* ---- the relaxation function ---- */

#define N_RELAX 400

typedef struct relax_ctx {
  const deap_material *m;
  const deap_params *p;    /* for the bound flags; may be NULL */
  double window[2];        /* the relaxation data's time span (s); NAN = none */
  double lt[N_RELAX], G[N_RELAX], lo[N_RELAX], hi[N_RELAX]; /* log10 s; G and its band */
  int band;                /* lo, hi hold the 95 % band */
  const char *band_label;
} relax_ctx;

/* index of a fitted parameter by name in p, or -1 */
static int fit_index(const deap_params *p, const char *name) {
  for (size_t i = 0; p && i < p->n_fit_params; i++)
    if (!strcmp(p->names[i], name)) return (int)i;
  return -1;
}

/* Prony term k (0-based) sits on a bound of its g or tau. */
static int term_at_bound(const deap_params *p, int k) {
  char g[16], tau[16];
  snprintf(g, sizeof g, "g_%d", k + 1);
  snprintf(tau, sizeof tau, "tau_%d", k + 1);
  const int ig = fit_index(p, g), it = fit_index(p, tau);
  return (ig >= 0 && p->at_bound[ig]) || (it >= 0 && p->at_bound[it]);
}

static void draw_relaxation(const void *vctx) {
  const relax_ctx *c = vctx;
  const deap_material *m = c->m;
  const double l0 = c->lt[0], l1 = c->lt[N_RELAX - 1];
  double term[DEAP_MAX_PRONY][N_RELAX], ginf[N_RELAX];
  const double g_inf = deap_material_g_inf(m);
  for (int i = 0; i < N_RELAX; i++) {
    const double t = pow(10, c->lt[i]);
    ginf[i] = g_inf;
    for (int k = 0; k < m->n_prony; k++) term[k][i] = m->g[k] * exp(-t / m->tau[k]);
  }
  plcol0(COL_FG);
  plvpor(0.08, 0.62, 0.12, 0.90); /* the legend right of the axes */
  const double ymax = 1.05;
  plwind(l0, l1, 0, ymax);
  if (isfinite(c->window[0]) && c->window[1] > c->window[0]) { /* the data window, pale */
    const double a = fmax(l0, log10(c->window[0])), b = fmin(l1, log10(c->window[1]));
    const double xs[4] = {a, b, b, a}, ys[4] = {0, 0, ymax, ymax};
    plcol0(COL_PALE_GREY);
    plfill(4, xs, ys);
  }
  if (c->band) cli_plot_band(N_RELAX, c->lt, c->lo, c->hi, COL_PALE_ORANGE);
  plcol0(COL_FG);
  plbox("bcglnst", l1 - l0 > 8 ? 2 : 1, 0, "bcgnstv", 0, 0);
  plmtex("b", 3.0, 0.5, 0.5, "time t [s] (log scale)");
  plmtex("l", 3.5, 0.5, 0.5, "G(t) = P(t) / P(0+) after a step in stretch [-]");
  plmtex("t", 1.2, 0.5, 0.5, "Relaxation function G(t) = g∞ + #gS g#dk#u exp(-t/#gt#dk#u)");
  enum { NL = DEAP_MAX_PRONY + 4 };
  const char *text[NL];
  char lab[NL][128];
  PLINT col[NL], opt[NL], lsty[NL], fcol[NL], fsty[NL], none[NL] = {0};
  PLFLT lw[NL], fsc[NL], fw[NL], w, h;
  int n = 0;
  plwidth(3);
  plline(N_RELAX, c->lt, c->G);
  snprintf(lab[n], sizeof lab[n], "G(t)");
  col[n] = COL_FG, opt[n] = PL_LEGEND_LINE, lsty[n] = 1, lw[n++] = 3;
  plwidth(2);
  for (int k = 0; k < m->n_prony; k++) {
    col[n] = (PLINT)(COL_MODEL + k % (COL_PALE - COL_MODEL));
    plcol0(col[n]);
    pllsty(2);
    plline(N_RELAX, c->lt, term[k]);
    const int bound = term_at_bound(c->p, k);
    if (bound) { /* a term on its bound: its tau marked on the axis */
      const double x = log10(m->tau[k]);
      plcol0(col[n]);
      pllsty(1);
      double y = g_inf;
      for (int j = 0; j < m->n_prony; j++) y += m->g[j] * exp(-m->tau[k] / m->tau[j]);
      plstring(1, &x, &y, "▼");
    }
    snprintf(lab[n], sizeof lab[n], "g#d%d#u = %.3g, #gt#d%d#u = %.3g s%s", k + 1, m->g[k],
             k + 1, m->tau[k], bound ? " ▼ bound" : "");
    opt[n] = PL_LEGEND_LINE, lsty[n] = 2, lw[n++] = 2;
  }
  col[n] = COL_DATA;
  plcol0(COL_DATA);
  pllsty(3);
  plline(N_RELAX, c->lt, ginf);
  pllsty(1);
  snprintf(lab[n], sizeof lab[n], "g∞ = %.3g (long-term)", g_inf);
  opt[n] = PL_LEGEND_LINE, lsty[n] = 3, lw[n++] = 2;
  if (c->band) {
    snprintf(lab[n], sizeof lab[n], "95 %% band (see caption)");
    col[n] = COL_PALE_ORANGE, opt[n] = PL_LEGEND_COLOR_BOX, lsty[n] = 1, lw[n++] = 1;
  }
  if (isfinite(c->window[0])) {
    snprintf(lab[n], sizeof lab[n], "data: %.2g .. %.2g s", c->window[0], c->window[1]);
    col[n] = COL_PALE_GREY, opt[n] = PL_LEGEND_COLOR_BOX, lsty[n] = 1, lw[n++] = 1;
  }
  PLINT tcol[NL];
  for (int i = 0; i < n; i++) {
    text[i] = lab[i], fcol[i] = col[i], fsty[i] = 0, fsc[i] = 1, fw[i] = 1;
    tcol[i] = opt[i] == PL_LEGEND_COLOR_BOX ? COL_FG : col[i]; /* pale boxes, black labels */
  }
  plcol0(COL_FG);
  plvpor(0.64, 0.99, 0.12, 0.90); /* the legend in its own box right of the axes */
  plwind(0, 1, 0, 1);
  pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_TOP | PL_POSITION_LEFT | PL_POSITION_INSIDE, 0.0, 0.0, 0.12, COL_BG,
           COL_FG, 1, 0, 0, n, opt, 0.8, 0.75, 1.8, 0.0, tcol, text, fcol, fsty, fsc, fw, col,
           lsty, lw, none, NULL, none, NULL);
}

void cli_plot_relaxation(cli_plot *pl, const deap_material *mat, const deap_params *p,
                         const double window_s[2], const deap_param_dist *dist,
                         const char *band_label) {
  if (!pl || !cli_plot_ok(pl) || mat->n_prony <= 0) return;
  relax_ctx *c = calloc(1, sizeof *c);
  if (!c) {
    cli_plot_fail(pl, CLI_EOUTPUT, "out of memory");
    return;
  }
  c->m = mat, c->p = p, c->band_label = band_label;
  c->window[0] = window_s ? window_s[0] : NAN, c->window[1] = window_s ? window_s[1] : NAN;
  double tmin = INFINITY, tmax = 0;
  for (int k = 0; k < mat->n_prony; k++) tmin = fmin(tmin, mat->tau[k]), tmax = fmax(tmax, mat->tau[k]);
  if (isfinite(c->window[0])) tmin = fmin(tmin, c->window[0]), tmax = fmax(tmax, c->window[1]);
  const double l0 = floor(log10(tmin)) - 1, l1 = ceil(log10(tmax)) + 1;
  double t[N_RELAX], sd[N_RELAX];
  for (int i = 0; i < N_RELAX; i++) c->lt[i] = l0 + (l1 - l0) * i / (N_RELAX - 1), t[i] = pow(10, c->lt[i]);
  const int band = dist && dist->n == deap_material_n_params(mat);
  if (deap_figure_relaxation(mat, t, N_RELAX, band ? dist->covariance : NULL, DEAP_UQ_MAX_P, c->G,
                             band ? sd : NULL)) {
    free(c);
    fprintf(stderr, "deapfit: --plot: no relaxation figure: G(t) could not be evaluated\n");
    return;
  }
  double half = 0;
  for (int i = 0; band && i < N_RELAX; i++) {
    c->lo[i] = c->G[i] - 1.96 * sd[i], c->hi[i] = c->G[i] + 1.96 * sd[i];
    if (isfinite(c->hi[i] - c->lo[i]) && pow(10, c->lt[i]) >= c->window[0] &&
        pow(10, c->lt[i]) <= c->window[1])
      half = fmax(half, 0.5 * (c->hi[i] - c->lo[i])); /* of the band drawn */
  }
  c->band = band;
  char bounds[128] = "", caption[1024];
  for (int k = 0; k < mat->n_prony; k++)
    if (term_at_bound(p, k)) {
      const size_t len = strlen(bounds);
      snprintf(bounds + len, sizeof bounds - len, "%s%d", len ? ", " : "", k + 1);
    }
  char wtext[128] = "", btext[200] = "";
  if (isfinite(c->window[0]))
    snprintf(wtext, sizeof wtext, "; shaded grey: the time span of the relaxation data, %.3g to "
             "%.3g s", c->window[0], c->window[1]);
  if (band)
    snprintf(btext, sizeof btext, "; shaded orange: the %s (half-width up to %.3g inside the "
             "data window)", band_label, half);
  snprintf(caption, sizeof caption,
           "Relaxation function G(t) (the stress after a step in stretch divided by its "
           "instantaneous value) with its %d Prony term(s) and g_inf = %.4g, log time axis%s%s%s%s%s.",
           mat->n_prony, deap_material_g_inf(mat), wtext, btext,
           bounds[0] ? "; on a bound (▼ on the curve, the value is the bound, not a fit): term " : "",
           bounds, "");
  cli_plot_render(pl, "relaxation", caption, draw_relaxation, c);
  free(c);
}

/* ---- the correlation matrix ---- */

static void draw_correlation(const void *vctx) {
  const deap_params *p = vctx;
  const int n = (int)p->n_fit_params;
  plscmap1n(256);
  const PLFLT pos[3] = {0, 0.5, 1}, r[3] = {0.13, 1, 0.7}, g[3] = {0.4, 1, 0.1},
              b[3] = {0.67, 1, 0.15};
  plscmap1l(1, 3, pos, r, g, b, NULL);
  plcol0(COL_FG);
  plvpor(0.16, 0.80, 0.10, 0.86);
  plwind(0, n, 0, n);
  plmtex("t", 1.5, 0.5, 0.5, "Correlation of the fitted parameters (+1 red, 0 white, -1 blue)");
  const double chr = n <= 8 ? 1.0 : (n <= 14 ? 0.75 : 0.5);
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) {
      const double v = p->correlation[i * DEAP_MAX_FIT_PARAMS + j];
      const double xs[4] = {j, j + 1, j + 1, j}, ys[4] = {n - i - 1, n - i - 1, n - i, n - i};
      plcol1(isfinite(v) ? 0.5 + 0.5 * v : 0.5);
      plfill(4, xs, ys);
      if (n <= 14) {
        char t[16];
        snprintf(t, sizeof t, isfinite(v) ? "%.2f" : "n/a", v);
        plcol0(isfinite(v) && fabs(v) > 0.7 ? COL_BG : COL_FG); /* white on the dark cells */
        plschr(0, chr);
        plptex(j + 0.5, n - i - 0.5 - 0.1, 1, 0, 0.5, t);
        plschr(0, 1.05);
      }
    }
  plcol0(COL_FG);
  plbox("bc", 0, 0, "bc", 0, 0);
  plschr(0, chr);
  for (int i = 0; i < n; i++) {
    plmtex("b", 1.5, (i + 0.5) / n, 0.5, p->names[i]);
    plmtex("lv", 0.8, (n - i - 0.5) / n, 1.0, p->names[i]);
  }
  plschr(0, 1.05);
  plvpor(0.86, 0.90, 0.10, 0.86);
  plwind(0, 1, -1, 1);
  for (int k = 0; k < 100; k++) {
    const double y0 = -1 + 0.02 * k, xs[4] = {0, 1, 1, 0}, ys[4] = {y0, y0, y0 + 0.02, y0 + 0.02};
    plcol1((k + 0.5) / 100);
    plfill(4, xs, ys);
  }
  plcol0(COL_FG);
  plbox("bc", 0, 0, "bcmstv", 0.5, 5);
}

void cli_plot_correlation(cli_plot *pl, const deap_params *p) {
  if (!pl || !p->has_covariance || p->n_fit_params < 2) return;
  char caption[384];
  snprintf(caption, sizeof caption,
           "Correlation matrix of the %zu fitted parameters (condition number of J^T J %.3g): "
           "|r| near 1 means the data do not separate the two parameters.",
           p->n_fit_params, p->condition_number);
  cli_plot_render(pl, "correlation", caption, draw_correlation, p);
}

/* ---- index.html ---- */

static void put_html(FILE *f, const char *s) {
  for (; *s; s++) {
    if (*s == '<') fputs("&lt;", f);
    else if (*s == '>') fputs("&gt;", f);
    else if (*s == '&') fputs("&amp;", f);
    else if (*s == '"') fputs("&quot;", f);
    else fputc(*s, f);
  }
}

static void write_index(cli_plot *pl) {
  char path[1024];
  snprintf(path, sizeof path, "%s/index.html", pl->dir);
  deap_atomic_file *af = NULL;
  deap_error err;
  deap_error_clear(&err);
  if (deap_atomic_open(path, pl->force, &af, &err)) {
    cli_print_error(&err);
    pl->status = CLI_EOUTPUT;
    return;
  }
  FILE *f = deap_atomic_stream(af);
  fprintf(f, "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>");
  put_html(f, pl->title);
  fprintf(f, "</title>\n<style>body{font-family:sans-serif;max-width:1060px;margin:1em auto;}"
             "figure{margin:1.5em 0;}img{max-width:100%%;border:1px solid #ccc;}"
             "pre{background:#f4f4f4;padding:.6em;white-space:pre-wrap;}</style>\n</head>\n"
             "<body>\n<h1>");
  put_html(f, pl->title);
  fprintf(f,
          "</h1>\n<p>deapfit %s. Stress in kPa, time in s, Yeoh constants instantaneous.</p>\n"
          "<h2>Key numbers</h2>\n<pre>",
          deap_version());
  put_html(f, pl->notes ? pl->notes : "");
  fprintf(f, "</pre>\n");
  if (pl->params) fputs(pl->params, f);
  for (size_t i = 0; i < pl->n_fig; i++) {
    fprintf(f, "<figure id=\"%s\">\n<img src=\"%s.png\" alt=\"", pl->fig[i].stem, pl->fig[i].stem);
    put_html(f, pl->fig[i].caption);
    fprintf(f, "\">\n<figcaption>");
    put_html(f, pl->fig[i].caption);
    fprintf(f, " (<a href=\"%s.svg\">SVG</a>)</figcaption>\n</figure>\n", pl->fig[i].stem);
  }
  fprintf(f, "</body>\n</html>\n");
  if (deap_atomic_commit(af, &err)) {
    cli_print_error(&err);
    pl->status = CLI_EOUTPUT;
  }
}

int cli_plot_close(cli_plot *pl) {
  if (!pl) return CLI_EOUTPUT;
  if (pl->status == CLI_OK) write_index(pl);
  cli_progress_end();
  if (pl->status == CLI_OK)
    fprintf(stderr, "deapfit: %zu figures (PNG and SVG) and index.html written to %s\n", pl->n_fig,
            pl->dir);
  const int rc = pl->status;
  free(pl->notes);
  free(pl->params);
  free(pl);
  return rc;
}

/* ---- the fit's figure set ---- */

/* The time span of the relaxation files (s, first positive time to last); NAN without any. */
static void relaxation_window(deap_record *const *recs, size_t n, double w[2]) {
  w[0] = INFINITY, w[1] = -INFINITY;
  for (size_t f = 0; f < n; f++) {
    const deap_record *r = recs[f];
    if (r->kind != DEAP_TEST_RELAXATION || !r->time || r->n == 0) continue;
    for (size_t i = 0; i < r->n; i++)
      if (r->time[i] > 0) {
        w[0] = fmin(w[0], r->time[i]);
        break;
      }
    w[1] = fmax(w[1], r->time[r->n - 1]);
  }
  if (!(w[1] > w[0])) w[0] = w[1] = NAN;
}

int cli_plot_fit(const char *dir, int force, const deap_params *p, deap_record *const *recs,
                 size_t n, const deap_scene *scene, const cli_plot_uq *uq) {
  cli_plot *pl = cli_plot_open(dir, force, "deapfit: fit of Yeoh + Prony parameters");
  if (!pl) return CLI_EOUTPUT;
  const deap_material *m = &p->material;
  /* the bands: the covariance the energy's interval used (the block bootstrap of the main job),
   * else the fit's own noise-only covariance, which iid residuals would justify */
  deap_param_dist *own = NULL;
  const deap_param_dist *dist = uq && uq->dist ? uq->dist : NULL;
  if (!dist && (own = malloc(sizeof *own))) {
    deap_error err;
    deap_error_clear(&err);
    if (deap_uq_noise_only(p, own, &err) == 0) dist = own;
  }
  const char *band = !dist ? NULL
                     : dist->method == DEAP_UQ_BLOCK_BOOTSTRAP
                         ? "95 % band (block bootstrap, delta method)"
                         : "95 % band (noise-only: too narrow for real data)";
  cli_plot_note(pl, "Yeoh (instantaneous): C10 = %.6g kPa, C20 = %.6g kPa, C30 = %.6g kPa",
                m->C10 / 1e3, m->C20 / 1e3, m->C30 / 1e3);
  for (int k = 0; k < m->n_prony; k++)
    cli_plot_note(pl, "Prony term %d: g = %.5g, tau = %.5g s", k + 1, m->g[k], m->tau[k]);
  if (m->n_prony > 0) cli_plot_note(pl, "g_inf = %.5g", deap_material_g_inf(m));
  cli_plot_note(pl, "fit: backend %s, %s, RMS residual %.4g kPa, R^2 %.6f over %zu rows",
                p->backend, p->converged ? "converged" : "NOT CONVERGED", p->rms_Pa / 1e3, p->r2,
                p->n_observations);
  cli_plot_params(pl, p, dist);
  if (p->warnings[0]) cli_plot_note(pl, "warnings: %s", p->warnings);
  for (size_t f = 0; f < n; f++) {
    double *model = malloc(2 * recs[f]->n * sizeof *model);
    const double s0 = f < p->n_inputs ? p->inputs[f].stress_instantaneous_Pa : NAN;
    if (model && deap_figure_model(m, recs[f], s0, dist ? dist->covariance : NULL, DEAP_UQ_MAX_P,
                                   model, dist ? model + recs[f]->n : NULL) == 0)
      cli_plot_file(pl, f + 1, recs[f], model, dist ? model + recs[f]->n : NULL, band);
    else fprintf(stderr, "deapfit: --plot: no figure for %s (no model curve)\n", recs[f]->path);
    free(model);
  }
  double window[2];
  relaxation_window(recs, n, window);
  cli_plot_relaxation(pl, m, p, window, dist, band);
  free(own);
  cli_plot_correlation(pl, p);
  if (scene && isfinite(m->C10)) {
    cli_plot_cycle(pl, m, scene, NULL);
    cli_plot_sweeps(pl, m, scene);
  }
  if (uq) cli_plot_energy(pl, uq->res, uq->samples);
  return cli_plot_close(pl);
}
