/* The command-line client: shared argument helpers and the subcommands. Not part of the library. */
#ifndef DEAP_CLI_H
#define DEAP_CLI_H

#include "deapfit/deapfit.h"
#include "deapfit/uncertainty.h"
#include "params_internal.h" /* in-tree: the CLI reads the parameter set's fields */
#include "cli_opt.h"
#include <stdio.h>

/* Exit codes of the deapfit command: one meaning in every command (README's table). */
enum {
  CLI_OK = 0,
  CLI_EUSAGE = 2,     /* bad command line */
  CLI_EINPUT = 3,     /* unreadable or invalid input file */
  CLI_EFIT = 4,       /* fit failed or did not converge */
  CLI_EOUTPUT = 5,    /* output could not be written (or exists, without --force) */
  CLI_ESIM = 6,       /* simulation failed */
  CLI_EBATCH = 7,     /* fit --batch: at least one file failed (each file's code is in the summary) */
  CLI_WARN = 8,       /* check: the verdict is WARN */
  CLI_FAIL = 9,       /* check: the verdict is FAIL */
  CLI_ENOMEM = 10     /* out of memory */
};

/* "deapfit: out of memory" on stderr; returns CLI_ENOMEM. */
int cli_out_of_memory(void);

/* Print "deapfit: <formatted error>" to stderr. */
void cli_print_error(const deap_error *err);
/* A record without a time column read as a constant-rate test (--stretch-rate R, 1/s):
 * t_0 = 0, t_i = t_{i-1} + |stretch_i - stretch_{i-1}| / R (at least 1 ns apart), so a
 * loading-unloading curve runs at R on the way up and down. A record with a time column, or
 * rate <= 0, is left as read. Returns 0 or the library status (err set; *rec unchanged). */
int cli_record_at_rate(deap_record **rec, double rate, deap_error *err);
/* The records of one file (deap_record_read_set: one per curve of a file keyed by an id
 * column), each then given time from rate as cli_record_at_rate does. On failure *recs is
 * NULL and *n 0. */
int cli_read_set(const char *path, const deap_read_options *o, double rate, deap_record ***recs,
                 size_t *n, deap_error *err);
/* cli_read_set of path, its records appended to *recs (realloc'd; *n records, updated). */
int cli_append_set(const char *path, const deap_read_options *o, double rate,
                   deap_record ***recs, size_t *n, deap_error *err);
/* Map a library status to an exit code for the step that failed (out of memory: CLI_ENOMEM). */
int cli_exit_for(int status, int step_code);

/* Remove the atomic writer's temporaries and die of the signal on SIGHUP, SIGINT, SIGQUIT,
 * SIGTERM, SIGPIPE, SIGALRM, SIGUSR1/2, SIGXCPU, SIGVTALRM (those not ignored at start);
 * ignore SIGXFSZ so a file-size limit is a write error. Call once at start. */
void cli_install_signal_cleanup(void);
/* A batch's running child process (0 = none): the signal handler passes its signal on. */
void cli_set_child(long pid);

/* Progress on stderr (cli_progress.c): on when stderr is a terminal, forced by --progress,
 * off with --quiet; setup takes both options out of argv (any command) and makes stdout line
 * buffered. cli_progress is a deap_progress_fn (user unused, never cancels); cli_progress_end
 * clears a line still shown, before other output goes to stderr. */
void cli_progress_setup(int *argc, char **argv);
int cli_progress_on(void);
void cli_progress_off(void);
int cli_progress(const char *stage, double fraction, void *user);
void cli_progress_end(void);
/* The same for a stage whose total is not known ahead: the count done so far. */
void cli_progress_count(const char *stage, size_t done);

int cli_fit_main(int argc, char **argv, int main_job);
/* `deapfit fit --batch DIR|LIST -o OUTDIR [fit options]` (argv[0] is "fit"). */
int cli_batch_main(int argc, char **argv);
/* `deapfit fit ...`: the batch when argv (parsed through the batch's table) holds --batch, else
 * the single fit. */
int cli_fit_or_batch_main(int argc, char **argv);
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
/* The parameter file's JSON with "tool.arguments" (arguments_json; NULL = none) and
 * "covariance_bootstrap" (bootstrap: the block bootstrap of the fit; NULL = none, the file then
 * has only the fit's noise-only "covariance"); caller frees; NULL when out of memory. */
char *cli_params_json_with_arguments(const deap_params *p, const char *arguments_json,
                                     const deap_param_dist *bootstrap);
/* The same, written atomically. */
int cli_params_write_with_arguments(const char *path, const deap_params *p, int overwrite,
                                    const char *arguments_json, const deap_param_dist *bootstrap,
                                    deap_error *err);
/* `deapfit dma FILE [--reference-temperature C] [--prony-terms N] [--json] [-o OUT.json]`
 * (cli_dma.c). */
int cli_dma_main(int argc, char **argv);
/* `deapfit measure TRACE.csv [--shunt OHM] [--json] [--compare PARAMS.json SCENE.json]`. */
int cli_measure_main(int argc, char **argv);
/* End of the main job: simulate the scene (NULL = the default scene) on the fitted parameters and
 * print energy per cycle with its 95 % interval (bootstrap: the block bootstrap over the fitted
 * records, as stored in the parameter file; NULL = the fit's noise-only covariance, said so) and
 * limits; as JSON on stdout when json. Returns an exit code.
 * keep (may be NULL): the propagation and its samples are handed over for the energy figure. */
struct cli_plot_uq;
int cli_main_simulate(const deap_params *p, const deap_param_dist *bootstrap,
                      const char *scene_path, int json, struct cli_plot_uq *keep);
/* The main job's --scene read and validated as cli_main_simulate reads it, before any work (a
 * bad scene is not found after the fit has run and -o was written): 0, or CLI_EINPUT (printed). */
int cli_main_scene_checked(const char *path);

#endif
