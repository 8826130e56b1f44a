/* `check --history DIR --against REF.json --plot DIR` (cli_plot.h): one control chart per measure (PLplot): each batch's mean
 * (ln measured / predicted) with the individual FAIL limit, the EWMA and its limit, flagged
 * points marked. */
#include "cli.h"
#include "cli_plot_internal.h"
#include "cli_qa.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

typedef struct chart_ctx {
  const deap_history *h;
  int m;
  const char *name;
} chart_ctx;

static void draw_chart(const void *vctx) {
  const chart_ctx *c = vctx;
  const deap_history *h = c->h;
  const size_t n = h->n;
  double x[DEAP_HISTORY_MAX], y[DEAP_HISTORY_MAX], e[DEAP_HISTORY_MAX], lim[DEAP_HISTORY_MAX],
      elim[DEAP_HISTORY_MAX];
  double lo = 0, hi = 0;
  size_t k = 0;
  for (size_t b = 0; b < n; b++) {
    const deap_history_point *p = &h->pt[b][c->m];
    if (!p->covered) continue;
    x[k] = (double)(b + 1), y[k] = p->mean, e[k] = p->ewma, lim[k] = p->point_limit,
    elim[k] = p->ewma_limit;
    const double vals[4] = {p->mean, p->point_limit, -p->point_limit, p->ewma};
    for (int i = 0; i < 4; i++)
      if (isfinite(vals[i])) lo = fmin(lo, vals[i]), hi = fmax(hi, vals[i]);
    k++;
  }
  const double pad = 0.08 * (hi - lo > 0 ? hi - lo : 1);
  plcol0(COL_FG);
  plvpor(0.11, 0.96, 0.12, 0.90);
  plwind(0.5, (double)n + 0.5, lo - pad, hi + 8 * pad); /* headroom: the legend above the lines */
  plbox("bcgnt", 1, 0, "bcgnstv", 0, 0);
  plmtex("b", 3.0, 0.5, 0.5, "batch (in order)");
  plmtex("l", 3.5, 0.5, 0.5, "batch mean of ln(measured / predicted)");
  char title[200];
  snprintf(title, sizeof title, "Control chart: %s (EWMA lambda %g, limit %g sd)", c->name,
           h->options.lambda, h->options.limit);
  plmtex("t", 1.2, 0.5, 0.5, title);
  if (k == 0) {
    plmtex("t", -3, 0.5, 0.5, "no batch covered");
    return;
  }
  double neg[DEAP_HISTORY_MAX], eneg[DEAP_HISTORY_MAX];
  for (size_t i = 0; i < k; i++) neg[i] = -lim[i], eneg[i] = -elim[i];
  plwidth(2);
  pllsty(2);
  plcol0(COL_MODEL); /* individual FAIL limits */
  plline((PLINT)k, x, lim);
  plline((PLINT)k, x, neg);
  pllsty(3);
  plcol0(COL_C); /* EWMA limits */
  plline((PLINT)k, x, elim);
  plline((PLINT)k, x, eneg);
  pllsty(1);
  plwidth(3);
  plcol0(COL_C);
  plline((PLINT)k, x, e);
  plcol0(COL_DATA);
  plwidth(1.5);
  plline((PLINT)k, x, y);
  plssym(0, 1.6);
  plpoin((PLINT)k, x, y, 17);
  plssym(0, 1);
  for (size_t b = 0, i = 0; b < n; b++) { /* flagged batches: a large vermilion ring */
    const deap_history_point *p = &h->pt[b][c->m];
    if (!p->covered) continue;
    if (p->flag_point || p->flag_drift) {
      plcol0(COL_MODEL);
      plssym(0, 2.2);
      plpoin(1, &x[i], &y[i], 4);
      plssym(0, 1);
    }
    i++;
  }
  const char *text[4] = {"batch mean", "FAIL limit (individual point)", "EWMA",
                         "EWMA limit (drift)"};
  PLINT opt[4] = {PL_LEGEND_LINE | PL_LEGEND_SYMBOL, PL_LEGEND_LINE, PL_LEGEND_LINE,
                  PL_LEGEND_LINE};
  PLINT lc[4] = {COL_DATA, COL_MODEL, COL_C, COL_C}, ls[4] = {1, 2, 1, 3};
  PLINT black[4] = {COL_FG, COL_FG, COL_FG, COL_FG}, sc[4] = {COL_DATA, 0, 0, 0};
  PLINT sn[4] = {1, 0, 0, 0};
  PLFLT lw[4] = {1.5, 2, 3, 2}, ss[4] = {1, 1, 1, 1}, w, hh;
  const char *sym[4] = {"#(850)", "", "", ""};
  plcol0(COL_FG);
  pllegend(&w, &hh, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_TOP | PL_POSITION_LEFT | PL_POSITION_INSIDE, 0.02, 0.03, 0.08, COL_BG,
           COL_FG, 1, 0, 0, 4, opt, 1.0, 0.9, 2.0, 0.0, black, text, NULL, NULL, NULL, NULL, lc,
           ls, lw, sc, ss, sn, sym);
}

int cli_plot_history(const char *dir, int force, const deap_history *h, char *const *names) {
  cli_plot *pl = cli_plot_open(dir, force, "deapfit check --history: control charts");
  if (!pl) return CLI_EOUTPUT;
  static const char *const name[DEAP_REF_N_MEASURES] = {"loading stress", "relaxation ratio"};
  static const char *const stem[DEAP_REF_N_MEASURES] = {"chart-loading", "chart-relaxation"};
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) {
    const chart_ctx c = {.h = h, .m = m, .name = name[m]};
    char caption[256];
    if (h->first_flag[m])
      snprintf(caption, sizeof caption, "%s: first flag at batch %zu (%s)", name[m],
               h->first_flag[m], names[h->first_flag[m] - 1]);
    else
      snprintf(caption, sizeof caption, "%s: no flag over %zu batches", name[m], h->n);
    cli_plot_render(pl, stem[m], caption, draw_chart, &c);
    cli_plot_note(pl, "%s", caption);
  }
  return cli_plot_close(pl);
}
