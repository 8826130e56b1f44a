/* `deapfit predict`: a parameter file's model against measured tests (prediction errors). */
#include "cli.h"
#include "cli_plot.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static void predict_usage(FILE *out) {
  fprintf(out,
          "Usage: deapfit predict PARAMS.json --tensile FILE... [--relax FILE...] [options]\n"
          "Evaluates the parameter file's model (QLV over each file's measured stretch history, or\n"
          "Yeoh when it has no Prony terms, with the file's formulation and slack model: a thin\n"
          "film carries no compression) on every file and prints the RMS and largest error in kPa\n"
          "and in %% of the file's peak stress, and the RMS under each slack model for comparison.\n"
          "  --slack film|cut|none  override the parameter file's slack model (a file without\n"
          "                      \"model\" is read as film, the default)\n"
          "  --mode M, --gauge-length MM, --area MM2, --columns SPEC,\n"
          "  --stretch-rate R    as for deapfit fit (R in 1/s: the time of a file without a time\n"
          "                      column, a constant-rate loading-unloading test)\n"
          "  --json              print the table as JSON instead of text\n"
          "  -o FILE [--force]   also write time [s], stretch [-], measured and predicted stress [Pa]\n"
          "                      (the model as above) of every file to one CSV ('file' = its number)\n"
          "  --plot DIR          figures (PNG, SVG) of every file against the model with\n"
          "                      residuals, and DIR/index.html (replaced only with --force)\n");
}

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
static void print_json_string(const char *s) {
  putchar('"');
  for (const unsigned char *c = (const unsigned char *)s; *c; c++) {
    if (*c == '"' || *c == '\\') printf("\\%c", *c);
    else if (*c < 0x20) printf("\\u%04x", *c);
    else putchar(*c);
  }
  putchar('"');
}

static void print_json_file(const char *path, const file_errors *fe, int first) {
  printf("%s    {\"path\": ", first ? "" : ",\n");
  print_json_string(path);
  printf(", \"rows\": %zu", fe->rows);
  const char *key[7] = {"peak_stress_Pa", "rms_Pa", "rms_pct", "max_pct", "none", "cut", "film"};
  const double val[7] = {fe->peak_Pa, fe->rms_Pa, fe->rms_pct, fe->max_pct, fe->rms_pct_slack[0],
                         fe->rms_pct_slack[1], fe->rms_pct_slack[2]};
  for (int k = 0; k < 7; k++) {
    printf(k == 4 ? ", \"rms_pct_by_slack\": {\"%s\": " : k > 4 ? ", \"%s\": " : ", \"%s\": ", key[k]);
    if (isfinite(val[k])) printf("%.10g", val[k]); /* JSON has no NaN */
    else printf("null");
  }
  printf("}}");
}

typedef struct predict_args {
  deap_read_options ro;
  const char *params, *output, *plot_dir;
  int force, json, slack_set;
  double stretch_rate; /* 1/s: time of a file without a time column (0 = none given) */
  deap_slack slack;
  const char **paths;
  deap_test_kind *kinds;
  size_t n;
} predict_args;

/* argv into a; returns CLI_OK, -1 after --help, or an exit code. */
static int parse_predict_args(predict_args *a, int argc, char **argv) {
  for (int i = 1; i < argc; i++) {
    const char *o = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
    double d;
    if (!strcmp(o, "--help") || !strcmp(o, "-h")) {
      predict_usage(stdout);
      return -1;
    } else if (!strcmp(o, "--force") || !strcmp(o, "--json")) {
      if (o[2] == 'f') a->force = 1; else a->json = 1;
      continue;
    } else if (o[0] != '-' && !a->params) {
      a->params = o;
      continue;
    } else if (!v) {
      fprintf(stderr, "deapfit predict: %s needs a value\n", o);
      return CLI_EUSAGE;
    } else if (!strcmp(o, "--tensile") || !strcmp(o, "--relax")) {
      a->kinds[a->n] = o[2] == 't' ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION;
      a->paths[a->n++] = v;
    } else if (!strcmp(o, "--slack")) {
      if (deap_slack_parse(v, &a->slack)) {
        fprintf(stderr, "deapfit predict: --slack expects film, cut or none, got '%s'\n", v);
        return CLI_EUSAGE;
      }
      a->slack_set = 1;
    } else if (!strcmp(o, "--mode")) {
      if (deap_mode_parse(v, &a->ro.mode)) {
        fprintf(stderr, "deapfit predict: --mode expects uniaxial, equibiaxial or pure-shear\n");
        return CLI_EUSAGE;
      }
    } else if (!strcmp(o, "--gauge-length") || !strcmp(o, "--area")) {
      if (cli_parse_positive(o, v, o[2] == 'g' ? "mm" : "mm^2", &d)) return CLI_EUSAGE;
      if (o[2] == 'g') a->ro.gauge_length_m = d * 1e-3; else a->ro.area_m2 = d * 1e-6;
    } else if (!strcmp(o, "--columns")) {
      a->ro.columns = v;
    } else if (!strcmp(o, "--stretch-rate")) {
      if (cli_parse_positive(o, v, "1/s", &a->stretch_rate)) return CLI_EUSAGE;
    } else if (!strcmp(o, "-o") || !strcmp(o, "--output")) {
      a->output = v;
    } else if (!strcmp(o, "--plot")) {
      a->plot_dir = v;
    } else {
      fprintf(stderr, "deapfit predict: unknown argument '%s' (see deapfit predict --help)\n", o);
      return CLI_EUSAGE;
    }
    i++;
  }
  if (!a->params || a->n == 0) {
    fprintf(stderr, "deapfit predict: usage: deapfit predict PARAMS.json --tensile FILE...\n");
    return CLI_EUSAGE;
  }
  return CLI_OK;
}

/* Every file predicted, the table (text or JSON) printed, the CSV rows written to af. */
static int predict_all(const predict_args *a, const deap_material *mat, deap_atomic_file *af,
                       cli_plot *pl, deap_error *err) {
  int rc = CLI_OK;
  double worst = NAN;
  if (a->json) {
    printf("{\n  \"parameters\": ");
    print_json_string(a->params);
    printf(",\n  \"model\": {\"formulation\": \"%s\", \"slack\": \"%s\"},\n  \"files\": [\n",
           deap_formulation_name(mat->formulation), deap_slack_name(mat->slack));
  } else {
    printf("model: QLV on the %s stress, slack %s\n%-60s %8s %10s %10s %8s %8s %8s %8s %8s\n",
           deap_formulation_name(mat->formulation), deap_slack_name(mat->slack), "file", "rows",
           "peak kPa", "RMS kPa", "RMS %", "max %", "none %", "cut %", "film %");
  }
  for (size_t f = 0; f < a->n && rc == CLI_OK; f++) {
    deap_read_options o = a->ro;
    o.kind = a->kinds[f];
    deap_record *rec = NULL;
    if (deap_record_read(a->paths[f], &o, &rec, err) ||
        cli_record_at_rate(&rec, a->stretch_rate, err)) {
      cli_print_error(err);
      rc = CLI_EINPUT;
      break;
    }
    double *pred = malloc(rec->n * sizeof *pred);
    file_errors fe;
    int s = pred ? predict_file(mat, rec, pred, &fe) : DEAP_ENOMEM;
    if (s == DEAP_EDATA)
      fprintf(stderr, "deapfit predict: %s: %s\n", a->paths[f],
              rec->stretch ? "no time column, and the parameters have Prony terms: the viscoelastic "
                             "model needs the time history" : "no stretch column: nothing to predict from");
    else if (s)
      fprintf(stderr, "deapfit predict: %s: the model could not be evaluated (%s)\n", a->paths[f],
              deap_strerror(s));
    if (s) {
      rc = CLI_EINPUT;
    } else {
      if (!(fe.rms_pct <= worst)) worst = fe.rms_pct;
      if (a->json) print_json_file(a->paths[f], &fe, f == 0);
      else
        printf("%-60s %8zu %10.4g %10.4g %8.2f %8.2f %8.2f %8.2f %8.2f\n", a->paths[f], fe.rows,
               fe.peak_Pa / 1e3, fe.rms_Pa / 1e3, fe.rms_pct, fe.max_pct, fe.rms_pct_slack[0],
               fe.rms_pct_slack[1], fe.rms_pct_slack[2]);
      if (pl) cli_plot_file(pl, f + 1, rec, pred);
      if (af)
        for (size_t i = 0; i < rec->n; i++)
          fprintf(deap_atomic_stream(af), "%zu,%.10g,%.10g,%.10g,%.10g\n", f + 1,
                  rec->time ? rec->time[i] : NAN, rec->stretch[i], rec->stress[i], pred[i]);
    }
    free(pred);
    deap_record_free(rec);
  }
  if (a->json && rc != CLI_OK) printf("\n  ],\n  \"error\": \"a file could not be predicted (see stderr)\"\n}\n");
  else if (a->json && isfinite(worst)) printf("\n  ],\n  \"worst_rms_pct\": %.10g\n}\n", worst);
  else if (a->json) printf("\n  ],\n  \"worst_rms_pct\": null\n}\n");
  else if (rc == CLI_OK) printf("worst RMS %.2f%% of peak\n", worst);
  return rc;
}

int cli_predict_main(int argc, char **argv) {
  predict_args a = {.ro = deap_read_default_options()};
  a.paths = calloc((size_t)argc, sizeof *a.paths);
  a.kinds = calloc((size_t)argc, sizeof *a.kinds);
  int rc = !a.paths || !a.kinds ? CLI_EUSAGE : parse_predict_args(&a, argc, argv);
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
  return rc < 0 ? CLI_OK : rc;
}
