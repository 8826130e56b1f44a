/* Uncertainty of the generator outputs in the CLI: runs the library's propagation with a
 * terminal progress line, prints the intervals, attaches the JSON. CLI only (prints). */
#ifndef DEAP_CLI_UQ_H
#define DEAP_CLI_UQ_H

#include "deapfit/uncertainty.h"
#include <stdio.h>

/* The block bootstrap of a fit from its records (the covariance that holds for correlated
 * residuals) into dist. Returns 0, or nonzero after a warning on stderr saying that only the
 * noise-only covariance is available (a fit without Yeoh constants is silently skipped). */
int cli_uq_bootstrap(const deap_params *p, const deap_record *const *records, size_t n_records,
                     deap_param_dist *dist);

/* The parameter distribution (p given: the set's own noise-only covariance; p NULL: dist is
 * already filled) propagated through the scene with opt (NULL = defaults).
 * Prints errors to stderr; returns a CLI exit code. */
int cli_uq_run(const deap_params *p, const deap_scene *scene, const deap_uq_options *opt,
               deap_param_dist *dist, deap_uq_result *res);

/* Energy per cycle with its 95 % interval, the other outputs, limit crossings and the
 * extrapolation note, with units. */
void cli_uq_print(FILE *out, const deap_param_dist *dist, const deap_uq_result *res);

/* doc (a JSON object text, malloc'ed) with "key": value appended; frees doc and value (both
 * malloc'ed, either may be NULL: then NULL); NULL on OOM. */
char *cli_json_attach(char *doc, const char *key, char *value);

#endif
