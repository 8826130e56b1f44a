/* `--plot DIR` (cli_plot.h): PLplot figures, PNG and SVG, and index.html. */
#define _POSIX_C_SOURCE 200809L
#include "cli_plot_internal.h"
#include "cli.h"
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
  char caption[384];
} figure;

struct cli_plot {
  char dir[900];
  char title[256];
  int force, status;
  size_t n_fig;
  figure fig[MAX_FIGURES];
  char *notes; /* '\n'-separated key numbers */
  size_t notes_len;
};

static const PLINT cmap_r[] = {255, 0, 150, 213, 0, 230, 0, 204, 86, 200, 170, 205, 228};
static const PLINT cmap_g[] = {255, 0, 150, 94, 114, 159, 158, 121, 180, 235, 170, 226, 228};
static const PLINT cmap_b[] = {255, 0, 150, 0, 178, 0, 115, 167, 233, 215, 170, 247, 228};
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
  double *x, *data, *fit, *res; /* kPa, downsampled */
  size_t n;
  int log_x; /* x holds log10(time) */
  const char *xlabel, *title;
} file_ctx;

static void draw_file(const void *vctx) {
  const file_ctx *c = vctx;
  double x0, x1, y0, y1, r0, r1;
  cli_plot_range(c->x, c->n, &x0, &x1);
  cli_plot_range(c->data, c->n, &y0, &y1);
  double m0, m1;
  cli_plot_range(c->fit, c->n, &m0, &m1);
  y0 = fmin(y0, m0);
  y1 = fmax(y1, m1);
  cli_plot_range(c->res, c->n, &r0, &r1);
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.38, 0.92);
  plwind(x0, x1, y0, y1);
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
  const char *text[] = {"measured", "model (fitted parameters)"};
  const PLINT col[] = {COL_DATA, COL_MODEL};
  const int sym[] = {1, 0};
  /* relaxation: top right, above the relaxed tail (the peak is at the left) */
  cli_plot_legend(2, text, col, sym, PL_POSITION_TOP | (c->log_x ? PL_POSITION_RIGHT : PL_POSITION_LEFT));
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

void cli_plot_file(cli_plot *pl, size_t index, const deap_record *rec, const double *model) {
  if (!pl || pl->status != CLI_OK || rec->n == 0) return;
  const int by_stretch = rec->stretch && rec->kind == DEAP_TEST_TENSILE;
  if (!by_stretch && !rec->time) return; /* nothing to put on the horizontal axis */
  const size_t step = rec->n / MAX_PLOT_POINTS + 1;
  file_ctx c = {.rec = rec, .model = model};
  double *buf = malloc(4 * (rec->n / step + 1) * sizeof *buf);
  if (!buf) {
    cli_plot_fail(pl, CLI_EOUTPUT, "out of memory");
    return;
  }
  c.x = buf;
  c.data = c.x + rec->n / step + 1;
  c.fit = c.data + rec->n / step + 1;
  c.res = c.fit + rec->n / step + 1;
  double ss = 0, peak = 0;
  for (size_t i = 0; i < rec->n; i++) {
    ss += (model[i] - rec->stress[i]) * (model[i] - rec->stress[i]);
    peak = fmax(peak, fabs(rec->stress[i]));
  }
  /* relaxation: log time, so the ramp and the first seconds are as visible as the hold */
  c.log_x = !by_stretch;
  for (size_t i = 0; i < rec->n; i += step) {
    if (c.log_x && !(rec->time[i] > 0)) continue;
    c.x[c.n] = c.log_x ? log10(rec->time[i]) : rec->stretch[i];
    c.data[c.n] = rec->stress[i] / 1e3;
    c.fit[c.n] = model[i] / 1e3;
    c.res[c.n++] = (model[i] - rec->stress[i]) / 1e3;
  }
  const double rms = sqrt(ss / (double)rec->n);
  const char *kind = rec->kind == DEAP_TEST_RELAXATION ? "relaxation" : "tensile";
  char title[256], caption[384], stem[32];
  snprintf(title, sizeof title, "[%zu] %.60s: %s, %s; RMS %.3g kPa (%.2f %% of peak)", index,
           base_name(rec->path), kind, deap_mode_get(rec->mode)->name, rms / 1e3,
           peak > 0 ? 100 * rms / peak : 0.0);
  c.title = title;
  c.xlabel = by_stretch ? "stretch #gl [-]" : "time t [s] (log scale)";
  snprintf(caption, sizeof caption,
           "File [%zu] %s (%s, %s): measured nominal stress and the model, residual (model - "
           "measured) beneath; RMS %.4g kPa = %.2f %% of the peak %.4g kPa.",
           index, rec->path, kind, deap_mode_get(rec->mode)->name, rms / 1e3,
           peak > 0 ? 100 * rms / peak : 0.0, peak / 1e3);
  snprintf(stem, sizeof stem, "file%zu_%s", index, kind);
  cli_plot_render(pl, stem, caption, draw_file, &c);
  free(buf);
}

/* ---- the relaxation function ---- */

#define N_RELAX 400

static void draw_relaxation(const void *vctx) {
  const deap_material *m = vctx;
  double tmin = INFINITY, tmax = 0;
  for (int k = 0; k < m->n_prony; k++) {
    tmin = fmin(tmin, m->tau[k]);
    tmax = fmax(tmax, m->tau[k]);
  }
  const double l0 = floor(log10(tmin)) - 2, l1 = ceil(log10(tmax)) + 2;
  double lt[N_RELAX], G[N_RELAX], term[DEAP_MAX_PRONY][N_RELAX], ginf[N_RELAX];
  const double g_inf = deap_material_g_inf(m);
  for (int i = 0; i < N_RELAX; i++) {
    lt[i] = l0 + (l1 - l0) * i / (N_RELAX - 1);
    const double t = pow(10, lt[i]);
    G[i] = ginf[i] = g_inf;
    for (int k = 0; k < m->n_prony; k++) {
      term[k][i] = m->g[k] * exp(-t / m->tau[k]);
      G[i] += term[k][i];
    }
  }
  plcol0(COL_FG);
  plvpor(0.10, 0.96, 0.12, 0.90);
  plwind(l0, l1, 0, 1.05);
  plbox("bcglnst", 0, 0, "bcgnstv", 0, 0);
  plmtex("b", 3.0, 0.5, 0.5, "time t [s] (log scale)");
  plmtex("l", 3.5, 0.5, 0.5, "G(t) = P(t) / P(0+) for a step in stretch [-]");
  plmtex("t", 1.2, 0.5, 0.5, "Relaxation function G(t) = g∞ + #gS g#dk#u exp(-t/#gt#dk#u)");
  const char *text[DEAP_MAX_PRONY + 2];
  char lab[DEAP_MAX_PRONY + 2][96];
  PLINT col[DEAP_MAX_PRONY + 2];
  int sym[DEAP_MAX_PRONY + 2] = {0};
  plwidth(3);
  plline(N_RELAX, lt, G);
  snprintf(lab[0], sizeof lab[0], "G(t)");
  col[0] = COL_FG;
  plwidth(2);
  for (int k = 0; k < m->n_prony; k++) {
    col[k + 1] = (PLINT)(COL_MODEL + k % (COL_PALE - COL_MODEL));
    plcol0(col[k + 1]);
    pllsty(2);
    plline(N_RELAX, lt, term[k]);
    snprintf(lab[k + 1], sizeof lab[k + 1], "g#d%d#u = %.3g, #gt#d%d#u = %.3g s", k + 1, m->g[k],
             k + 1, m->tau[k]);
  }
  const int n = m->n_prony + 2;
  col[n - 1] = COL_DATA;
  plcol0(COL_DATA);
  pllsty(3);
  plline(N_RELAX, lt, ginf);
  pllsty(1);
  snprintf(lab[n - 1], sizeof lab[n - 1], "g∞ = %.3g (long-term)", g_inf);
  for (int i = 0; i < n; i++) text[i] = lab[i];
  PLINT opt[DEAP_MAX_PRONY + 2], lsty[DEAP_MAX_PRONY + 2], none[DEAP_MAX_PRONY + 2] = {0};
  PLFLT lw[DEAP_MAX_PRONY + 2], w, h;
  for (int i = 0; i < n; i++) {
    opt[i] = PL_LEGEND_LINE;
    lsty[i] = i == 0 ? 1 : (i == n - 1 ? 3 : 2);
    lw[i] = i == 0 ? 3 : 2;
  }
  (void)sym;
  plcol0(COL_FG);
  pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_TOP | PL_POSITION_RIGHT | PL_POSITION_INSIDE, 0.02, 0.03, 0.08, COL_BG,
           COL_FG, 1, 0, 0, n, opt, 1.0, 0.9, 2.0, 0.0, col, text, NULL, NULL, NULL, NULL, col,
           lsty, lw, none, NULL, none, NULL);
}

void cli_plot_relaxation(cli_plot *pl, const deap_material *mat) {
  if (!pl || mat->n_prony <= 0) return;
  char caption[384];
  snprintf(caption, sizeof caption,
           "Relaxation function G(t) (normalised: the stress after a step in stretch divided by "
           "its instantaneous value) with its %d Prony term(s) and g_inf = %.4g, log time axis.",
           mat->n_prony, deap_material_g_inf(mat));
  cli_plot_render(pl, "relaxation", caption, draw_relaxation, mat);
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
  free(pl);
  return rc;
}

/* ---- the fit's figure set ---- */

/* The model over a record's history: QLV with Prony terms and a time column, the ideal step for
 * a relaxation file without stretch (its fitted step stress), else Yeoh. 0 or a status. */
static int model_of(const deap_params *p, size_t f, const deap_record *rec, double *out) {
  const deap_material *m = &p->material;
  if (!rec->stretch) {
    const double s0 = f < p->n_inputs ? p->inputs[f].stress_instantaneous_Pa : NAN;
    if (!isfinite(s0) || !rec->time || m->n_prony <= 0) return DEAP_EDATA;
    return deap_qlv_step_stress(m, s0, rec->time, rec->n, out, NULL);
  }
  if (m->n_prony > 0 && rec->time)
    return deap_qlv_stress(m, rec->mode, rec->time, rec->stretch, rec->n, out, NULL);
  const double C[3] = {m->C10, m->C20, m->C30};
  for (size_t i = 0; i < rec->n; i++)
    out[i] = deap_yeoh_stress(rec->mode, C, rec->stretch[i], NULL, NULL);
  return 0;
}

int cli_plot_fit(const char *dir, int force, const deap_params *p, deap_record *const *recs,
                 size_t n, const deap_scene *scene, const cli_plot_uq *uq) {
  cli_plot *pl = cli_plot_open(dir, force, "deapfit: fit of Yeoh + Prony parameters");
  if (!pl) return CLI_EOUTPUT;
  const deap_material *m = &p->material;
  cli_plot_note(pl, "Yeoh (instantaneous): C10 = %.6g kPa, C20 = %.6g kPa, C30 = %.6g kPa",
                m->C10 / 1e3, m->C20 / 1e3, m->C30 / 1e3);
  for (int k = 0; k < m->n_prony; k++)
    cli_plot_note(pl, "Prony term %d: g = %.5g, tau = %.5g s", k + 1, m->g[k], m->tau[k]);
  if (m->n_prony > 0) cli_plot_note(pl, "g_inf = %.5g", deap_material_g_inf(m));
  cli_plot_note(pl, "fit: backend %s, %s, RMS residual %.4g kPa, R^2 %.6f over %zu rows",
                p->backend, p->converged ? "converged" : "NOT CONVERGED", p->rms_Pa / 1e3, p->r2,
                p->n_observations);
  if (p->warnings[0]) cli_plot_note(pl, "warnings: %s", p->warnings);
  for (size_t f = 0; f < n; f++) {
    double *model = malloc(recs[f]->n * sizeof *model);
    if (model && model_of(p, f, recs[f], model) == 0) cli_plot_file(pl, f + 1, recs[f], model);
    else fprintf(stderr, "deapfit: --plot: no figure for %s (no model curve)\n", recs[f]->path);
    free(model);
  }
  cli_plot_relaxation(pl, m);
  cli_plot_correlation(pl, p);
  if (scene && isfinite(m->C10)) {
    cli_plot_cycle(pl, m, scene, NULL);
    cli_plot_sweeps(pl, m, scene);
  }
  if (uq) cli_plot_energy(pl, uq->res, uq->samples);
  return cli_plot_close(pl);
}
