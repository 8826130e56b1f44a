/* `deapfit fit` and the main job `deapfit TENSILE.csv [RELAX.csv]`. */
#include "cli.h"
#include "cli_plot.h"
#include "cli_uq.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <strings.h>

static void fit_usage(FILE *out) {
  fprintf(out,
          "Usage: deapfit fit --tensile FILE... [--relax FILE...] -o OUT.json [options]\n"
          "       deapfit TENSILE.csv [RELAX.csv] [more files with --tensile/--relax] [options]\n"
          "\n"
          "Input files (CSV; column roles and units from the header, e.g. 'stretch', 'strain [%%]',\n"
          "'displacement (mm)', 'stress [kPa]', 'force (N)', 'time [s]', or a units row):\n"
          "  --tensile FILE       a tensile test (repeatable)\n"
          "  --relax FILE         a stress-relaxation test (repeatable)\n"
          "  --mode M             uniaxial | equibiaxial | pure-shear for the files given after it\n"
          "                       (files before the first --mode take it too); default uniaxial\n"
          "  --gauge-length MM    gauge length in mm: displacement -> stretch = 1 + d/L0\n"
          "  --area MM2           cross-section in mm^2: force -> nominal stress = F/A0\n"
          "  --columns SPEC       override column roles, e.g. 'time[s],displacement[mm],force[N]'\n"
          "  --stretch-rate R     1/s: a file without a time column is a constant-rate test at R\n"
          "                       (loading and unloading; e.g. a curve digitised from a paper);\n"
          "                       files with a time column keep their own\n"
          "  --allow-compression  accept stretch < 1 in tensile files\n"
          "  --allow-nonrelaxing  fit relaxation files whose stress does not decrease\n"
          "Model and fit:\n"
          "  --prony-terms N|auto Prony terms (default auto: 1-6 by AICc when relaxation files are\n"
          "                       given, none otherwise)\n"
          "  --criterion aicc|bic|cv  term-count criterion for auto (default aicc; cv: the worst\n"
          "                       leave-one-file-out prediction error, two files or more)\n"
          "  --branch loading|all tensile rows used: loading branch (default without Prony terms) or\n"
          "                       the whole history (default with Prony terms)\n"
          "  --weight auto|none|range  auto: ordinary least squares for one file, 1/(stress range)\n"
          "                       per file for several\n"
          "  --backend gsl|ceres|lm  least-squares backend (default: lm, deapfit's normal-equations LM,\n"
          "                       for a purely hyperelastic fit; gsl with Prony terms)\n"
          "  --linear-solver cholesky|qr  how the gsl backend solves each step: normal equations\n"
          "                       (default, faster) or QR of the Jacobian (for ill-conditioned data)\n"
          "  --max-iterations N   (default 200)\n"
          "  --threads N          auto term search: term counts fitted at once (default: one per\n"
          "                       CPU; the result does not depend on it)\n"
          "  --max-rows N         downsample each file to about N rows, N = 0 (all rows) or >= 4\n"
          "                       (default: every row; a term-count search compares its counts\n"
          "                       on at most 4000 rows per file, then refits the chosen one on\n"
          "                       every row; N caps the search and the answer alike)\n"
          "  --starts N           starting points per Prony term count, 1 to 64 (default 1: the\n"
          "                       variable-projection start; more add spread log-tau grids)\n"
          "  --accept-poor-fit    write (and simulate) a fit that explains nothing (R^2 <= 0,\n"
          "                       constant stress, no stretch range), every constant flagged\n"
          "  --check-range L      also check Drucker stability up to stretch L\n"
          "  --slack film|cut|none  a film carries no compression (default film: while slack it\n"
          "                       has its own, zero-stress stretch and relaxes at it until the grip\n"
          "                       takes it up again; cut: the stress cut at 0; none: compression\n"
          "                       allowed). --tension-only is an alias of --slack cut\n"
          "  --formulation nominal|cauchy  what the Prony series relaxes: the nominal stress\n"
          "                       (default) or the Cauchy stress (the FE codes' model, for export)\n"
          "  --no-prediction-error  skip the leave-one-file-out prediction error (on by default\n"
          "                       with two files or more: each file refitted without it)\n"
          "  --compare-formulations  also fit with the other formulation and print both fits'\n"
          "                       cost and prediction error (what the FE formulation costs)\n");
  fprintf(out,
          "Output:\n"
          "  -o, --output FILE    parameter file (JSON, deapfit.params/1); '-' = stdout\n"
          "  --force              replace an existing output file\n"
          "  --json               print the parameter JSON on stdout instead of the report\n"
          "  -v, --verbose        print solver progress (candidate term counts, starts) to stderr\n"
          "  --plot DIR           figures (PNG, SVG) and DIR/index.html: every file against the\n"
          "                       model with residuals, G(t), the correlation matrix and (main\n"
          "                       job) the cycle; existing files replaced only with --force\n"
          "Main job only:\n"
          "  --scene FILE         generator scene to simulate (default: the paper's design scene)\n"
          "  --no-simulate        stop after the fit\n"
          "The same file given twice is refused. A fit whose C10 <= 0 is not a material: nothing\n"
          "is written. A tensile file shaped like a relaxation test (ramp, then hold) is fitted\n"
          "as given, with a warning.\n"
          "Exit codes: 0 ok, 2 usage, 3 bad input, 4 fit failed, did not converge, explains\n"
          "nothing or is not a material, 5 output, 6 simulation failed.\n");
}

typedef struct file_arg {
  const char *path;
  deap_test_kind kind;
  int mode_set;
  deap_mode mode;
} file_arg;

static void print_value(FILE *o, const deap_params *p, int i, const char *unit, double scale) {
  const char *flag = "";
  if (!p->identifiable[i]) flag = p->at_bound[i] ? "  AT BOUND - not identified" : "  NOT IDENTIFIABLE";
  if (!p->identifiable[i]) {
    fprintf(o, "  %-8s = %13.6g %-3s  (not a confident value)%s\n", p->names[i], p->value[i] / scale,
            unit, flag);
    return;
  }
  fprintf(o, "  %-8s = %13.6g %-3s  +- %-11.4g 95%% CI [%.6g, %.6g]\n", p->names[i],
          p->value[i] / scale, unit, p->std_error[i] / scale, p->ci95_low[i] / scale,
          p->ci95_high[i] / scale);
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

static void print_report(FILE *o, const deap_params *p) {
  fprintf(o, "deapfit %s: fit of %zu file%s\n", deap_version(), p->n_inputs, p->n_inputs == 1 ? "" : "s");
  for (size_t i = 0; i < p->n_inputs; i++) {
    const deap_input_stat *s = &p->inputs[i];
    fprintf(o, "  [%zu] %s (%s, %s): %zu rows, %zu used", i + 1, s->path,
            s->kind == DEAP_TEST_RELAXATION ? "relaxation" : "tensile", deap_mode_get(s->mode)->name,
            s->rows, s->rows_used);
    if (isfinite(s->peak_stretch)) fprintf(o, ", peak stretch %.4g", s->peak_stretch);
    fprintf(o, ", peak stress %.4g kPa\n", s->peak_stress_Pa / 1e3);
  }
  fprintf(o, "\nParameters (instantaneous Yeoh constants; stress in kPa, tau in s):\n");
  for (size_t i = 0; i < p->n_fit_params; i++) {
    const char *n = p->names[i];
    if (n[0] == 'C' || !strncmp(n, "sigma0", 6)) print_value(o, p, (int)i, "kPa", 1e3);
    else if (!strncmp(n, "tau", 3)) print_value(o, p, (int)i, "s", 1);
    else print_value(o, p, (int)i, "-", 1);
  }
  if (p->material.n_prony > 0)
    fprintf(o, "  %-8s = %13.6g -    +- %.4g\n", "g_inf", deap_material_g_inf(&p->material), p->stderr_g_inf);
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
  const char *output, *scene, *plot_dir;
  double stretch_rate; /* 1/s: time of a file without a time column (0 = none given) */
  char *arguments; /* JSON array of the arguments that shaped the fit (cli_refit.c) */
  int force, json, verbose, no_simulate, main_job, accept_poor, compare_formulations;
  file_arg *files;
  size_t n_files;
  int have_mode, positional;
  deap_mode cur_mode, first_mode;
} fit_args;

/* What an option parser made of argv[*i]. */
typedef enum arg_result {
  ARG_NOT_MINE = 0, /* not an option of this group */
  ARG_TAKEN,        /* parsed (with its value, *i advanced past it) */
  ARG_HELP,         /* --help printed: stop, exit 0 */
  ARG_BAD           /* a message was printed: exit 2 */
} arg_result;

#define NEED_ARG()                                                                      \
  do {                                                                                  \
    if (*i + 1 >= argc) {                                                               \
      fprintf(stderr, "deapfit: %s needs a value (see deapfit help fit)\n", a);         \
      return ARG_BAD;                                                                   \
    }                                                                                   \
  } while (0)

/* Input files and how they are read. */
static arg_result parse_input_arg(fit_args *c, int argc, char **argv, int *i) {
  const char *a = argv[*i];
  double d;
  if (!strcmp(a, "--tensile") || !strcmp(a, "--relax")) {
    NEED_ARG();
    c->files[c->n_files++] = (file_arg){.path = argv[++*i],
                                        .kind = a[2] == 't' ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION,
                                        .mode_set = c->have_mode, .mode = c->cur_mode};
  } else if (!strcmp(a, "--mode")) {
    NEED_ARG();
    if (deap_mode_parse(argv[++*i], &c->cur_mode)) {
      fprintf(stderr, "deapfit: --mode expects uniaxial, equibiaxial or pure-shear, got '%s'\n", argv[*i]);
      return ARG_BAD;
    }
    if (!c->have_mode) c->first_mode = c->cur_mode;
    c->have_mode = 1;
  } else if (!strcmp(a, "--gauge-length")) {
    NEED_ARG();
    if (cli_parse_positive(a, argv[++*i], "mm", &d)) return ARG_BAD;
    c->ro.gauge_length_m = d * 1e-3;
  } else if (!strcmp(a, "--area")) {
    NEED_ARG();
    if (cli_parse_positive(a, argv[++*i], "mm^2", &d)) return ARG_BAD;
    c->ro.area_m2 = d * 1e-6;
  } else if (!strcmp(a, "--columns")) {
    NEED_ARG();
    c->ro.columns = argv[++*i];
  } else if (!strcmp(a, "--stretch-rate")) {
    NEED_ARG();
    if (cli_parse_positive(a, argv[++*i], "1/s", &c->stretch_rate)) return ARG_BAD;
  } else if (!strcmp(a, "--allow-compression")) {
    c->ro.allow_compression = 1;
  } else if (!strcmp(a, "--allow-nonrelaxing")) {
    c->ro.allow_nonrelaxing = 1;
  } else {
    return ARG_NOT_MINE;
  }
  return ARG_TAKEN;
}

/* The options naming one of a few words. */
static arg_result parse_choice_arg(fit_args *c, int argc, char **argv, int *i) {
  const char *a = argv[*i];
  deap_fit_options *fo = &c->fo;
  if (!strcmp(a, "--criterion")) {
    NEED_ARG();
    const char *v = argv[++*i];
    if (!strcasecmp(v, "aicc")) fo->criterion = DEAP_CRIT_AICC;
    else if (!strcasecmp(v, "bic")) fo->criterion = DEAP_CRIT_BIC;
    else if (!strcasecmp(v, "cv")) fo->criterion = DEAP_CRIT_CV;
    else { fprintf(stderr, "deapfit: --criterion expects aicc, bic or cv\n"); return ARG_BAD; }
  } else if (!strcmp(a, "--slack")) {
    NEED_ARG();
    if (deap_slack_parse(argv[++*i], &fo->slack)) {
      fprintf(stderr, "deapfit: --slack expects film, cut or none, got '%s'\n", argv[*i]);
      return ARG_BAD;
    }
  } else if (!strcmp(a, "--formulation")) {
    NEED_ARG();
    if (deap_formulation_parse(argv[++*i], &fo->formulation)) {
      fprintf(stderr, "deapfit: --formulation expects nominal or cauchy, got '%s'\n", argv[*i]);
      return ARG_BAD;
    }
  } else if (!strcmp(a, "--branch")) {
    NEED_ARG();
    const char *v = argv[++*i];
    if (!strcmp(v, "loading")) fo->branch = DEAP_BRANCH_LOADING;
    else if (!strcmp(v, "all")) fo->branch = DEAP_BRANCH_ALL;
    else { fprintf(stderr, "deapfit: --branch expects loading or all\n"); return ARG_BAD; }
  } else if (!strcmp(a, "--weight")) {
    NEED_ARG();
    const char *v = argv[++*i];
    if (!strcmp(v, "auto")) fo->weighting = DEAP_WEIGHT_AUTO;
    else if (!strcmp(v, "none")) fo->weighting = DEAP_WEIGHT_NONE;
    else if (!strcmp(v, "range")) fo->weighting = DEAP_WEIGHT_RANGE;
    else { fprintf(stderr, "deapfit: --weight expects auto, none or range\n"); return ARG_BAD; }
  } else if (!strcmp(a, "--backend")) {
    NEED_ARG();
    fo->backend = argv[++*i];
    if (!deap_lsq_backend_find(fo->backend)) {
      fprintf(stderr, "deapfit: --backend expects gsl, ceres or lm, got '%s'\n", fo->backend);
      return ARG_BAD;
    }
  } else if (!strcmp(a, "--linear-solver")) {
    NEED_ARG();
    const char *v = argv[++*i];
    if (!strcmp(v, "cholesky")) fo->lsq.linear_solver = DEAP_LSQ_CHOLESKY;
    else if (!strcmp(v, "qr")) fo->lsq.linear_solver = DEAP_LSQ_QR;
    else {
      fprintf(stderr, "deapfit: --linear-solver expects cholesky or qr, got '%s'\n", v);
      return ARG_BAD;
    }
  } else {
    return ARG_NOT_MINE;
  }
  return ARG_TAKEN;
}

/* The model's and the fit's numbers. */
static arg_result parse_number_arg(fit_args *c, int argc, char **argv, int *i) {
  const char *a = argv[*i];
  deap_fit_options *fo = &c->fo;
  double d;
  size_t z;
  if (!strcmp(a, "--prony-terms")) {
    NEED_ARG();
    if (!strcmp(argv[++*i], "auto")) fo->prony_terms = DEAP_PRONY_AUTO;
    else if (cli_parse_size(a, argv[*i], &z) || z > DEAP_MAX_PRONY) {
      fprintf(stderr, "deapfit: --prony-terms expects auto or 0 to %d\n", DEAP_MAX_PRONY);
      return ARG_BAD;
    } else fo->prony_terms = (int)z;
  } else if (!strcmp(a, "--threads")) {
    NEED_ARG();
    if (cli_parse_count(a, argv[++*i], 1, &z)) return ARG_BAD;
    fo->threads = z > 64 ? 64 : (int)z;
  } else if (!strcmp(a, "--max-iterations")) {
    NEED_ARG();
    if (cli_parse_count(a, argv[++*i], 1, &z)) return ARG_BAD;
    fo->lsq.max_iterations = (int)z;
  } else if (!strcmp(a, "--max-rows")) {
    NEED_ARG();
    if (cli_parse_size(a, argv[++*i], &z)) return ARG_BAD;
    if (z > 0 && z < DEAP_MIN_ROWS_PER_FILE) {
      fprintf(stderr, "deapfit: --max-rows %zu cannot be honoured: the row selection keeps the first "
                      "row, the peak and rows after it; the smallest value that works is %d (0 = all "
                      "rows)\n", z, DEAP_MIN_ROWS_PER_FILE);
      return ARG_BAD;
    }
    fo->max_rows_per_file = z;
  } else if (!strcmp(a, "--starts")) {
    NEED_ARG();
    if (cli_parse_count(a, argv[++*i], 1, &z)) return ARG_BAD;
    if (z > DEAP_MAX_STARTS) {
      fprintf(stderr, "deapfit: --starts takes 1 to %d (each start is a full solve at every term "
                      "count), got %zu\n", DEAP_MAX_STARTS, z);
      return ARG_BAD;
    }
    fo->n_starts = (int)z;
  } else if (!strcmp(a, "--check-range")) {
    NEED_ARG();
    if (cli_parse_double(a, argv[++*i], &d) || !(d > 1)) {
      fprintf(stderr, "deapfit: --check-range expects a stretch > 1\n");
      return ARG_BAD;
    }
    fo->check_range_max = d;
  } else if (!strcmp(a, "--tension-only")) { /* the former option: an alias */
    fo->slack = DEAP_SLACK_CUT;
  } else if (!strcmp(a, "--no-prediction-error")) {
    fo->prediction_error = 0;
  } else if (!strcmp(a, "--compare-formulations")) {
    c->compare_formulations = 1;
  } else {
    return ARG_NOT_MINE;
  }
  return ARG_TAKEN;
}

/* Output, report and the main job's simulation. */
static arg_result parse_output_arg(fit_args *c, int argc, char **argv, int *i) {
  const char *a = argv[*i];
  if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
    NEED_ARG();
    c->output = argv[++*i];
  } else if (!strcmp(a, "--force")) {
    c->force = 1;
  } else if (!strcmp(a, "--accept-poor-fit")) {
    c->accept_poor = 1;
  } else if (!strcmp(a, "--json")) {
    c->json = 1;
  } else if (!strcmp(a, "--plot")) {
    NEED_ARG();
    c->plot_dir = argv[++*i];
  } else if (!strcmp(a, "-v") || !strcmp(a, "--verbose")) {
    c->verbose = 1;
  } else if (c->main_job && !strcmp(a, "--scene")) {
    NEED_ARG();
    c->scene = argv[++*i];
  } else if (c->main_job && !strcmp(a, "--no-simulate")) {
    c->no_simulate = 1;
  } else {
    return ARG_NOT_MINE;
  }
  return ARG_TAKEN;
}
#undef NEED_ARG

/* Anything no option group took: an unknown option, or (main job) a positional file. */
static arg_result parse_other_arg(fit_args *c, const char *a) {
  if (a[0] == '-' && a[1]) {
    fprintf(stderr, "deapfit: unknown option '%s' (see deapfit help fit)\n", a);
    return ARG_BAD;
  }
  if (!c->main_job) {
    fprintf(stderr, "deapfit fit: unexpected argument '%s' (input files go after --tensile or "
                    "--relax)\n", a);
    return ARG_BAD;
  }
  /* positional: first tensile, second relaxation */
  if (c->positional >= 2) {
    fprintf(stderr, "deapfit: more than two positional files; give further files with "
                    "--tensile or --relax\n");
    return ARG_BAD;
  }
  c->files[c->n_files++] = (file_arg){.path = a,
                                      .kind = c->positional == 0 ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION,
                                      .mode_set = c->have_mode, .mode = c->cur_mode};
  c->positional++;
  return ARG_TAKEN;
}

/* The whole command line into c, and the checks of its combination. */
static arg_result parse_args(fit_args *c, int argc, char **argv) {
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      fit_usage(stdout);
      return ARG_HELP;
    }
    arg_result r = parse_input_arg(c, argc, argv, &i);
    if (r == ARG_NOT_MINE) r = parse_choice_arg(c, argc, argv, &i);
    if (r == ARG_NOT_MINE) r = parse_number_arg(c, argc, argv, &i);
    if (r == ARG_NOT_MINE) r = parse_output_arg(c, argc, argv, &i);
    if (r == ARG_NOT_MINE) r = parse_other_arg(c, a);
    if (r != ARG_TAKEN) return r;
  }
  if (c->n_files == 0) {
    fprintf(stderr, c->main_job ? "deapfit: no input file; usage: deapfit TENSILE.csv [RELAX.csv]\n"
                                : "deapfit fit: no input file; give --tensile FILE and/or --relax FILE\n");
    return ARG_BAD;
  }
  if (!c->main_job && !c->output && !c->json) {
    fprintf(stderr, "deapfit fit: give -o OUT.json (or --json to print the parameters)\n");
    return ARG_BAD;
  }
  if (c->output && !strcmp(c->output, "-") && (c->json || c->main_job)) {
    fprintf(stderr, "deapfit: -o - writes the parameter file to standard output; it cannot be combined "
                    "with %s (use --json alone, or -o FILE)\n", c->json ? "--json" : "the main job's report");
    return ARG_BAD;
  }
  return ARG_TAKEN;
}

/* The read options of file f. */
static deap_read_options read_options(const fit_args *c, size_t f) {
  deap_read_options o = c->ro;
  o.kind = c->files[f].kind;
  o.mode = c->files[f].mode_set ? c->files[f].mode : c->first_mode;
  return o;
}

/* Read every input file into recs (n_files entries, zeroed by the caller). */
static int read_inputs(const fit_args *c, deap_record **recs, deap_error *err) {
  for (size_t f = 0; f < c->n_files; f++) {
    const deap_read_options o = read_options(c, f);
    if (deap_record_read(c->files[f].path, &o, &recs[f], err) ||
        cli_record_at_rate(&recs[f], c->stretch_rate, err)) {
      cli_print_error(err);
      return CLI_EINPUT;
    }
    if (c->verbose && recs[f]->notes[0])
      fprintf(stderr, "deapfit: %s: %s\n", c->files[f].path, recs[f]->notes);
  }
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
    print_report(stdout, p);
    if (c->output) printf("\nParameter file written: %s\n", c->output);
    else
      printf("\nNo parameter file was written: give -o PARAMS.json to keep these parameters "
             "(deapfit simulate, predict and export read it).\n");
  }
  const int rc = simulate ? cli_main_simulate(p, boot, c->scene, c->json, keep) : CLI_OK;
  free(boot);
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
  if (!p) return CLI_EFIT;
  int s = 0;
  if (recs) {
    s = deap_fit((const deap_record *const *)recs, c->n_files, &c->fo, p, err);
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
                .main_job = main_job, .cur_mode = DEAP_MODE_UNIAXIAL,
                .first_mode = DEAP_MODE_UNIAXIAL};
  c.files = calloc((size_t)argc + 1, sizeof *c.files);
  if (!c.files) return CLI_EUSAGE;
  int rc = CLI_OK;
  const arg_result parsed = parse_args(&c, argc, argv);
  if (parsed != ARG_TAKEN) {
    free(c.files);
    return parsed == ARG_HELP ? CLI_OK : CLI_EUSAGE;
  }
  if (c.verbose) {
    c.fo.log = stderr;
    c.fo.progress = progress_stderr;
  }
  c.arguments = cli_fit_arguments_json(argc, argv, main_job);
  deap_error err;
  deap_error_clear(&err);
  const int stream = streamable(&c);
  deap_record **recs = stream ? NULL : calloc(c.n_files, sizeof *recs);
  if (stream) rc = fit_and_write(&c, NULL, &err);
  else if (!recs) rc = CLI_EUSAGE;
  else rc = read_inputs(&c, recs, &err);
  if (recs && rc == CLI_OK) rc = fit_and_write(&c, recs, &err);
  for (size_t f = 0; recs && f < c.n_files; f++) deap_record_free(recs[f]);
  free(recs);
  free(c.files);
  free(c.arguments);
  return rc;
}
