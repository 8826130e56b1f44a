/* The command-line client: shared argument helpers and the subcommands. Not part of the library. */
#ifndef DEAP_CLI_H
#define DEAP_CLI_H

#include "deapfit/deapfit.h"
#include "params_internal.h" /* in-tree: the CLI reads the parameter set's fields */
#include <stdio.h>

/* Exit codes of the deapfit command. */
enum {
  CLI_OK = 0,
  CLI_EUSAGE = 2,     /* bad command line */
  CLI_EINPUT = 3,     /* unreadable or invalid input file */
  CLI_EFIT = 4,       /* fit failed or did not converge */
  CLI_EOUTPUT = 5,    /* output could not be written (or exists, without --force) */
  CLI_ESIM = 6        /* simulation failed */
};

/* Print "deapfit: <formatted error>" to stderr. */
void cli_print_error(const deap_error *err);
/* Parse a finite double option value; prints a message naming the option on failure. */
int cli_parse_double(const char *opt, const char *text, double *out);
/* Parse a non-negative integer option value. */
int cli_parse_size(const char *opt, const char *text, size_t *out);
/* Parse a value > 0 (unit names it in the message, e.g. "mm"). */
int cli_parse_positive(const char *opt, const char *text, const char *unit, double *out);
/* Parse a whole number >= min. */
int cli_parse_count(const char *opt, const char *text, size_t min, size_t *out);
/* Map a library status to an exit code for the step that failed. */
int cli_exit_for(int status, int step_code);

int cli_fit_main(int argc, char **argv, int main_job);
int cli_synth_main(int argc, char **argv);
int cli_predict_main(int argc, char **argv);
/* `deapfit export --format abaqus|ansys PARAMS.json [-o FILE] ...` (cli_export.c). */
int cli_export_main(int argc, char **argv);
/* `deapfit refit PARAMS.json ...` (cli_refit.c). */
int cli_refit_main(int argc, char **argv);
/* The arguments of a fit command line that shaped the fit (no output options; input files as
 * absolute paths; the main job's positional files as --tensile/--relax) as a JSON array text
 * (caller frees); NULL when out of memory. */
char *cli_fit_arguments_json(int argc, char **argv, int main_job);
/* The parameter file's JSON with "tool.arguments" (arguments_json; NULL = none); caller frees;
 * NULL when out of memory. */
char *cli_params_json_with_arguments(const deap_params *p, const char *arguments_json);
/* The same, written atomically. */
int cli_params_write_with_arguments(const char *path, const deap_params *p, int overwrite,
                                    const char *arguments_json, deap_error *err);
/* End of the main job: simulate the scene (NULL = the default scene) on the fitted parameters and
 * print energy per cycle and limits; as JSON on stdout when json. Returns an exit code. */
int cli_main_simulate(const deap_params *p, const char *scene_path, int json);

#endif
