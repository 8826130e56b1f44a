/* Shared by the --plot modules (cli_plot.c: the figure set, index.html and the fit's figures;
 * cli_plot_sim.c: the generator's figures; cli_plot_measure.c: a bench trace): the renderer and
 * the drawing helpers. CLI only. */
#ifndef DEAP_CLI_PLOT_INTERNAL_H
#define DEAP_CLI_PLOT_INTERNAL_H

#include "cli_plot.h"

#include <plplot.h>

#define MAX_PLOT_POINTS 3000 /* measured rows drawn per curve (deap_figure_thin beyond) */

/* Colour map 0: white background, black axes, then the curve colours (colour-blind safe: grey,
 * vermilion, blue, orange, green, pink, sky blue), then for areas a pale green, a mid grey, a
 * pale blue, a pale grey and a pale vermilion. */
enum {
  COL_BG = 0, COL_FG = 1, COL_DATA = 2, COL_MODEL = 3, COL_A = 4, COL_B = 5, COL_C = 6,
  COL_D = 7, COL_E = 8, COL_PALE = 9, COL_LIGHT = 10, COL_PALE_BLUE = 11, COL_PALE_GREY = 12,
  COL_PALE_ORANGE = 13 /* a confidence band about the model (vermilion) */
};

typedef void (*cli_draw_fn)(const void *ctx);

/* pl is not NULL and nothing has failed yet. */
int cli_plot_ok(const cli_plot *pl);

/* Print "deapfit: --plot: ..." and keep code as the set's status (the first failure wins). */
void cli_plot_fail(cli_plot *pl, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Draw one figure (draw(ctx) on a fresh PLplot stream, 1000 x 720) as DIR/stem.png and
 * DIR/stem.svg and list it in index.html with its caption. */
void cli_plot_render(cli_plot *pl, const char *stem, const char *caption, cli_draw_fn draw,
                     const void *ctx);

/* min and max of v[0..n) over finite values, widened by 5 % (and never empty). */
void cli_plot_range(const double *v, size_t n, double *lo, double *hi);

/* A legend inside the current viewport at position (PL_POSITION_* bits): n entries of text in
 * colours, a dot where symbol[i] is nonzero, else a line. */
void cli_plot_legend(int n, const char *const *text, const PLINT *colours, const int *symbol,
                     PLINT position);

/* Append trusted HTML (a table) to index.html after the key numbers. */
void cli_plot_html(cli_plot *pl, const char *html);

/* A filled band between lo[] and hi[] along the path x[n] (one quadrilateral per step, so a
 * path that turns back does not fill its loop), in colour. Steps with a non-finite end skipped. */
void cli_plot_band(size_t n, const double *x, const double *lo, const double *hi, PLINT colour);

/* Append trusted HTML (a table) to index.html after the key numbers. */
void cli_plot_html(cli_plot *pl, const char *html);

/* A filled band between lo[] and hi[] along the path x[n] (one quadrilateral per step, so a
 * path that turns back does not fill its loop), in colour. Steps with a non-finite end skipped. */
void cli_plot_band(size_t n, const double *x, const double *lo, const double *hi, PLINT colour);

#endif
