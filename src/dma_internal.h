/* Private: the steps of deap_dma_fit (dma_shift.c: the overlap construction and the shift
 * functions; dma_prony.c: the Prony series of the master curve). */
#ifndef DEAP_DMA_INTERNAL_H
#define DEAP_DMA_INTERNAL_H

#include "deapfit/dma.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* deap_dma_read on bytes in memory (label names them in messages and the sweep's path; its
 * sha256 is left empty). The fuzz target uses this. */
int deap__dma_parse_buffer(const char *label, const unsigned char *buf, size_t len,
                           deap_dma_sweep **out, deap_error *err);

/* The free shifts of the sweep's groups taken in order[0..out->n_temps) (ascending temperature)
 * by pairwise overlap of log E' and log E'' of neighbours (a cubic in log f of each curve, the
 * other curve's points inside its range compared with it), chained from out->reference_index.
 * Fills out->overlap_log10_aT and its standard error, and cov (n_temps x n_temps, row-major):
 * the pairwise variances summed along the common part of two paths from the reference.
 * Returns 0 or DEAP_EDATA (neighbours that do not overlap). */
int deap__dma_overlap_shifts(const deap_dma_sweep *s, const size_t *order, deap_dma_result *out,
                             double *cov, deap_error *err);

/* WLF and Arrhenius fitted to out->log10_aT with covariance cov (n_temps x n_temps) by
 * generalised least squares. Returns 0 or a solver status. */
int deap__dma_shift_functions(deap_dma_result *out, const double *cov, deap_error *err);

/* The Prony series of the master curve, and (refine) the shifts with it; fills the Prony part
 * of out, out->log10_aT and its standard error, and cov (n_temps^2) of the shifts. */
int deap__dma_prony(const deap_dma_sweep *s, const size_t *order, const deap_dma_options *opt,
                    deap_dma_result *out, double *cov, deap_error *err);

#endif
