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
          "Yeoh when it has no Prony terms) on every file and prints the RMS and largest error in\n"
          "kPa and in %% of the file's peak stress, and the RMS once the model's stress is cut at 0\n"
          "(a thin film cannot carry compression: where QLV predicts it, the specimen is slack).\n"
          "  --mode M, --gauge-length MM, --area MM2, --columns SPEC   as for deapfit fit\n"
          "  -o FILE [--force]   also write time [s], stretch [-], measured and predicted stress [Pa]\n"
          "                      of every file to one CSV (a 'file' column says which)\n"
          "  --plot DIR          figures (PNG, SVG) of every file against the model with\n"
          "                      residuals, and DIR/index.html (replaced only with --force)\n");
}

int cli_predict_main(int argc, char **argv) {
  deap_read_options ro = deap_read_default_options();
  const char *params = NULL, *output = NULL, *plot_dir = NULL;
  int force = 0;
  const char **paths = calloc((size_t)argc, sizeof *paths);
  deap_test_kind *kinds = calloc((size_t)argc, sizeof *kinds);
  size_t n = 0;
  int rc = CLI_OK;
  if (!paths || !kinds) return CLI_EUSAGE;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
    double d;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      predict_usage(stdout);
      goto out;
    } else if (!strcmp(a, "--force")) {
      force = 1;
    } else if (a[0] != '-' && !params) {
      params = a;
    } else if (!v) {
      fprintf(stderr, "deapfit predict: %s needs a value\n", a);
      rc = CLI_EUSAGE;
      goto out;
    } else if (!strcmp(a, "--tensile") || !strcmp(a, "--relax")) {
      kinds[n] = a[2] == 't' ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION;
      paths[n++] = v;
      i++;
    } else if (!strcmp(a, "--mode")) {
      if (deap_mode_parse(v, &ro.mode)) {
        fprintf(stderr, "deapfit predict: --mode expects uniaxial, equibiaxial or pure-shear\n");
        rc = CLI_EUSAGE;
        goto out;
      }
      i++;
    } else if (!strcmp(a, "--gauge-length") || !strcmp(a, "--area")) {
      if (cli_parse_positive(a, v, a[2] == 'g' ? "mm" : "mm^2", &d)) { rc = CLI_EUSAGE; goto out; }
      if (a[2] == 'g') ro.gauge_length_m = d * 1e-3; else ro.area_m2 = d * 1e-6;
      i++;
    } else if (!strcmp(a, "--columns")) {
      ro.columns = v;
      i++;
    } else if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
      output = v;
      i++;
    } else if (!strcmp(a, "--plot")) {
      plot_dir = v;
      i++;
    } else {
      fprintf(stderr, "deapfit predict: unknown argument '%s' (see deapfit predict --help)\n", a);
      rc = CLI_EUSAGE;
      goto out;
    }
  }
  if (!params || n == 0) {
    fprintf(stderr, "deapfit predict: usage: deapfit predict PARAMS.json --tensile FILE...\n");
    rc = CLI_EUSAGE;
    goto out;
  }
  deap_error err;
  deap_error_clear(&err);
  deap_params *p = malloc(sizeof *p);
  if (!p || deap_params_read(params, p, &err)) {
    cli_print_error(&err);
    free(p);
    rc = CLI_EINPUT;
    goto out;
  }
  deap_atomic_file *af = NULL;
  if (output) {
    if (deap_atomic_open(output, force, &af, &err)) {
      cli_print_error(&err);
      free(p);
      rc = CLI_EOUTPUT;
      goto out;
    }
    fprintf(deap_atomic_stream(af), "file,time [s],stretch [-],measured stress [Pa],predicted stress [Pa]\n");
  }
  cli_plot *pl = plot_dir ? cli_plot_open(plot_dir, force, "deapfit predict: the model against "
                                                            "measured tests") : NULL;
  if (plot_dir && !pl) rc = CLI_EOUTPUT;
  if (pl) cli_plot_note(pl, "parameters: %s", params);
  printf("%-60s %8s %10s %10s %8s %8s %12s\n", "file", "rows", "peak kPa", "RMS kPa", "RMS %", "max %",
         "RMS % taut");
  for (size_t f = 0; f < n && rc == CLI_OK; f++) {
    deap_read_options o = ro;
    o.kind = kinds[f];
    deap_record *rec = NULL;
    if (deap_record_read(paths[f], &o, &rec, &err)) {
      cli_print_error(&err);
      rc = CLI_EINPUT;
      break;
    }
    double *pred = malloc(rec->n * sizeof *pred);
    int s = pred ? 0 : DEAP_ENOMEM;
    if (!s && !rec->stretch) {
      fprintf(stderr, "deapfit predict: %s has no stretch column: nothing to predict from\n", paths[f]);
      s = DEAP_EDATA;
    } else if (!s && p->material.n_prony > 0 && !rec->time) {
      fprintf(stderr, "deapfit predict: %s has no time column, and the parameters have Prony terms: "
                      "the viscoelastic model needs the time history\n", paths[f]);
      s = DEAP_EDATA;
    } else if (!s && p->material.n_prony > 0) {
      s = deap_qlv_stress(&p->material, rec->mode, rec->time, rec->stretch, rec->n, pred, NULL);
      if (s) fprintf(stderr, "deapfit predict: %s: the QLV model could not be evaluated (%s)\n", paths[f],
                     deap_strerror(s));
    } else if (!s) {
      const double C[3] = {p->material.C10, p->material.C20, p->material.C30};
      for (size_t i = 0; i < rec->n; i++) pred[i] = deap_yeoh_stress(rec->mode, C, rec->stretch[i], NULL, NULL);
    }
    if (s) {
      rc = CLI_EINPUT;
    } else {
      double ss = 0, emax = 0, peak = 0, ss_taut = 0;
      for (size_t i = 0; i < rec->n; i++) {
        const double e = pred[i] - rec->stress[i];
        const double et = (pred[i] > 0 ? pred[i] : 0.0) - rec->stress[i];
        ss += e * e;
        ss_taut += et * et;
        emax = fmax(emax, fabs(e));
        peak = fmax(peak, fabs(rec->stress[i]));
      }
      const double rms = sqrt(ss / (double)rec->n);
      printf("%-60s %8zu %10.4g %10.4g %8.2f %8.2f %12.2f\n", paths[f], rec->n, peak / 1e3, rms / 1e3,
             100 * rms / peak, 100 * emax / peak, 100 * sqrt(ss_taut / (double)rec->n) / peak);
      if (pl) cli_plot_file(pl, f + 1, rec, pred);
      if (af)
        for (size_t i = 0; i < rec->n; i++)
          fprintf(deap_atomic_stream(af), "%zu,%.10g,%.10g,%.10g,%.10g\n", f + 1,
                  rec->time ? rec->time[i] : NAN, rec->stretch[i], rec->stress[i], pred[i]);
    }
    free(pred);
    deap_record_free(rec);
  }
  if (af) {
    if (rc == CLI_OK) {
      if (deap_atomic_commit(af, &err)) {
        cli_print_error(&err);
        rc = CLI_EOUTPUT;
      }
    } else {
      deap_atomic_abort(af);
    }
  }
  if (pl) {
    const int prc = cli_plot_close(pl);
    if (rc == CLI_OK) rc = prc;
  }
  free(p);
out:
  free(paths);
  free(kinds);
  return rc;
}
