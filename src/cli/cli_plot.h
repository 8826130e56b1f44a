/* `--plot DIR`: figures (PNG through pngcairo and SVG through svgcairo, PLplot) and an index.html
 * that shows them with the report's key numbers. CLI only: PLplot keeps process-global state, so
 * the library never plots. No file in DIR is replaced without force; each figure is written to a
 * temporary name and renamed into place. */
#ifndef DEAP_CLI_PLOT_H
#define DEAP_CLI_PLOT_H

#include "deapfit/deapfit.h"
#include "params_internal.h"

typedef struct cli_plot cli_plot;

/* A figure set in dir (created if absent); title heads index.html. NULL (message printed) when
 * dir cannot be made or out of memory. */
cli_plot *cli_plot_open(const char *dir, int force, const char *title);

/* One test file: measured nominal stress against the model (model[rec->n], Pa) over stretch
 * (tensile) or time (relaxation), with the residual model - measured beneath. index is 1-based;
 * rms_Pa and r2 (NAN = not known) go into the caption. */
void cli_plot_file(cli_plot *pl, size_t index, const deap_record *rec, const double *model);

/* The relaxation function G(t) and its Prony terms on a log time axis (nothing without terms). */
void cli_plot_relaxation(cli_plot *pl, const deap_material *mat);

/* The correlation matrix of the fitted parameters (nothing without a covariance). */
void cli_plot_correlation(cli_plot *pl, const deap_params *p);

/* Simulate the scene once more with a trajectory and draw the cycle in the stretch-voltage and
 * charge-voltage planes. base: the simulation options (NULL = defaults). */
void cli_plot_cycle(cli_plot *pl, const deap_material *mat, const deap_scene *scene,
                    const deap_sim_options *base);

/* Sweeps of the scene: energy against pre-stretch (the paper's figure 5) and power against
 * frequency. */
void cli_plot_sweeps(cli_plot *pl, const deap_material *mat, const deap_scene *scene);

/* A line of key numbers for index.html (printf format). */
void cli_plot_note(cli_plot *pl, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Write index.html, print where the figures are, free pl. Returns CLI_OK or the exit code of
 * the first failure (CLI_EOUTPUT for an existing file or a write error). NULL: CLI_EOUTPUT. */
int cli_plot_close(cli_plot *pl);

/* The fit's figures: every file against the fitted model, the relaxation function, the
 * correlation matrix, the key numbers; and, when scene is not NULL, the cycle. */
int cli_plot_fit(const char *dir, int force, const deap_params *p, deap_record *const *recs,
                 size_t n, const deap_scene *scene);

#endif
