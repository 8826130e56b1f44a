/* `deapfit synth`: a virtual test from a parameter file. */
#include "cli.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static void synth_usage(FILE *out) {
  fprintf(out,
          "Usage: deapfit synth PARAMS.json -o OUT.csv [options]\n"
          "Writes a virtual test (time [s], stretch [-], nominal stress [Pa]) computed from the\n"
          "parameter file: Yeoh, or QLV when it has Prony terms (with the file's formulation and\n"
          "slack model; a file without \"model\" is read as nominal, slack film).\n"
          "  --slack film|cut|none  override the slack model (a film carries no compression)\n"
          "  --formulation nominal|cauchy  override what the Prony series relaxes\n"
          "  --protocol P        tensile (default) | relaxation | cyclic\n"
          "  --mode M            uniaxial (default) | equibiaxial | pure-shear\n"
          "  --stretch-max L     peak stretch (default 3)\n"
          "  --rate R            stretch rate of ramps in 1/s (default 0.05; tensile, cyclic)\n"
          "  --ramp-time S       relaxation ramp duration in s (default 2)\n"
          "  --hold-time S       relaxation hold duration in s (default 600)\n"
          "  --no-stretch        relaxation: ideal step at t = 0, no stretch column\n"
          "  --cycles N          cyclic: load-unload cycles (default 1)\n"
          "  --points N          rows (default 200)\n"
          "  --noise-rel X       Gaussian noise, sd = X * peak stress (default 0)\n"
          "  --seed S            noise seed (default 1)\n"
          "  -o FILE, --force    output CSV; replace an existing file only with --force\n"
          "Usage: deapfit synth --trace IN.csv -o OUT.csv [--current-noise A] [--voltage-noise V]\n"
          "                     [--seed S] [--shunt OHM] [--force]\n"
          "Adds seeded white Gaussian noise (standard deviations in A and V) to the current and\n"
          "voltage of a bench trace (e.g. from simulate --trajectory) and writes time [s],\n"
          "voltage [V], current [A] (the simulated state columns are not copied).\n");
}

/* synth --trace: the input, the noise and the shunt. */
typedef struct trace_job {
  const char *trace;
  double sd_i, sd_v, shunt; /* A, V, ohm (0: a current column) */
} trace_job;

/* One of --trace, --current-noise, --voltage-noise, --shunt with its value v. */
static int trace_option(const char *a, const char *v, trace_job *tj) {
  if (!strcmp(a, "--trace")) {
    tj->trace = v;
    return 0;
  }
  if (!strcmp(a, "--shunt")) return cli_parse_positive(a, v, "ohm", &tj->shunt);
  double d;
  if (strcmp(a, "--current-noise") && strcmp(a, "--voltage-noise")) {
    fprintf(stderr, "deapfit synth: unknown option '%s' (see deapfit help synth)\n", a);
    return CLI_EUSAGE;
  }
  if (cli_parse_double(a, v, &d)) return CLI_EUSAGE;
  if (!(d >= 0) || !isfinite(d)) {
    fprintf(stderr, "deapfit synth: %s expects a standard deviation >= 0, got %s\n", a, v);
    return CLI_EUSAGE;
  }
  *(a[2] == 'c' ? &tj->sd_i : &tj->sd_v) = d;
  return 0;
}

/* synth --trace: noise on a bench trace. */
static int synth_trace(const trace_job *tj, const char *params, const char *out,
                       unsigned long seed, int force) {
  if (params) {
    fprintf(stderr, "deapfit synth: --trace takes no parameter file (got '%s')\n", params);
    return CLI_EUSAGE;
  }
  deap_error err;
  deap_measure_options mo = deap_measure_default_options();
  mo.shunt_ohm = tj->shunt;
  deap_trace tr;
  int rc = deap_trace_read(tj->trace, &mo, &tr, &err);
  if (rc) {
    cli_print_error(&err);
    return CLI_EINPUT;
  }
  rc = deap_trace_add_noise(&tr, tj->sd_i, tj->sd_v, seed, &err);
  if (!rc) rc = deap_trace_write_csv(out, &tr, force, &err) ? CLI_EOUTPUT : 0;
  else rc = CLI_EUSAGE;
  deap_trace_free(&tr);
  if (rc) cli_print_error(&err);
  return rc;
}

int cli_synth_main(int argc, char **argv) {
  deap_synth_options so = deap_synth_default_options();
  const char *params = NULL, *output = NULL;
  trace_job tj = {0};
  int force = 0, slack_set = 0, form_set = 0;
  deap_slack slack = DEAP_SLACK_FILM;
  deap_formulation form = DEAP_FORM_QLV_NOMINAL;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    const char *v = i + 1 < argc ? argv[i + 1] : NULL;
    double d;
    size_t z;
    int needs = 1;
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      synth_usage(stdout);
      return CLI_OK;
    } else if (!strcmp(a, "--force")) {
      force = 1;
      needs = 0;
    } else if (!strcmp(a, "--no-stretch")) {
      so.omit_stretch = 1;
      needs = 0;
    } else if (a[0] != '-') {
      if (params) {
        fprintf(stderr, "deapfit synth: one parameter file only (got '%s' and '%s')\n", params, a);
        return CLI_EUSAGE;
      }
      params = a;
      needs = 0;
    } else if (!v) {
      fprintf(stderr, "deapfit synth: %s needs a value\n", a);
      return CLI_EUSAGE;
    } else if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
      output = v;
    } else if (!strcmp(a, "--trace") || !strcmp(a, "--shunt") || !strcmp(a, "--current-noise") ||
               !strcmp(a, "--voltage-noise")) {
      if (trace_option(a, v, &tj)) return CLI_EUSAGE;
    } else if (!strcmp(a, "--protocol")) {
      if (!strcmp(v, "tensile")) so.protocol = DEAP_PROTO_TENSILE;
      else if (!strcmp(v, "relaxation")) so.protocol = DEAP_PROTO_RELAXATION;
      else if (!strcmp(v, "cyclic")) so.protocol = DEAP_PROTO_CYCLIC;
      else {
        fprintf(stderr, "deapfit synth: --protocol expects tensile, relaxation or cyclic\n");
        return CLI_EUSAGE;
      }
    } else if (!strcmp(a, "--slack")) {
      if (deap_slack_parse(v, &slack)) {
        fprintf(stderr, "deapfit synth: --slack expects film, cut or none\n");
        return CLI_EUSAGE;
      }
      slack_set = 1;
    } else if (!strcmp(a, "--formulation")) {
      if (deap_formulation_parse(v, &form)) {
        fprintf(stderr, "deapfit synth: --formulation expects nominal or cauchy\n");
        return CLI_EUSAGE;
      }
      form_set = 1;
    } else if (!strcmp(a, "--mode")) {
      if (deap_mode_parse(v, &so.mode)) {
        fprintf(stderr, "deapfit synth: --mode expects uniaxial, equibiaxial or pure-shear\n");
        return CLI_EUSAGE;
      }
    } else if (!strcmp(a, "--stretch-max")) {
      if (cli_parse_double(a, v, &d)) return CLI_EUSAGE;
      so.stretch_max = d;
    } else if (!strcmp(a, "--rate")) {
      if (cli_parse_double(a, v, &d)) return CLI_EUSAGE;
      so.rate = d;
    } else if (!strcmp(a, "--ramp-time")) {
      if (cli_parse_double(a, v, &d)) return CLI_EUSAGE;
      so.ramp_time = d;
    } else if (!strcmp(a, "--hold-time")) {
      if (cli_parse_double(a, v, &d)) return CLI_EUSAGE;
      so.hold_time = d;
    } else if (!strcmp(a, "--noise-rel")) {
      if (cli_parse_double(a, v, &d)) return CLI_EUSAGE;
      so.noise_rel = d;
    } else if (!strcmp(a, "--cycles")) {
      if (cli_parse_size(a, v, &z)) return CLI_EUSAGE;
      so.n_cycles = (int)z;
    } else if (!strcmp(a, "--points")) {
      if (cli_parse_size(a, v, &z)) return CLI_EUSAGE;
      so.n_points = z;
    } else if (!strcmp(a, "--seed")) {
      if (cli_parse_size(a, v, &z)) return CLI_EUSAGE;
      so.seed = (unsigned long)z;
    } else {
      fprintf(stderr, "deapfit synth: unknown option '%s' (see deapfit help synth)\n", a);
      return CLI_EUSAGE;
    }
    if (needs) i++;
  }
  if (tj.trace && output) return synth_trace(&tj, params, output, so.seed, force);
  if (!params || !output) {
    fprintf(stderr, "deapfit synth: usage: deapfit synth PARAMS.json -o OUT.csv [options]\n");
    return CLI_EUSAGE;
  }
  deap_error err;
  deap_error_clear(&err);
  deap_params *p = malloc(sizeof *p);
  if (!p) return CLI_EINPUT;
  int rc = deap_params_read(params, p, &err);
  if (rc) {
    cli_print_error(&err);
    free(p);
    return CLI_EINPUT;
  }
  if (slack_set) p->material.slack = slack;
  if (form_set) p->material.formulation = form;
  deap_record *rec = NULL;
  rc = deap_synth(&p->material, &so, &rec, &err);
  free(p);
  if (rc) return cli_print_error(&err), CLI_EUSAGE;
  rc = deap_record_write_csv(output, rec, force, &err);
  deap_record_free(rec);
  if (rc) cli_print_error(&err);
  return rc ? CLI_EOUTPUT : CLI_OK;
}
