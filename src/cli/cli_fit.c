/* `deapfit fit` and the main job `deapfit TENSILE.csv [RELAX.csv]`. */
#include "cli.h"
#include "cli_plot.h"
#include "cli_qa.h"
#include "cli_uq.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* The options of fit and of the main job, local ids. */
enum {
  F_ALLOW_COMPRESSION = CLI_ID_LOCAL,
  F_ALLOW_NONRELAXING,
  F_BATCH,
  F_PRONY_TERMS,
  F_CRITERION,
  F_BRANCH,
  F_WEIGHT,
  F_BACKEND,
  F_LINEAR_SOLVER,
  F_MAX_ITERATIONS,
  F_THREADS,
  F_MAX_ROWS,
  F_STARTS,
  F_ACCEPT_POOR,
  F_CHECK_RANGE,
  F_SLACK,
  F_TENSION_ONLY,
  F_FORMULATION,
  F_NO_PREDICTION_ERROR,
  F_COMPARE_FORMULATIONS,
  F_SCENE,
  F_AGAINST,
  F_NO_SIMULATE,
  F_NOISE_INTERVALS
};

static int accept_backend(const char *v) { return deap_lsq_backend_find(v) ? 0 : -1; }
/* Model and fit: the options that shape the fit (recorded for refit, passed on by a batch). */
static const cli_opt fit_model_opts[] = {
    {.type = CLI_OPT_COUNT, .id = F_PRONY_TERMS, .name = "--prony-terms", .arg = "N|auto",
     .choices = "auto", .lo = 0, .hi = DEAP_MAX_PRONY, .def = "auto",
     .help = "Prony terms (default auto: 1-6 by AICc when relaxation files are\n"
             "given, none otherwise)"},
    {.type = CLI_OPT_CHOICE, .id = F_CRITERION, .name = "--criterion", .arg = "aicc|bic|cv",
     .choices = "aicc|bic|cv", .def = "aicc", .flags = CLI_OPT_ANY_CASE,
     .help = "term-count criterion for auto (default aicc; cv: the worst\n"
             "leave-one-file-out prediction error, two files or more)"},
    {.type = CLI_OPT_CHOICE, .id = F_BRANCH, .name = "--branch", .arg = "loading|all",
     .choices = "loading|all",
     .help = "tensile rows used: loading branch (default without Prony terms) or\n"
             "the whole history (default with Prony terms)"},
    {.type = CLI_OPT_CHOICE, .id = F_WEIGHT, .name = "--weight", .arg = "auto|none|range",
     .choices = "auto|none|range", .def = "auto",
     .help = "auto: ordinary least squares for one file, 1/(stress range)\n"
             "per file for several"},
    {.type = CLI_OPT_CHOICE, .id = F_BACKEND, .name = "--backend", .arg = "gsl|ceres|lm",
     .choices = "gsl|ceres|lm", .accept = accept_backend,
     .help = "least-squares backend (default: lm, deapfit's normal-equations LM,\n"
             "for a purely hyperelastic fit; gsl with Prony terms)"},
    {.type = CLI_OPT_CHOICE, .id = F_LINEAR_SOLVER, .name = "--linear-solver",
     .arg = "cholesky|qr", .choices = "cholesky|qr", .def = "cholesky",
     .help = "how the gsl backend solves each step: normal equations\n"
             "(default, faster) or QR of the Jacobian (for ill-conditioned data)"},
    {.type = CLI_OPT_COUNT, .id = F_MAX_ITERATIONS, .name = "--max-iterations", .arg = "N",
     .lo = 1, .hi = 0, .def = "200", .help = "(default 200)"},
    {.type = CLI_OPT_COUNT, .id = F_THREADS, .name = "--threads", .arg = "N", .lo = 1, .hi = 0,
     .flags = CLI_OPT_NOREC, /* the results are identical for any thread count */
     .help = "auto term search: term counts fitted at once (default: one per\n"
             "CPU; the result does not depend on it)"},
    {.type = CLI_OPT_COUNT, .id = F_MAX_ROWS, .name = "--max-rows", .arg = "N", .lo = 0, .hi = -1,
     .help = "downsample each file to about N rows, N = 0 (all rows) or >= 4\n"
             "(default: every row; a term-count search compares its counts\n"
             "on at most 4000 rows per file, then refits the chosen one on\n"
             "every row; N caps the search and the answer alike)"},
    {.type = CLI_OPT_COUNT, .id = F_STARTS, .name = "--starts", .arg = "N", .lo = 1,
     .hi = DEAP_MAX_STARTS, .def = "1",
     .help = "starting points per Prony term count, 1 to 64 (default 1: the\n"
             "variable-projection start; more add spread log-tau grids)"},
    {.type = CLI_OPT_FLAG, .id = F_ACCEPT_POOR, .name = "--accept-poor-fit",
     .help = "write (and simulate) a fit that explains nothing (R^2 <= 0,\n"
             "constant stress, no stretch range), every constant flagged"},
    {.type = CLI_OPT_NUMBER, .id = F_CHECK_RANGE, .name = "--check-range", .arg = "L",
     .example = "2", .help = "also check Drucker stability up to stretch L"},
    {.type = CLI_OPT_CHOICE, .id = F_SLACK, .name = "--slack", .arg = "film|cut|none",
     .choices = "film|cut|none", .accept = cli_accept_slack, .def = "film",
     .help = "a film carries no compression (default film: while slack it\n"
             "has its own, zero-stress stretch and relaxes at it until the grip\n"
             "takes it up again; cut: the stress cut at 0; none: compression\n"
             "allowed). --tension-only is an alias of --slack cut"},
    {.type = CLI_OPT_FLAG, .id = F_TENSION_ONLY, .name = "--tension-only",
     .flags = CLI_OPT_SHOWN_ABOVE, .help = "(the former --slack cut)"},
    {.type = CLI_OPT_CHOICE, .id = F_FORMULATION, .name = "--formulation", .arg = "nominal|cauchy",
     .choices = "nominal|cauchy", .accept = cli_accept_formulation, .def = "nominal",
     .help = "what the Prony series relaxes: the nominal stress\n"
             "(default) or the Cauchy stress (the FE codes' model, for export)"},
    {.type = CLI_OPT_FLAG, .id = F_NO_PREDICTION_ERROR, .name = "--no-prediction-error",
     .help = "skip the leave-one-file-out prediction error (on by default\n"
             "with two files or more: each file refitted without it)"},
    {.type = CLI_OPT_FLAG, .id = F_COMPARE_FORMULATIONS, .name = "--compare-formulations",
     .help = "also fit with the other formulation and print both fits'\n"
             "cost and prediction error (what the FE formulation costs)"},
    {.type = CLI_OPT_END},
};

/* Output: not recorded for refit (refit takes them from its own command line only). */
static const cli_opt fit_output_opts[] = {
    {.type = CLI_OPT_OUTPUT, .id = CLI_ID_OUTPUT, .name = "--output", .alias = "-o", .arg = "FILE",
     .flags = CLI_OPT_NOREC, .help = "parameter file (JSON, deapfit.params/1); '-' = stdout"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force",
     .flags = CLI_OPT_NOREC | CLI_OPT_FORCE, .help = "replace an existing output file"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_JSON, .name = "--json", .flags = CLI_OPT_NOREC,
     .help = "print the parameter JSON on stdout instead of the report"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_VERBOSE, .name = "--verbose", .alias = "-v",
     .flags = CLI_OPT_NOREC,
     .help = "print solver progress (candidate term counts, starts) to stderr"},
    {.type = CLI_OPT_FLAG, .id = F_NOISE_INTERVALS, .name = "--noise-intervals", .flags = CLI_OPT_NOREC,
     .help = "print the noise-only interval (the fit's own covariance) beside\n"
             "the block-bootstrap one the report and the energy use"},
    {.type = CLI_OPT_DIR, .id = CLI_ID_PLOT, .name = "--plot", .arg = "DIR", .flags = CLI_OPT_NOREC,
     .help = "figures (PNG, SVG) and DIR/index.html: every file against the\n"
             "model with residuals, G(t), the correlation matrix and (main\n"
             "job) the cycle; existing files replaced only with --force"},
    {.type = CLI_OPT_END},
};

#define FIT_USAGE                                                                                 \
  "Usage: deapfit fit --tensile FILE... [--relax FILE...] -o OUT.json [options]\n"               \
  "       deapfit TENSILE.csv [RELAX.csv] [more files with --tensile/--relax] [options]\n"       \
  "\n"                                                                                          \
  "Input files (CSV; column roles and units from the header, e.g. 'stretch', 'strain [%]',\n"   \
  "'displacement (mm)', 'stress [kPa]', 'force (N)', 'time [s]', or a units row):\n"
#define FIT_EPILOGUE                                                                              \
  "The same file given twice is refused. A fit whose C10 <= 0 is not a material: nothing\n"      \
  "is written. A tensile file shaped like a relaxation test (ramp, then hold) is fitted\n"       \
  "as given, with a warning.\n"                                                                 \
  "Exit codes: 0 ok, 2 usage, 3 bad input, 4 fit failed, did not converge, explains\n"          \
  "nothing or is not a material, 5 output, 6 simulation failed, 10 out of memory.\n"

/* The entries of fit and of the main job; main_only: the flags of the main job's own options
 * (CLI_OPT_NOT_HERE in fit's table: listed, refused). */
#define FIT_ENTRIES(main_only, batch_entry)                                                       \
  {.type = CLI_OPT_GROUP, .group = cli_opts_help},                                              \
  {.type = CLI_OPT_GROUP, .group = cli_opts_input_files},                                       \
  {.type = CLI_OPT_GROUP, .group = cli_opts_reading},                                           \
  {.type = CLI_OPT_FLAG, .id = F_ALLOW_COMPRESSION, .name = "--allow-compression",              \
   .help = "accept stretch < 1 in tensile files"},                                               \
  {.type = CLI_OPT_FLAG, .id = F_ALLOW_NONRELAXING, .name = "--allow-nonrelaxing",              \
   .help = "fit relaxation files whose stress does not decrease"},                               \
  batch_entry,                                                                                  \
  {.type = CLI_OPT_TEXT, .help = "Model and fit:"},                                             \
  {.type = CLI_OPT_GROUP, .group = fit_model_opts},                                             \
  {.type = CLI_OPT_TEXT, .help = "Output:"},                                                    \
  {.type = CLI_OPT_GROUP, .group = fit_output_opts},                                            \
  {.type = CLI_OPT_TEXT, .help = "Main job only:"},                                             \
  {.type = CLI_OPT_INPUT, .id = F_SCENE, .name = "--scene", .arg = "FILE",                      \
   .flags = CLI_OPT_NOREC | (main_only),                                                        \
   .help = "generator scene to simulate (default: the paper's design scene)"},                   \
  {.type = CLI_OPT_FLAG, .id = F_NO_SIMULATE, .name = "--no-simulate",                          \
   .flags = CLI_OPT_NOREC | (main_only), .help = "stop after the fit"},                           \
  {.type = CLI_OPT_INPUT, .id = F_AGAINST, .name = "--against", .arg = "REF.json",               \
   .flags = CLI_OPT_NOREC | (main_only),                                                        \
   .help = "also check the input files against a reference of deapfit\n"                        \
           "reference; the report carries its verdict, the exit status stays\n"                 \
           "the main job's (text report only)"},                                                 \
  {.type = CLI_OPT_END}

#define FIT_BATCH_ENTRY                                                                           \
  {.type = CLI_OPT_STRING, .id = F_BATCH, .name = "--batch", .arg = "DIR|LIST",                   \
   .flags = CLI_OPT_NOREC,                                                                      \
   .help = "fit each file of DIR or LIST on its own (see deapfit help batch)"}
#define FIT_NO_ENTRY {.type = CLI_OPT_TEXT}

static const cli_opt fit_entries[] = {FIT_ENTRIES(CLI_OPT_NOT_HERE, FIT_BATCH_ENTRY)};
static const cli_opt main_entries[] = {FIT_ENTRIES(0, FIT_NO_ENTRY)};

const cli_opt_table cli_fit_table = {.command = "fit", .help_cmd = "fit", .usage = FIT_USAGE,
                                     .epilogue = FIT_EPILOGUE, .width = 20, .opts = fit_entries};
const cli_opt_table cli_main_table = {.command = NULL, .help_cmd = "main", .usage = FIT_USAGE,
                                      .epilogue = FIT_EPILOGUE, .width = 20, .opts = main_entries};

typedef struct file_arg {
  const char *path;
  deap_test_kind kind;
  deap_mode mode; /* the --mode before it (uniaxial when none) */
} file_arg;

/* The block-bootstrap standard error of parameter `name` (physical units), NAN without one. */
static double boot_se(const deap_param_dist *boot, const char *name) {
  for (size_t j = 0; boot && j < boot->n; j++) {
    char b[32];
    if (!strcmp(deap_uq_param_name(j, b, sizeof b), name)) {
      const double v = boot->covariance[j * DEAP_UQ_MAX_P + j];
      return v > 0 ? sqrt(v) : NAN;
    }
  }
  return NAN;
}

/* One row of the parameter table: the value with the interval the energy uses (the block
 * bootstrap, 95 % = +- 1.96 SE), the noise-only one beside it when asked (or when there is no
 * bootstrap: then labelled so); a parameter flagged not identifiable shows no number that could
 * be read as a confident one. */
static void print_value(FILE *o, const deap_params *p, const deap_param_dist *boot, int noise,
                        int i, const char *unit, double scale) {
  if (!p->identifiable[i]) {
    fprintf(o, "  %-8s = %-18s (the fit stopped at %.4g %s; no interval)\n", p->names[i],
            p->at_bound[i] ? "at bound" : "not identified", p->value[i] / scale, unit);
    return;
  }
  const double v = p->value[i] / scale, b = boot_se(boot, p->names[i]) / scale;
  fprintf(o, "  %-8s = %13.6g %-3s", p->names[i], v, unit);
  if (isfinite(b))
    fprintf(o, "  +- %-10.4g 95%% [%.6g, %.6g] block bootstrap", b, v - 1.96 * b, v + 1.96 * b);
  if (noise || !isfinite(b))
    fprintf(o, "%s+- %.4g 95%% [%.6g, %.6g] noise only", isfinite(b) ? "; " : "  ",
            p->std_error[i] / scale, p->ci95_low[i] / scale, p->ci95_high[i] / scale);
  fprintf(o, "\n");
}

/* The model the values belong to, and how well it predicts files it was not fitted to. */
static void print_prediction_error(FILE *o, const deap_params *p) {
  static const char *slack_text[] = {
      "none (the model's compression is kept)",
      "cut (the stress cut at 0; internal variables follow the grip)",
      "film (a slack film has its own zero-stress stretch and relaxes at it until the grip takes "
      "it up again)"};
  const int s = (int)p->material.slack;
  fprintf(o, "  model: QLV on the %s stress; slack %s\n",
          p->material.formulation == DEAP_FORM_QLV_CAUCHY ? "Cauchy (FE-consistent)" : "nominal",
          s >= 0 && s < 3 ? slack_text[s] : "?");
  const deap_prediction_error *e = &p->prediction_error;
  if (!e->method[0]) return;
  fprintf(o, "\nPrediction error (%s: each file predicted from a fit of the others; RMS over all "
             "its rows, %% of its peak; %.3g s):\n", e->method, e->seconds);
  for (size_t i = 0; i < e->n_files; i++) {
    if (isfinite(e->per_file[i].rms_pct))
      fprintf(o, "  [%zu] %6.2f%%  (%.4g kPa)%s\n", i + 1, e->per_file[i].rms_pct,
              e->per_file[i].rms_Pa / 1e3, e->per_file[i].converged ? "" : "  refit NOT converged");
    else
      fprintf(o, "  [%zu]    n/a   (no stretch column, or no stretch record left to fit)\n", i + 1);
  }
  fprintf(o, "  worst %.2f%%\n", e->worst_pct);
}

/* Which rows the term-count search and the fit that is the answer used (cap 0 = every row). */
static void print_rows(FILE *o, const deap_fit_rows *r) {
  if (!r->final_used) return;
  fprintf(o, "  rows: ");
  if (r->search_used) {
    fprintf(o, "term-count search on %zu of %zu rows", r->search_used, r->available);
    if (r->search_cap) fprintf(o, " (at most %zu per file)", r->search_cap);
    fprintf(o, "; ");
  }
  fprintf(o, "%s on %zu of %zu rows", r->search_used ? "final fit" : "fit", r->final_used, r->available);
  if (r->final_cap && r->final_used < r->available) fprintf(o, " (at most %zu per file)", r->final_cap);
  if (isfinite(r->search_C10))
    fprintf(o, ", refitted from the search's optimum (C10 %.6g kPa there)", r->search_C10 / 1e3);
  fprintf(o, "\n");
}

static void print_report(FILE *o, const deap_params *p, const deap_param_dist *boot, int noise) {
  fprintf(o, "deapfit %s: fit of %zu file%s\n", deap_version(), p->n_inputs, p->n_inputs == 1 ? "" : "s");
  for (size_t i = 0; i < p->n_inputs; i++) {
    const deap_input_stat *s = &p->inputs[i];
    fprintf(o, "  [%zu] %s (%s, %s): %zu rows, %zu used", i + 1, s->path,
            s->kind == DEAP_TEST_RELAXATION ? "relaxation" : "tensile", deap_mode_get(s->mode)->name,
            s->rows, s->rows_used);
    if (isfinite(s->peak_stretch)) fprintf(o, ", peak stretch %.4g", s->peak_stretch);
    fprintf(o, ", peak stress %.4g kPa\n", s->peak_stress_Pa / 1e3);
  }
  fprintf(o, "\nParameters (instantaneous Yeoh constants; stress in kPa, tau in s; +- is the %s "
             "standard error%s):\n", boot ? "block-bootstrap" : "noise-only",
          boot ? ", the interval the energy uses" : ": no block bootstrap, too narrow for real data");
  for (size_t i = 0; i < p->n_fit_params; i++) {
    const char *n = p->names[i];
    if (n[0] == 'C' || !strncmp(n, "sigma0", 6)) print_value(o, p, boot, noise, (int)i, "kPa", 1e3);
    else if (!strncmp(n, "tau", 3)) print_value(o, p, boot, noise, (int)i, "s", 1);
    else print_value(o, p, boot, noise, (int)i, "-", 1);
  }
  if (p->material.n_prony > 0) {
    /* g_inf = 1 - sum g_k: its bootstrap variance is the sum of the g block of the covariance */
    double var = boot ? 0 : NAN;
    for (size_t a = 0; boot && a < boot->n; a++)
      for (size_t b = 0; b < boot->n; b++) {
        char na[32], nb[32];
        deap_uq_param_name(a, na, sizeof na);
        deap_uq_param_name(b, nb, sizeof nb);
        if (!strncmp(na, "g_", 2) && !strncmp(nb, "g_", 2)) var += boot->covariance[a * DEAP_UQ_MAX_P + b];
      }
    const double g = deap_material_g_inf(&p->material), b = var > 0 ? sqrt(var) : NAN;
    fprintf(o, "  %-8s = %13.6g -  ", "g_inf", g);
    if (isfinite(b)) fprintf(o, "  +- %-10.4g 95%% [%.6g, %.6g] block bootstrap", b, g - 1.96 * b, g + 1.96 * b);
    if (noise || !isfinite(b))
      fprintf(o, "%s+- %.4g noise only", isfinite(b) ? "; " : "  ", p->stderr_g_inf);
    fprintf(o, "\n");
  }
  if (p->prony_selection[0]) fprintf(o, "  term count: %s\n", p->prony_selection);
  print_rows(o, &p->rows);
  fprintf(o, "\nFit: backend %s, %d iterations, %s (%s)\n", p->backend, p->iterations,
          p->converged ? "converged" : "NOT CONVERGED", p->termination);
  fprintf(o, "  RMS residual %.4g kPa, R^2 %.6f, %zu rows, %d degrees of freedom, "
             "condition number of J^T J %.3g\n",
          p->rms_Pa / 1e3, p->r2, p->n_observations, p->dof, p->condition_number);
  for (size_t i = 0; i < p->n_inputs; i++) {
    const deap_input_stat *s = &p->inputs[i];
    fprintf(o, "  [%zu] RMS %.4g kPa (%.2f%% of peak), R^2 %.6f", i + 1, s->rms_Pa / 1e3,
            100 * s->rms_Pa / fabs(s->peak_stress_Pa), s->r2);
    if (isfinite(s->stress_instantaneous_Pa))
      fprintf(o, ", instantaneous stress %.6g kPa", s->stress_instantaneous_Pa / 1e3);
    fprintf(o, "\n");
  }
  print_prediction_error(o, p);
  if (p->n_fit_params > 1 && p->has_covariance) {
    fprintf(o, "\nCorrelation matrix:\n          ");
    for (size_t j = 0; j < p->n_fit_params; j++) fprintf(o, "%9s", p->names[j]);
    fprintf(o, "\n");
    for (size_t i = 0; i < p->n_fit_params; i++) {
      fprintf(o, "  %-8s", p->names[i]);
      for (size_t j = 0; j < p->n_fit_params; j++)
        fprintf(o, "%9.4f", p->correlation[i * DEAP_MAX_FIT_PARAMS + j]);
      fprintf(o, "\n");
    }
  }
  if (isfinite(p->material.C10)) {
    fprintf(o, "\nDrucker stability (fitted stretch range 1 to %.4g):", p->stability[0].range_max);
    for (int m = 0; m < DEAP_N_MODES; m++) {
      double u = p->stability[m].first_unstable_stretch;
      if (isfinite(u)) fprintf(o, " %s unstable from %.4g;", deap_mode_get((deap_mode)m)->name, u);
      else fprintf(o, " %s stable;", deap_mode_get((deap_mode)m)->name);
    }
    fprintf(o, "\n");
    if (p->stability_check[0].range_max > 0) {
      fprintf(o, "Drucker stability (check range 1 to %.4g):", p->stability_check[0].range_max);
      for (int m = 0; m < DEAP_N_MODES; m++) {
        double u = p->stability_check[m].first_unstable_stretch;
        if (isfinite(u)) fprintf(o, " %s unstable from %.4g;", deap_mode_get((deap_mode)m)->name, u);
        else fprintf(o, " %s stable;", deap_mode_get((deap_mode)m)->name);
      }
      fprintf(o, "\n");
    }
  }
  if (p->warnings[0]) {
    fprintf(o, "\nWarnings:\n");
    const char *s = p->warnings;
    while (*s) {
      const char *e = strstr(s, "; ");
      int len = e ? (int)(e - s) : (int)strlen(s);
      fprintf(o, "  - %.*s\n", len, s);
      if (!e) break;
      s = e + 2;
    }
  }
}

static int progress_stderr(const char *stage, double fraction, void *user) {
  (void)user;
  fprintf(stderr, "deapfit: %s ... %3.0f%%\n", stage, 100 * fraction);
  return 0;
}

/* The command line of `fit` and the main job. */
typedef struct fit_args {
  deap_fit_options fo;
  deap_read_options ro;
  const cli_opt_table *table;
  const char *output, *scene, *plot_dir, *against;
  double stretch_rate; /* 1/s: time of a file without a time column (0 = none given) */
  char *arguments; /* JSON array of the arguments that shaped the fit (cli_refit.c) */
  int force, json, verbose, no_simulate, main_job, accept_poor, compare_formulations;
  int noise_intervals; /* --noise-intervals: the noise-only interval beside the bootstrap's */
  file_arg *files;
  size_t n_files;
  int positional;
  deap_mode cur_mode; /* of the files after the last --mode (uniaxial before the first) */
} fit_args;

static void add_file(fit_args *c, const char *path, deap_test_kind kind) {
  c->files[c->n_files++] = (file_arg){.path = path, .kind = kind, .mode = c->cur_mode};
}

/* A positional argument: the main job's first (tensile) and second (relaxation) file. */
static int fit_positional(fit_args *c, const char *a) {
  if (!c->main_job)
    return cli_opt_error(c->table, "unexpected argument '%s' (input files go after --tensile or "
                                   "--relax)", a);
  if (c->positional >= 2)
    return cli_opt_error(c->table, "more than two positional files; give further files with "
                                   "--tensile or --relax");
  add_file(c, a, c->positional++ == 0 ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION);
  return 0;
}

/* The options of the input files and of how they are read. */
static int fit_input_opt(fit_args *c, const cli_opt *o, const cli_opt_value *v) {
  switch (o->id) {
  case CLI_ID_TENSILE: add_file(c, v->text, DEAP_TEST_TENSILE); break;
  case CLI_ID_RELAX: add_file(c, v->text, DEAP_TEST_RELAXATION); break;
  case CLI_ID_MODE: deap_mode_parse(v->text, &c->cur_mode); break;
  case CLI_ID_GAUGE_LENGTH: c->ro.gauge_length_m = v->number * 1e-3; break;
  case CLI_ID_AREA: c->ro.area_m2 = v->number * 1e-6; break;
  case CLI_ID_COLUMNS: c->ro.columns = v->text; break;
  case CLI_ID_STRETCH_RATE: c->stretch_rate = v->number; break;
  case F_ALLOW_COMPRESSION: c->ro.allow_compression = 1; break;
  case F_ALLOW_NONRELAXING: c->ro.allow_nonrelaxing = 1; break;
  default: return -1;
  }
  return 0;
}

/* The model's and the fit's options. */
static int fit_model_opt(fit_args *c, const cli_opt *o, const cli_opt_value *v) {
  static const deap_criterion criteria[] = {DEAP_CRIT_AICC, DEAP_CRIT_BIC, DEAP_CRIT_CV};
  static const deap_branch branches[] = {DEAP_BRANCH_LOADING, DEAP_BRANCH_ALL};
  static const deap_weighting weights[] = {DEAP_WEIGHT_AUTO, DEAP_WEIGHT_NONE, DEAP_WEIGHT_RANGE};
  deap_fit_options *fo = &c->fo;
  switch (o->id) {
  case F_PRONY_TERMS: fo->prony_terms = v->choice == 0 ? DEAP_PRONY_AUTO : (int)v->count; break;
  case F_CRITERION: fo->criterion = criteria[v->choice]; break;
  case F_BRANCH: fo->branch = branches[v->choice]; break;
  case F_WEIGHT: fo->weighting = weights[v->choice]; break;
  case F_BACKEND: fo->backend = v->text; break;
  case F_LINEAR_SOLVER: fo->lsq.linear_solver = v->choice ? DEAP_LSQ_QR : DEAP_LSQ_CHOLESKY; break;
  case F_MAX_ITERATIONS: fo->lsq.max_iterations = v->count > 1000000000 ? 1000000000 : (int)v->count; break;
  case F_THREADS: fo->threads = v->count > 64 ? 64 : (int)v->count; break;
  case F_MAX_ROWS:
    if (v->count > 0 && v->count < DEAP_MIN_ROWS_PER_FILE)
      return cli_opt_error(c->table, "--max-rows %ld cannot be honoured: the row selection keeps "
                           "the first row, the peak and rows after it; the smallest value that "
                           "works is %d (0 = all rows)", v->count, DEAP_MIN_ROWS_PER_FILE);
    fo->max_rows_per_file = (size_t)v->count;
    break;
  case F_STARTS: fo->n_starts = (int)v->count; break;
  case F_ACCEPT_POOR: c->accept_poor = 1; break;
  case F_CHECK_RANGE:
    if (!(v->number > 1)) return cli_opt_bad(c->table, o, v->text, "a stretch > 1");
    fo->check_range_max = v->number;
    break;
  case F_SLACK: deap_slack_parse(v->text, &fo->slack); break;
  case F_TENSION_ONLY: fo->slack = DEAP_SLACK_CUT; break; /* the former option: an alias */
  case F_FORMULATION: deap_formulation_parse(v->text, &fo->formulation); break;
  case F_NO_PREDICTION_ERROR: fo->prediction_error = 0; break;
  case F_COMPARE_FORMULATIONS: c->compare_formulations = 1; break;
  default: return -1;
  }
  return 0;
}

static int fit_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  fit_args *c = ctx;
  if (!o) return fit_positional(c, v->text);
  int r = fit_input_opt(c, o, v);
  if (r < 0) r = fit_model_opt(c, o, v);
  if (r >= 0) return r;
  switch (o->id) {
  case CLI_ID_OUTPUT: c->output = v->text; break;
  case CLI_ID_FORCE: c->force = 1; break;
  case CLI_ID_JSON: c->json = 1; break;
  case CLI_ID_PLOT: c->plot_dir = v->text; break;
  case CLI_ID_VERBOSE: c->verbose = 1; break;
  case F_NOISE_INTERVALS: c->noise_intervals = 1; break;
  case F_SCENE: c->scene = v->text; break;
  case F_AGAINST: c->against = v->text; break;
  case F_NO_SIMULATE: c->no_simulate = 1; break;
  default: /* --batch: `deapfit fit` routes a batch to cli_batch_main before parsing */
    return cli_opt_error(c->table, "%s cannot be used here (see deapfit help %s)", o->name,
                         c->table->help_cmd);
  }
  return 0;
}

/* The whole command line into c, and the checks of its combination: CLI_OK, CLI_OPT_HELP_SHOWN
 * or an exit code (printed). */
static int parse_args(fit_args *c, int argc, char **argv) {
  const int rc = cli_opt_parse(c->table, argc, argv, fit_opt, c);
  if (rc) return rc;
  if (c->n_files == 0)
    return cli_opt_error(c->table, c->main_job ? "no input file; usage: deapfit TENSILE.csv [RELAX.csv]"
                                               : "no input file; give --tensile FILE and/or --relax FILE");
  if (c->against && c->json)
    return cli_opt_error(c->table, "--against REF.json is carried in the text report only; drop "
                         "--json (or run deapfit check --against REF.json --json)");
  if (c->against && !cli_qa_is_reference(c->against))
    return cli_opt_error(c->table, "--against %s: not a reference of deapfit reference "
                         "(deapfit.reference/1)", c->against);
  if (!c->main_job && !c->output && !c->json)
    return cli_opt_error(c->table, "give -o OUT.json (or --json to print the parameters)");
  if (c->output && !strcmp(c->output, "-") && (c->json || c->main_job))
    return cli_opt_error(c->table, "-o - writes the parameter file to standard output; it cannot "
                         "be combined with %s (use --json alone, or -o FILE)",
                         c->json ? "--json" : "the main job's report");
  return CLI_OK;
}

/* The read options of file f. */
static deap_read_options read_options(const fit_args *c, size_t f) {
  deap_read_options o = c->ro;
  o.kind = c->files[f].kind;
  o.mode = c->files[f].mode;
  return o;
}

/* Read every input file into *out, one record per curve (a file of several curves keyed by
 * an id column gives several): c->files becomes the list of curves, each named by its record. */
static int read_inputs(fit_args *c, deap_record ***out, deap_error *err) {
  deap_record **recs = NULL;
  file_arg *files = NULL;
  size_t n = 0;
  for (size_t f = 0; f < c->n_files; f++) {
    const deap_read_options o = read_options(c, f);
    cli_progress("reading files", (double)f / (double)c->n_files, NULL);
    deap_record **set = NULL;
    size_t k = 0;
    if (cli_read_set(c->files[f].path, &o, c->stretch_rate, &set, &k, err)) {
      cli_print_error(err);
      deap_record_set_free(recs, n);
      free(files);
      return CLI_EINPUT;
    }
    deap_record **r2 = realloc(recs, (n + k) * sizeof *recs);
    if (r2) recs = r2;
    file_arg *f2 = r2 ? realloc(files, (n + k) * sizeof *files) : NULL;
    if (f2) files = f2;
    if (!r2 || !f2) {
      deap_record_set_free(set, k);
      deap_record_set_free(recs, n);
      free(files);
      return cli_out_of_memory();
    }
    for (size_t j = 0; j < k; j++, n++) {
      recs[n] = set[j];
      files[n] = c->files[f];
      if (k > 1) files[n].path = set[j]->path;
      if (c->verbose && recs[n]->notes[0]) {
        cli_progress_end();
        fprintf(stderr, "deapfit: %s: %s\n", files[n].path, recs[n]->notes);
      }
    }
    free(set);
  }
  cli_progress("reading files", 1.0, NULL);
  free(c->files);
  c->files = files;
  c->n_files = n;
  *out = recs;
  int relax = 0;
  for (size_t f = 0; f < c->n_files; f++) relax |= c->files[f].kind == DEAP_TEST_RELAXATION;
  for (size_t f = 0; f < c->n_files; f++)
    if (!recs[f]->time && recs[f]->stretch && (c->fo.prony_terms > 0 || (relax && c->fo.prony_terms)))
      fprintf(stderr, "deapfit: %s has no time column: if it is a constant-rate test, "
                      "--stretch-rate R (1/s) gives it its time\n", c->files[f].path);
  return CLI_OK;
}

/* The rule the parameter file's readers apply (simulate, predict), applied before anything is
 * written: a file they would refuse (C10 <= 0, say) is not written. */
static int readable_as_written(const deap_params *p, deap_error *err) {
  /* A fit of step-relaxation files alone has no Yeoh constants (C10 null in the file): a
   * Prony-only set that predict reads and simulate refuses by design. */
  if (isnan(p->material.C10)) return DEAP_OK;
  char *text = deap_params_to_json(p);
  deap_params *q = malloc(sizeof *q);
  int s = text && q ? deap_params_parse(text, "the fitted parameters", q, err) : DEAP_ENOMEM;
  free(text);
  free(q);
  return s;
}

/* The parameter file, then the report or the JSON, then (main job) the simulation. */
static int write_outputs(const fit_args *c, const deap_params *p, deap_record *const *recs,
                         deap_error *err, cli_plot_uq *keep) {
  if (readable_as_written(p, err)) {
    cli_print_error(err);
    fprintf(stderr, "deapfit: the fit is not a usable material; no parameter file written%s.\n",
            c->main_job && !c->no_simulate ? ", nothing simulated" : "");
    return CLI_EFIT;
  }
  /* the block bootstrap goes into the parameter file, so simulate reproduces the main job */
  deap_param_dist *boot = recs ? malloc(sizeof *boot) : NULL;
  if (!recs)
    fprintf(stderr, "deapfit: note: the rows were streamed, not kept (%s): the parameter file "
            "carries the noise-only covariance, no block bootstrap\n",
            "16 MiB of input or more, or a file that can be read once");
  if (boot && cli_uq_bootstrap(p, (const deap_record *const *)recs, c->n_files, boot)) {
    free(boot);
    boot = NULL;
  }
  if (c->output && cli_params_write_with_arguments(c->output, p, c->force, c->arguments, boot, err)) {
    cli_print_error(err);
    free(boot);
    return CLI_EOUTPUT;
  }
  const int simulate = c->main_job && !c->no_simulate;
  if (c->json && simulate) {
    /* one document: {"parameters": ..., "simulation": ...}, printed by the simulation step */
  } else if (c->json) {
    char *text = cli_params_json_with_arguments(p, c->arguments, boot);
    if (text) fputs(text, stdout);
    free(text);
  } else if (!(c->output && !strcmp(c->output, "-"))) {
    print_report(stdout, p, boot, c->noise_intervals);
    if (c->output) printf("\nParameter file written: %s\n", c->output);
    else
      printf("\nNo parameter file was written: give -o PARAMS.json to keep these parameters "
             "(deapfit simulate, predict and export read it).\n");
  }
  const int rc = simulate ? cli_main_simulate(p, boot, c->scene, c->json, keep) : CLI_OK;
  if (c->against && !c->json && !(c->output && !strcmp(c->output, "-"))) {
    /* the batch check in the report; its verdict (0/8/9) does not become the exit status */
    printf("\nBatch check of these files against the reference %s (exit status: the main job's):\n",
           c->against);
    fflush(stdout);
    if (!recs)
      printf("  not checked: the rows were streamed, not kept\n");
    else if (cli_qa_check(c->against, (const deap_record *const *)recs, c->n_files, 0) == CLI_EINPUT)
      printf("  not checked (see the message above)\n");
  }
  if (keep && !keep->dist) keep->dist = boot; /* the figures' bands: the same covariance */
  else free(boot);
  return rc;
}

/* --compare-formulations: the same fit with the other formulation, and one line per formulation
 * (term count, cost, RMS, worst leave-one-file-out error) after the report. */
static void compare_formulations(const fit_args *c, deap_record **recs, const deap_params *p) {
  deap_params *q = malloc(sizeof *q);
  deap_fit_options fo = c->fo;
  fo.formulation = p->material.formulation == DEAP_FORM_QLV_CAUCHY ? DEAP_FORM_QLV_NOMINAL
                                                                    : DEAP_FORM_QLV_CAUCHY;
  fo.log = NULL;
  fo.progress = NULL;
  deap_error err;
  deap_error_clear(&err);
  const int s = q ? deap_fit((const deap_record *const *)recs, c->n_files, &fo, q, &err) : DEAP_ENOMEM;
  printf("\nFormulations (same data and options):\n  %-8s %3s %14s %10s %14s\n", "QLV on", "K",
         "cost", "RMS kPa", "worst CV %");
  for (int i = 0; i < 2; i++) {
    const deap_params *r = i == 0 ? p : q;
    if (i == 1 && s && s != DEAP_ENOCONV) {
      printf("  %-8s the fit failed: %s\n", deap_formulation_name(fo.formulation), err.message);
      break;
    }
    printf("  %-8s %3d %14.6g %10.4g %14.3g%s\n", deap_formulation_name(r->material.formulation),
           r->material.n_prony, r->cost, r->rms_Pa / 1e3, r->prediction_error.worst_pct,
           i == 1 && s == DEAP_ENOCONV ? "  (not converged)" : "");
  }
  free(q);
}

/* Whether the fit can read its files in one streaming pass without keeping their rows
 * (deap_fit_stream): tensile files only, no Prony terms, every row, nothing after the fit that
 * needs the rows (figures, the other formulation, the main job's bootstrap of the simulation,
 * the leave-one-file-out error of several files), and only files large enough to matter (16 MiB
 * together) or that can be read only once (a FIFO): smaller ones keep their rows for the block
 * bootstrap of the parameter file. */
#define STREAM_BYTES (16.0 * 1024 * 1024)

static int streamable(const fit_args *c) {
  const deap_fit_options *fo = &c->fo;
  if (c->plot_dir || c->compare_formulations || (c->main_job && !c->no_simulate)) return 0;
  if (!(fo->prony_terms == 0 || fo->prony_terms == DEAP_PRONY_AUTO)) return 0;
  if (!(fo->max_rows_per_file == 0 || fo->max_rows_per_file == DEAP_MAX_ROWS_AUTO)) return 0;
  if (c->n_files > 1 && fo->prediction_error) return 0;
  double bytes = 0;
  for (size_t f = 0; f < c->n_files; f++) {
    struct stat st;
    if (c->files[f].kind != DEAP_TEST_TENSILE) return 0;
    if (stat(c->files[f].path, &st) || !S_ISREG(st.st_mode)) return 1; /* FIFO, stdin: once */
    bytes += (double)st.st_size;
  }
  /* Small regular files keep their rows: the block bootstrap of the parameter file needs them.
   * Above STREAM_BYTES the rows are streamed and the file carries the noise-only covariance. */
  return bytes >= STREAM_BYTES;
}

/* deap_fit_stream of the files: CLI_EINPUT (printed) when a file cannot be read, else -1 and
 * the fit's status in *s. */
static int fit_streamed(const fit_args *c, deap_params *p, int *s, deap_error *err) {
  const char **paths = calloc(c->n_files, sizeof *paths);
  deap_read_options *ro = calloc(c->n_files, sizeof *ro);
  deap_stream_summary *sum = calloc(c->n_files, sizeof *sum);
  if (!paths || !ro || !sum) {
    free(paths);
    free(ro);
    free(sum);
    return CLI_EFIT;
  }
  for (size_t f = 0; f < c->n_files; f++) paths[f] = c->files[f].path, ro[f] = read_options(c, f);
  size_t bad = c->n_files;
  *s = deap_fit_stream(paths, ro, c->n_files, &c->fo, p, sum, &bad, err);
  for (size_t f = 0; c->verbose && f < bad; f++)
    if (sum[f].notes[0]) fprintf(stderr, "deapfit: %s: %s\n", c->files[f].path, sum[f].notes);
  free(paths);
  free(ro);
  free(sum);
  if (*s && bad < c->n_files) {
    cli_print_error(err);
    return CLI_EINPUT;
  }
  return -1;
}

/* Fit the records (or, recs NULL, the files streamed) and write the results. */
static int fit_and_write(const fit_args *c, deap_record **recs, deap_error *err) {
  deap_params *p = malloc(sizeof *p);
  if (!p) return cli_out_of_memory();
  int s = 0;
  if (recs) {
    s = deap_fit((const deap_record *const *)recs, c->n_files, &c->fo, p, err);
    cli_progress_end();
  } else {
    const int read_rc = fit_streamed(c, p, &s, err);
    if (read_rc >= 0) {
      free(p);
      return read_rc;
    }
  }
  int rc;
  if (s == DEAP_ENOFIT && c->accept_poor) {
    char buf[2048];
    fprintf(stderr, "deapfit: warning: %s (written anyway: --accept-poor-fit)\n",
            deap_error_format(err, buf, sizeof buf));
    s = DEAP_OK;
  }
  if (s == DEAP_ENOFIT) {
    cli_print_error(err);
    fprintf(stderr, "deapfit: no parameter file written%s; --accept-poor-fit writes it with every "
                    "constant flagged.\n", c->main_job && !c->no_simulate ? ", nothing simulated" : "");
    rc = CLI_EFIT;
  } else if (s) {
    cli_print_error(err);
    if (s == DEAP_ENOCONV) {
      fprintf(stderr, "deapfit: no parameter file written. Try --max-iterations, fewer Prony "
                      "terms, or --backend ceres.\n");
    }
    rc = cli_exit_for(s, s == DEAP_EDATA || s == DEAP_EINVAL ? CLI_EINPUT : CLI_EFIT);
  } else {
    cli_plot_uq keep = {0};
    rc = write_outputs(c, p, recs, err, c->plot_dir ? &keep : NULL);
    if (c->compare_formulations && !c->json && rc == CLI_OK) compare_formulations(c, recs, p);
    if (c->plot_dir && (rc == CLI_OK || rc == CLI_ESIM)) {
      deap_scene scene;
      deap_scene_default(&scene);
      const int cycle = c->main_job && !c->no_simulate &&
                        (!c->scene || !deap_scene_read(c->scene, NULL, &scene, err));
      const int prc = cli_plot_fit(c->plot_dir, c->force, p, recs, c->n_files,
                                   cycle ? &scene : NULL, &keep);
      if (rc == CLI_OK) rc = prc;
    }
    cli_plot_uq_free(&keep);
  }
  free(p);
  return rc;
}

int cli_fit_main(int argc, char **argv, int main_job) {
  fit_args c = {.fo = deap_fit_default_options(), .ro = deap_read_default_options(),
                .table = main_job ? &cli_main_table : &cli_fit_table, .main_job = main_job,
                .cur_mode = DEAP_MODE_UNIAXIAL};
  c.files = calloc((size_t)argc + 1, sizeof *c.files);
  if (!c.files) return cli_out_of_memory();
  int rc = parse_args(&c, argc, argv);
  if (rc) {
    free(c.files);
    return rc == CLI_OPT_HELP_SHOWN ? CLI_OK : rc;
  }
  if (c.scene && (rc = cli_main_scene_checked(c.scene))) return free(c.files), rc;
  if (c.verbose) c.fo.log = stderr;
  if (cli_progress_on()) c.fo.progress = cli_progress;
  else if (c.verbose) c.fo.progress = progress_stderr;
  c.arguments = cli_fit_arguments_json(argc, argv, main_job);
  if (!c.arguments) {
    free(c.files);
    return cli_out_of_memory();
  }
  deap_error err;
  deap_error_clear(&err);
  const int stream = streamable(&c);
  deap_record **recs = NULL;
  if (stream) rc = fit_and_write(&c, NULL, &err);
  else rc = read_inputs(&c, &recs, &err);
  if (recs && rc == CLI_OK) rc = fit_and_write(&c, recs, &err);
  for (size_t f = 0; recs && f < c.n_files; f++) deap_record_free(recs[f]);
  free(recs);
  free(c.files);
  free(c.arguments);
  return rc;
}
