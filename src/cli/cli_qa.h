/* `deapfit reference` and `deapfit check --against REF.json` (cli_qa.c). */
#ifndef DEAP_CLI_QA_H
#define DEAP_CLI_QA_H

#include "cli_opt.h"
#include "deapfit/check.h"
#include "deapfit/record.h"
#include <stddef.h>

/* Exit status of a check against a reference: 0 PASS, these for WARN and FAIL (distinct from the
 * error codes 2-7 of every command). */
enum { CLI_QA_WARN = 8, CLI_QA_FAIL = 9 };

/* The options of `deapfit reference` (cli_qa.c). */
extern const cli_opt_table cli_reference_table;

/* `deapfit reference --tensile F... [--relax F...] -o REF.json [options]` (argv[0] "reference"). */
int cli_reference_main(int argc, char **argv);

/* cli_curves.c: the index of a bundled literature set made of curves (hossain2012-curves), or -1. */
int cli_curves_find(const char *name);

/* The batch's records against curve set `set` under lit_dir, printed (or JSON on stdout):
 * returns 0 (PASS or not covered), 8 (WARN), 9 (FAIL), or CLI_EINPUT (printed). */
int cli_curves_check(int set, const char *lit_dir, const deap_record *const *recs, size_t n,
                     int json);

/* cli_plot_history.c: a control chart per measure of h (batch names[h->n]) in dir (PNG, SVG,
 * index.html; files replaced only with force). Returns CLI_OK or CLI_EOUTPUT (printed). */
int cli_plot_history(const char *dir, int force, const deap_history *h, char *const *names);

/* Nonzero when path holds a deapfit.reference/1 document. */
int cli_qa_is_reference(const char *path);

/* The batch's records against the reference file, printed (or JSON on stdout); returns 0, 8
 * (WARN), 9 (FAIL), or CLI_EINPUT (printed). */
int cli_qa_check(const char *ref_path, const deap_record *const *recs, size_t n, int json);

/* `check --history DIR|LIST --against REF.json`: each batch (a subdirectory of DIR in name order,
 * or one directory per line of LIST; its *.csv files read as relaxation tests when they pass the
 * relaxation checks, else as tensile tests) checked against the reference, in order, as a control
 * chart (deap_qa_history). Returns 0 (no flag), 9 (a point out of limit or a drift), or
 * CLI_EINPUT (printed). */
int cli_qa_history(const char *spec, const char *ref_path, const deap_read_options *ro, double rate, int json,
                   const char *plot_dir, int force);

#endif
