/* `deapfit predict`: a parameter file's model against measured tests (prediction errors). */
#define _POSIX_C_SOURCE 200809L /* open_memstream */
#include "cli.h"
#include "cli_plot.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const cli_opt predict_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_CHOICE, .id = CLI_ID_SLACK, .name = "--slack", .arg = "film|cut|none",
     .choices = "film|cut|none", .accept = cli_accept_slack,
     .help = "override the parameter file's slack model (a file without\n"
             "\"model\" is read as film, the default)"},
    {.type = CLI_OPT_GROUP, .group = cli_opts_input_files},
    {.type = CLI_OPT_GROUP, .group = cli_opts_reading},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_JSON, .name = "--json",
     .help = "print the table as JSON instead of text"},
    {.type = CLI_OPT_OUTPUT, .id = CLI_ID_OUTPUT, .name = "--output", .alias = "-o", .arg = "FILE",
     .left = "-o FILE [--force]",
     .help = "also write time [s], stretch [-], measured and predicted stress [Pa]\n"
             "(the model as above) of every file to one CSV ('file' = its number)"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force", .flags = CLI_OPT_FORCE | CLI_OPT_SHOWN_ABOVE,
     .help = "(above)"},
    {.type = CLI_OPT_DIR, .id = CLI_ID_PLOT, .name = "--plot", .arg = "DIR",
     .help = "figures (PNG, SVG) of every file against the model with\n"
             "residuals, and DIR/index.html (replaced only with --force)"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_predict_table = {
    .command = "predict", .help_cmd = "predict", .width = 19, .opts = predict_opts,
    .usage =
        "Usage: deapfit predict PARAMS.json --tensile FILE... [--relax FILE...] [options]\n"
        "Evaluates the parameter file's model (QLV over each file's measured stretch history, or\n"
        "Yeoh when it has no Prony terms, with the file's formulation and slack model: a thin\n"
        "film carries no compression) on every file and prints the RMS and largest error in kPa\n"
        "and in % of the file's peak stress, and the RMS under each slack model for comparison.\n"};

/* One file's errors: the model as given, and the RMS % under each slack model. */
typedef struct file_errors {
  size_t rows;
  double peak_Pa, rms_Pa, rms_pct, max_pct;
  double rms_pct_slack[3]; /* none, cut, film */
} file_errors;

static int predict_file(const deap_material *mat, const deap_record *rec, double *pred,
                        file_errors *fe) {
  double peak = 0, emax = 0;
  int s = deap_predict_record(mat, rec, pred, &fe->rms_Pa, &fe->rms_pct);
  for (size_t i = 0; !s && i < rec->n; i++) {
    emax = fmax(emax, fabs(pred[i] - rec->stress[i]));
    peak = fmax(peak, fabs(rec->stress[i]));
  }
  for (int k = 0; k < 3 && !s; k++) {
    deap_material m = *mat;
    m.slack = (deap_slack)k;
    s = deap_predict_record(&m, rec, NULL, NULL, &fe->rms_pct_slack[k]);
  }
  fe->rows = rec->n;
  fe->peak_Pa = peak;
  fe->max_pct = peak > 0 ? 100 * emax / peak : NAN;
  return s;
}

/* A JSON string: quotes and backslashes escaped, control characters as \u00XX. */
static void print_json_string(FILE *out, const char *s) {
  fputc('"', out);
  for (const unsigned char *c = (const unsigned char *)s; *c; c++) {
    if (*c == '"' || *c == '\\') fprintf(out, "\\%c", *c);
    else if (*c < 0x20) fprintf(out, "\\u%04x", *c);
    else fputc(*c, out);
  }
  fputc('"', out);
}

static void print_json_file(FILE *out, const char *path, const file_errors *fe, int first) {
  fprintf(out, "%s    {\"path\": ", first ? "" : ",\n");
  print_json_string(out, path);
  fprintf(out, ", \"rows\": %zu", fe->rows);
  const char *key[7] = {"peak_stress_Pa", "rms_Pa", "rms_pct", "max_pct", "none", "cut", "film"};
  const double val[7] = {fe->peak_Pa, fe->rms_Pa, fe->rms_pct, fe->max_pct, fe->rms_pct_slack[0],
                         fe->rms_pct_slack[1], fe->rms_pct_slack[2]};
  for (int k = 0; k < 7; k++) {
    fprintf(out, k == 4 ? ", \"rms_pct_by_slack\": {\"%s\": " : k > 4 ? ", \"%s\": " : ", \"%s\": ", key[k]);
    if (isfinite(val[k])) fprintf(out, "%.10g", val[k]); /* JSON has no NaN */
    else fprintf(out, "null");
  }
  fprintf(out, "}}");
}

typedef struct predict_args {
  deap_read_options ro;
  const char *params, *output, *plot_dir;
  int force, json, slack_set;
  double stretch_rate; /* 1/s: time of a file without a time column (0 = none given) */
  deap_slack slack;
  const char **paths;
  deap_test_kind *kinds;
  deap_mode *modes; /* each file's: the --mode before it (uniaxial when none) */
  deap_mode mode;
  size_t n;
} predict_args;

static int predict_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  predict_args *a = ctx;
  if (!o) {
    if (a->params)
      return cli_opt_error(&cli_predict_table, "unexpected argument '%s' (see deapfit help predict)",
                           v->text);
    a->params = v->text;
    return 0;
  }
  switch (o->id) {
  case CLI_ID_TENSILE:
  case CLI_ID_RELAX:
    a->kinds[a->n] = o->id == CLI_ID_TENSILE ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION;
    a->modes[a->n] = a->mode;
    a->paths[a->n++] = v->text;
    break;
  case CLI_ID_MODE: deap_mode_parse(v->text, &a->mode); break;
  case CLI_ID_SLACK:
    deap_slack_parse(v->text, &a->slack);
    a->slack_set = 1;
    break;
  case CLI_ID_GAUGE_LENGTH: a->ro.gauge_length_m = v->number * 1e-3; break;
  case CLI_ID_AREA: a->ro.area_m2 = v->number * 1e-6; break;
  case CLI_ID_COLUMNS: a->ro.columns = v->text; break;
  case CLI_ID_STRETCH_RATE: a->stretch_rate = v->number; break;
  case CLI_ID_JSON: a->json = 1; break;
  case CLI_ID_FORCE: a->force = 1; break;
  case CLI_ID_OUTPUT: a->output = v->text; break;
  case CLI_ID_PLOT: a->plot_dir = v->text; break;
  default: break;
  }
  return 0;
}

/* argv into a; returns CLI_OK, CLI_OPT_HELP_SHOWN, or an exit code (printed). */
static int parse_predict_args(predict_args *a, int argc, char **argv) {
  const int rc = cli_opt_parse(&cli_predict_table, argc, argv, predict_opt, a);
  if (rc) return rc;
  if (!a->params || a->n == 0)
    return cli_opt_error(&cli_predict_table, "usage: deapfit predict PARAMS.json --tensile FILE...");
  return CLI_OK;
}

/* Every file predicted, the table (text or JSON) printed on out, the CSV rows written to af. */
static int predict_table(const predict_args *a, const deap_material *mat, deap_atomic_file *af,
                         cli_plot *pl, FILE *out, deap_error *err) {
  int rc = CLI_OK;
  double worst = NAN;
  if (a->json) {
    fprintf(out, "{\n  \"parameters\": ");
    print_json_string(out, a->params);
    fprintf(out, ",\n  \"model\": {\"formulation\": \"%s\", \"slack\": \"%s\"},\n  \"files\": [\n",
           deap_formulation_name(mat->formulation), deap_slack_name(mat->slack));
  } else {
    fprintf(out, "model: QLV on the %s stress, slack %s\n%-60s %8s %10s %10s %8s %8s %8s %8s %8s\n",
           deap_formulation_name(mat->formulation), deap_slack_name(mat->slack), "file", "rows",
           "peak kPa", "RMS kPa", "RMS %", "max %", "none %", "cut %", "film %");
  }
  size_t f = 0; /* curves predicted so far (a file keyed by an id column holds several) */
  for (size_t file = 0; file < a->n && rc == CLI_OK; file++) {
    deap_read_options o = a->ro;
    o.kind = a->kinds[file];
    o.mode = a->modes[file];
    deap_record **set = NULL;
    size_t n_set = 0;
    if (cli_read_set(a->paths[file], &o, a->stretch_rate, &set, &n_set, err)) {
      cli_print_error(err);
      rc = CLI_EINPUT;
      break;
    }
    for (size_t j = 0; j < n_set && rc == CLI_OK; j++, f++) {
      deap_record *rec = set[j];
      const char *label = n_set > 1 ? rec->path : a->paths[file];
      double *pred = malloc(rec->n * sizeof *pred);
      file_errors fe;
      int s = pred ? predict_file(mat, rec, pred, &fe) : DEAP_ENOMEM;
      if (s == DEAP_EDATA)
        fprintf(stderr, "deapfit predict: %s: %s\n", label,
                rec->stretch ? "no time column, and the parameters have Prony terms: the viscoelastic "
                               "model needs the time history" : "no stretch column: nothing to predict from");
      else if (s)
        fprintf(stderr, "deapfit predict: %s: the model could not be evaluated (%s)\n", label,
                deap_strerror(s));
      if (s) {
        rc = CLI_EINPUT;
      } else {
        if (!(fe.rms_pct <= worst)) worst = fe.rms_pct;
        if (a->json) print_json_file(out, label, &fe, f == 0);
        else
          fprintf(out, "%-60s %8zu %10.4g %10.4g %8.2f %8.2f %8.2f %8.2f %8.2f\n", label, fe.rows,
                 fe.peak_Pa / 1e3, fe.rms_Pa / 1e3, fe.rms_pct, fe.max_pct, fe.rms_pct_slack[0],
                 fe.rms_pct_slack[1], fe.rms_pct_slack[2]);
        if (pl) cli_plot_file(pl, f + 1, rec, pred, NULL, NULL);
        if (af)
          for (size_t i = 0; i < rec->n; i++)
            fprintf(deap_atomic_stream(af), "%zu,%.10g,%.10g,%.10g,%.10g\n", f + 1,
                    rec->time ? rec->time[i] : NAN, rec->stretch[i], rec->stress[i], pred[i]);
      }
      free(pred);
    }
    deap_record_set_free(set, n_set);
  }
  if (a->json && rc != CLI_OK) fprintf(out, "\n  ],\n  \"error\": \"a file could not be predicted (see stderr)\"\n}\n");
  else if (a->json && isfinite(worst)) fprintf(out, "\n  ],\n  \"worst_rms_pct\": %.10g\n}\n", worst);
  else if (a->json) fprintf(out, "\n  ],\n  \"worst_rms_pct\": null\n}\n");
  else if (rc == CLI_OK) fprintf(out, "worst RMS %.2f%% of peak\n", worst);
  return rc;
}

/* predict_table with its table on stdout only once every input was read: nothing printed
 * before a bad input (the JSON form prints its document naming the error, whole, after it). */
static int predict_all(const predict_args *a, const deap_material *mat, deap_atomic_file *af,
                       cli_plot *pl, deap_error *err) {
  char *text = NULL;
  size_t len = 0;
  FILE *out = open_memstream(&text, &len);
  if (!out) return cli_out_of_memory();
  const int rc = predict_table(a, mat, af, pl, out, err);
  if (fclose(out) != 0) {
    free(text);
    return cli_out_of_memory();
  }
  if (rc == CLI_OK || a->json) fwrite(text, 1, len, stdout);
  free(text);
  return rc;
}

int cli_predict_main(int argc, char **argv) {
  predict_args a = {.ro = deap_read_default_options(), .mode = DEAP_MODE_UNIAXIAL};
  a.paths = calloc((size_t)argc, sizeof *a.paths);
  a.kinds = calloc((size_t)argc, sizeof *a.kinds);
  a.modes = calloc((size_t)argc, sizeof *a.modes);
  int rc = !a.paths || !a.kinds || !a.modes ? cli_out_of_memory() : parse_predict_args(&a, argc, argv);
  deap_params *p = NULL;
  deap_atomic_file *af = NULL;
  deap_error err;
  deap_error_clear(&err);
  if (rc != CLI_OK) goto out;
  p = malloc(sizeof *p);
  if (!p || deap_params_read(a.params, p, &err)) {
    cli_print_error(&err);
    rc = CLI_EINPUT;
    goto out;
  }
  if (a.slack_set) p->material.slack = a.slack;
  if (a.output) {
    if (deap_atomic_open(a.output, a.force, &af, &err)) {
      cli_print_error(&err);
      rc = CLI_EOUTPUT;
      goto out;
    }
    fprintf(deap_atomic_stream(af), "file,time [s],stretch [-],measured stress [Pa],predicted stress [Pa]\n");
  }
  cli_plot *pl = a.plot_dir ? cli_plot_open(a.plot_dir, a.force, "deapfit predict: the model "
                                                                  "against measured tests")
                             : NULL;
  if (a.plot_dir && !pl) {
    if (af) deap_atomic_abort(af);
    rc = CLI_EOUTPUT;
    goto out;
  }
  if (pl) cli_plot_note(pl, "parameters: %s", a.params);
  rc = predict_all(&a, &p->material, af, pl, &err);
  if (pl) {
    const int prc = cli_plot_close(pl);
    if (rc == CLI_OK) rc = prc;
  }
  if (af && rc == CLI_OK && deap_atomic_commit(af, &err)) {
    cli_print_error(&err);
    rc = CLI_EOUTPUT;
  } else if (af && rc != CLI_OK) {
    deap_atomic_abort(af);
  }
out:
  free(p);
  free(a.paths);
  free(a.kinds);
  free(a.modes);
  return rc == CLI_OPT_HELP_SHOWN ? CLI_OK : rc;
}
