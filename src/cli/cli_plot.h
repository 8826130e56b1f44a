/* `--plot DIR`: figures (PNG through pngcairo and SVG through svgcairo, PLplot) and an index.html
 * that shows them with the report's key numbers. CLI only: PLplot keeps process-global state, so
 * the library never plots. No file in DIR is replaced without force; each figure is written to a
 * temporary name and renamed into place. */
#ifndef DEAP_CLI_PLOT_H
#define DEAP_CLI_PLOT_H

#include "deapfit/deapfit.h"
#include "deapfit/measure.h"
#include "deapfit/uncertainty.h"
#include "params_internal.h"

typedef struct cli_plot cli_plot;

/* A propagation kept for the energy-distribution figure: the result and its Monte Carlo samples
 * (deap_uq_options.samples layout), and the parameter distribution it propagated (the bands of
 * the fit's figures), all malloc'ed; any may be NULL. */
typedef struct cli_plot_uq {
  deap_uq_result *res;
  double *samples;
  deap_param_dist *dist;
} cli_plot_uq;

/* Allocate keep->samples for opt->n_samples samples and point opt->samples at it (nothing
 * without keep or samples); 0, or -1 when out of memory. */
int cli_plot_uq_prepare(cli_plot_uq *keep, deap_uq_options *opt);

/* Free all three and zero keep (NULL: no-op). */
void cli_plot_uq_free(cli_plot_uq *keep);

/* A figure set in dir (created if absent); title heads index.html. NULL (message printed) when
 * dir cannot be made or out of memory. */
cli_plot *cli_plot_open(const char *dir, int force, const char *title);

/* One test file: measured nominal stress against the model (model[rec->n], Pa) over stretch
 * (tensile) or time (relaxation, its rows thinned evenly in log time with every ramp row kept),
 * with the residual model - measured beneath. index is 1-based. sd[rec->n] (Pa; NULL = none):
 * the model's delta-method sd, drawn as the band model +- 1.96 sd named band in the legend. */
void cli_plot_file(cli_plot *pl, size_t index, const deap_record *rec, const double *model,
                   const double *sd, const char *band);

/* The relaxation function G(t) and its Prony terms on a log time axis (nothing without terms),
 * with the data window window_s[2] (s; NULL or NAN = none) shaded, the terms p flags on a bound
 * (p may be NULL) marked, and the 95 % band of dist's covariance (NULL = none) named band. */
void cli_plot_relaxation(cli_plot *pl, const deap_material *mat, const deap_params *p,
                         const double window_s[2], const deap_param_dist *dist,
                         const char *band);

/* The fitted parameters as a table in index.html: value, the fit's 95 % interval, the block
 * bootstrap's when dist is one (NULL = none), the flags not identifiable and at bound. */
void cli_plot_params(cli_plot *pl, const deap_params *p, const deap_param_dist *dist);

/* The correlation matrix of the fitted parameters (nothing without a covariance). */
void cli_plot_correlation(cli_plot *pl, const deap_params *p);

/* Simulate the scene once more with a trajectory and draw the cycle in the stretch-voltage and
 * charge-voltage planes. base: the simulation options (NULL = defaults). */
void cli_plot_cycle(cli_plot *pl, const deap_material *mat, const deap_scene *scene,
                    const deap_sim_options *base);

/* Sweeps of the scene (default ranges): the operating area in the (pre-stretch, active stretch)
 * plane with each limit's boundary (the paper's figure 4), energy against pre-stretch (figure 5)
 * and power against frequency. */
void cli_plot_sweeps(cli_plot *pl, const deap_material *mat, const deap_scene *scene);

/* The figure of one sweep table of kind (as deap_sweep wrote it) on the scene it swept. */
void cli_plot_sweep_table(cli_plot *pl, deap_sweep_kind kind, const deap_table *t,
                          const deap_scene *scene);

/* The distribution of the harvested energy: histogram of the Monte Carlo samples (samples as
 * deap_uq_options.samples keeps them, r->n_samples rows), the delta method's normal and the 95 %
 * interval (nothing without at least 2 distinct samples). */
void cli_plot_energy(cli_plot *pl, const deap_uq_result *r, const double *samples);

/* A bench trace (deap_measure_read of path with opt gave m): voltage and current against time
 * with the detected phases shaded, and the voltage against the film charge. */
void cli_plot_measure(cli_plot *pl, const char *path, const deap_measure_options *opt,
                      const deap_measure_result *m);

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
 * correlation matrix, the key numbers; and, when scene is not NULL, the cycle and the sweeps;
 * the energy distribution when uq (may be NULL) holds a propagation. */
int cli_plot_fit(const char *dir, int force, const deap_params *p, deap_record *const *recs,
                 size_t n, const deap_scene *scene, const cli_plot_uq *uq);

#endif
