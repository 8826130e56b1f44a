/* What a figure draws, computed without drawing (the CLI's --plot does the drawing: PLplot keeps
 * process-global state, so the library never plots): the rows of a long history worth drawing,
 * 95 % bands by the delta method, and the fate of each Monte Carlo sample of the generator.
 * Private to the library, the in-tree CLI and the tests. */
#ifndef DEAP_FIGURE_DATA_H
#define DEAP_FIGURE_DATA_H

#include "deapfit/model.h"
#include "deapfit/record.h"
#include <stddef.h>

/* The rows of a history to draw, at most max_points (>= 16) of them, ascending, into keep[]
 * (room for max_points). log_time nonzero (a relaxation drawn on a log time axis): every row of
 * the ramp (up to the end of loading: the later of the peak stretch, the first row within 0.1 %
 * of the stretch range of the hold stretch, and the peak |stress|) is kept, the hold is thinned
 * to one row per equal step of log10(time) (rows with time <= 0 are never kept); log_time 0: one
 * row every k. Either way the row of peak |stress| and the last row are kept. stretch may be
 * NULL (a step history: the ramp ends at the peak stress), time may be NULL only when log_time
 * is 0. Returns the number of rows kept (n when n <= max_points, all rows). */
size_t deap_figure_thin(const double *time, const double *stretch, const double *stress, size_t n,
                        int log_time, size_t max_points, size_t *keep);

/* sd[i] = sqrt(J_i C J_i^T) for the rows J_i of the n x n_par row-major Jacobian jac and the
 * n_par x n_par covariance cov (row stride cov_stride): the delta method's standard deviation of
 * each value of a curve. A negative quadratic form (a covariance not positive semi-definite)
 * gives NAN. */
void deap_figure_delta_sd(const double *jac, size_t n, size_t n_par, const double *cov,
                          size_t cov_stride, double *sd);

/* G(t) of the material at time[n] (s, >= 0, strictly increasing) into G, and its delta-method
 * sd over the covariance cov of the material's parameters (deap_material_n_params order: C10,
 * C20, C30, g_1, tau_1, ...; row stride cov_stride; NULL = no sd) into sd (may be NULL).
 * Returns 0, DEAP_EINVAL (no Prony term, bad time), DEAP_ENOMEM. */
int deap_figure_relaxation(const deap_material *mat, const double *time, size_t n,
                           const double *cov, size_t cov_stride, double *G, double *sd);

/* The model's nominal stress over a record's history into model[rec->n] (Pa) and its
 * delta-method sd over the material's parameters (cov as deap_figure_relaxation; NULL = none)
 * into sd (may be NULL): QLV with Prony terms and a time column, the ideal step of
 * stress_instantaneous_Pa for a record without stretch (that stress held fixed: it is not a
 * material parameter), else Yeoh. Returns 0, DEAP_EDATA (nothing to compute the model from),
 * DEAP_EINVAL, DEAP_ENOMEM. */
int deap_figure_model(const deap_material *mat, const deap_record *rec,
                      double stress_instantaneous_Pa, const double *cov, size_t cov_stride,
                      double *model, double *sd);

/* What became of a Monte Carlo sample of the generator. */
typedef enum deap_sample_fate {
  DEAP_SAMPLE_WITHIN = 0,   /* simulated, every limit's margin >= 0 */
  DEAP_SAMPLE_CROSSED = 1,  /* simulated, crosses rupture, breakdown or pull-in, keeps tension */
  DEAP_SAMPLE_SLACK = 2,    /* simulated, loses tension (the film goes slack), whatever else */
  DEAP_SAMPLE_FAILED = 3,   /* did not simulate (NAN harvested energy) */
  DEAP_N_SAMPLE_FATES = 4
} deap_sample_fate;

/* The fate of one sample row (deap_uq_options.samples layout: DEAP_UQ_N_OUTPUTS outputs). */
deap_sample_fate deap_figure_sample_fate(const double *row);

#endif
