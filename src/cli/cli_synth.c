/* `deapfit synth`: a virtual test from a parameter file. */
#include "cli.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

enum {
  Y_PROTOCOL = CLI_ID_LOCAL,
  Y_STRETCH_MAX,
  Y_RATE,
  Y_RAMP_TIME,
  Y_HOLD_TIME,
  Y_NO_STRETCH,
  Y_CYCLES,
  Y_POINTS,
  Y_NOISE_REL,
  Y_TRACE,
  Y_SHUNT,
  Y_CURRENT_NOISE,
  Y_VOLTAGE_NOISE,
  Y_SYNTH_MODE
};

static const cli_opt synth_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_CHOICE, .id = CLI_ID_SLACK, .name = "--slack", .arg = "film|cut|none",
     .choices = "film|cut|none", .accept = cli_accept_slack,
     .help = "override the slack model (a film carries no compression)"},
    {.type = CLI_OPT_CHOICE, .id = CLI_ID_FORMULATION, .name = "--formulation",
     .arg = "nominal|cauchy", .choices = "nominal|cauchy", .accept = cli_accept_formulation,
     .help = "override what the Prony series relaxes"},
    {.type = CLI_OPT_CHOICE, .id = Y_PROTOCOL, .name = "--protocol", .arg = "P",
     .choices = "tensile|relaxation|cyclic", .def = "tensile",
     .help = "tensile (default) | relaxation | cyclic"},
    {.type = CLI_OPT_CHOICE, .id = Y_SYNTH_MODE, .name = "--mode", .arg = "M",
     .choices = "uniaxial|equibiaxial|pure-shear", .accept = cli_accept_mode, .def = "uniaxial",
     .help = "uniaxial (default) | equibiaxial | pure-shear"},
    {.type = CLI_OPT_NONNEG, .id = Y_STRETCH_MAX, .name = "--stretch-max", .arg = "L", .def = "3",
     .help = "peak stretch (default 3)"},
    {.type = CLI_OPT_NUMBER, .id = Y_RATE, .name = "--rate", .arg = "R", .unit = "1/s",
     .def = "0.05", .help = "stretch rate of ramps in 1/s (default 0.05; tensile, cyclic)"},
    {.type = CLI_OPT_NUMBER, .id = Y_RAMP_TIME, .name = "--ramp-time", .arg = "S", .unit = "s",
     .def = "2", .help = "relaxation ramp duration in s (default 2)"},
    {.type = CLI_OPT_NUMBER, .id = Y_HOLD_TIME, .name = "--hold-time", .arg = "S", .unit = "s",
     .def = "600", .help = "relaxation hold duration in s (default 600)"},
    {.type = CLI_OPT_FLAG, .id = Y_NO_STRETCH, .name = "--no-stretch",
     .help = "relaxation: ideal step at t = 0, no stretch column"},
    {.type = CLI_OPT_COUNT, .id = Y_CYCLES, .name = "--cycles", .arg = "N", .lo = 0, .hi = -1,
     .def = "1", .help = "cyclic: load-unload cycles (default 1)"},
    {.type = CLI_OPT_COUNT, .id = Y_POINTS, .name = "--points", .arg = "N", .lo = 0, .hi = -1,
     .def = "200", .help = "rows (default 200)"},
    {.type = CLI_OPT_NUMBER, .id = Y_NOISE_REL, .name = "--noise-rel", .arg = "X", .def = "0",
     .help = "Gaussian noise, sd = X * peak stress (default 0)"},
    {.type = CLI_OPT_COUNT, .id = CLI_ID_SEED, .name = "--seed", .arg = "S", .lo = 0, .hi = -1,
     .def = "1", .help = "noise seed (default 1)"},
    {.type = CLI_OPT_OUTPUT, .id = CLI_ID_OUTPUT, .name = "--output", .alias = "-o", .arg = "FILE",
     .left = "-o FILE, --force", .help = "output CSV; replace an existing file only with --force"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force",
     .flags = CLI_OPT_FORCE | CLI_OPT_SHOWN_ABOVE, .help = "(above)"},
    {.type = CLI_OPT_TEXT,
     .help = "Usage: deapfit synth --trace IN.csv -o OUT.csv [--current-noise A] [--voltage-noise V]\n"
             "                     [--seed S] [--shunt OHM] [--force]\n"
             "Adds seeded white Gaussian noise (standard deviations in A and V) to the current and\n"
             "voltage of a bench trace (e.g. from simulate --trajectory) and writes time [s],\n"
             "voltage [V], current [A] (the simulated state columns are not copied)."},
    {.type = CLI_OPT_INPUT, .id = Y_TRACE, .name = "--trace", .arg = "IN.csv"},
    {.type = CLI_OPT_NONNEG, .id = Y_CURRENT_NOISE, .name = "--current-noise", .arg = "A",
     .unit = "A"},
    {.type = CLI_OPT_NONNEG, .id = Y_VOLTAGE_NOISE, .name = "--voltage-noise", .arg = "V",
     .unit = "V"},
    {.type = CLI_OPT_POSITIVE, .id = Y_SHUNT, .name = "--shunt", .arg = "OHM", .unit = "ohm"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_synth_table = {
    .command = "synth", .help_cmd = "synth", .width = 19, .opts = synth_opts,
    .usage =
        "Usage: deapfit synth PARAMS.json -o OUT.csv [options]\n"
        "Writes a virtual test (time [s], stretch [-], nominal stress [Pa]) computed from the\n"
        "parameter file: Yeoh, or QLV when it has Prony terms (with the file's formulation and\n"
        "slack model; a file without \"model\" is read as nominal, slack film).\n"};

/* synth --trace: the input, the noise and the shunt. */
typedef struct trace_job {
  const char *trace;
  double sd_i, sd_v, shunt; /* A, V, ohm (0: a current column) */
} trace_job;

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

typedef struct synth_args {
  deap_synth_options so;
  const char *params, *output;
  trace_job tj;
  int force, slack_set, form_set;
  deap_slack slack;
  deap_formulation form;
} synth_args;

static int synth_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  static const deap_protocol protocols[] = {DEAP_PROTO_TENSILE, DEAP_PROTO_RELAXATION,
                                                  DEAP_PROTO_CYCLIC};
  synth_args *a = ctx;
  if (!o) {
    if (a->params)
      return cli_opt_error(&cli_synth_table, "one parameter file only (got '%s' and '%s')",
                           a->params, v->text);
    a->params = v->text;
    return 0;
  }
  switch (o->id) {
  case CLI_ID_FORCE: a->force = 1; break;
  case Y_NO_STRETCH: a->so.omit_stretch = 1; break;
  case CLI_ID_OUTPUT: a->output = v->text; break;
  case Y_TRACE: a->tj.trace = v->text; break;
  case Y_SHUNT: a->tj.shunt = v->number; break;
  case Y_CURRENT_NOISE: a->tj.sd_i = v->number; break;
  case Y_VOLTAGE_NOISE: a->tj.sd_v = v->number; break;
  case Y_PROTOCOL: a->so.protocol = protocols[v->choice]; break;
  case CLI_ID_SLACK:
    deap_slack_parse(v->text, &a->slack);
    a->slack_set = 1;
    break;
  case CLI_ID_FORMULATION:
    deap_formulation_parse(v->text, &a->form);
    a->form_set = 1;
    break;
  case Y_SYNTH_MODE: deap_mode_parse(v->text, &a->so.mode); break;
  case Y_STRETCH_MAX: a->so.stretch_max = v->number; break;
  case Y_RATE: a->so.rate = v->number; break;
  case Y_RAMP_TIME: a->so.ramp_time = v->number; break;
  case Y_HOLD_TIME: a->so.hold_time = v->number; break;
  case Y_NOISE_REL: a->so.noise_rel = v->number; break;
  case Y_CYCLES: a->so.n_cycles = v->count > 1000000 ? 1000000 : (int)v->count; break;
  case Y_POINTS: a->so.n_points = (size_t)v->count; break;
  case CLI_ID_SEED: a->so.seed = (unsigned long)v->count; break;
  default: break;
  }
  return 0;
}

int cli_synth_main(int argc, char **argv) {
  synth_args a = {.so = deap_synth_default_options(), .slack = DEAP_SLACK_FILM,
                  .form = DEAP_FORM_QLV_NOMINAL};
  const int prc = cli_opt_parse(&cli_synth_table, argc, argv, synth_opt, &a);
  if (prc) return prc == CLI_OPT_HELP_SHOWN ? CLI_OK : prc;
  if (a.so.omit_stretch && (a.tj.trace || a.so.protocol != DEAP_PROTO_RELAXATION))
    return cli_opt_error(&cli_synth_table, "--no-stretch applies to --protocol relaxation only (a "
                                           "tensile or cyclic test, or a trace, keeps its stretch)");
  deap_synth_options so = a.so;
  const char *params = a.params, *output = a.output;
  const trace_job tj = a.tj;
  const int force = a.force, slack_set = a.slack_set, form_set = a.form_set;
  const deap_slack slack = a.slack;
  const deap_formulation form = a.form;
  if (tj.trace && output) return synth_trace(&tj, params, output, so.seed, force);
  if (!params || !output) {
    return cli_opt_error(&cli_synth_table, "usage: deapfit synth PARAMS.json -o OUT.csv [options]");
  }
  deap_error err;
  deap_error_clear(&err);
  deap_params *p = malloc(sizeof *p);
  if (!p) return cli_out_of_memory();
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
