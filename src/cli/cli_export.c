/* `deapfit export`: a parameter file as finite-element input cards (the work is deap_fe_export). */
#include "cli.h"
#include "deapfit/fe_export.h"
#include "deapfit/uncertainty.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

enum {
  E_FORMAT = CLI_ID_LOCAL, E_UNITS, E_MODULI, E_BULK, E_BULK_RATIO, E_DENSITY, E_NAME,
  E_MATERIAL_ID
};

static int accept_format(const char *v) {
  deap_fe_format f;
  return deap_fe_format_parse(v, &f);
}
static int accept_units(const char *v) {
  deap_fe_units u;
  return deap_fe_units_parse(v, &u);
}

static const cli_opt export_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_CHOICE, .id = E_FORMAT, .name = "--format", .arg = "F",
     .choices = "abaqus|ansys", .accept = accept_format,
     .help = "abaqus | ansys (required); calculix = abaqus: CalculiX reads\n"
             "the Abaqus card but ignores its viscoelastic part (said on the card)"},
    {.type = CLI_OPT_CHOICE, .id = E_UNITS, .name = "--units", .arg = "U",
     .choices = "SI|mm-N-s|mm-tonne-s", .accept = accept_units, .def = "SI",
     .help = "SI (Pa, kg/m^3, s; default) | mm-N-s | mm-tonne-s (both MPa,\n"
             "tonne/mm^3, s: the same consistent system)"},
    {.type = CLI_OPT_CHOICE, .id = E_MODULI, .name = "--moduli", .arg = "M",
     .choices = "instantaneous|long-term", .def = "instantaneous",
     .help = "instantaneous (default: deapfit's constants, Abaqus\n"
             "MODULI=INSTANTANEOUS) | long-term (g_inf x them, Abaqus only)"},
    {.type = CLI_OPT_CHOICE, .id = E_BULK, .name = "--bulk", .arg = "B", .choices = "elastic|as-shear",
     .def = "elastic",
     .help = "elastic (default: k_i = 0, the bulk modulus does not relax) |\n"
             "as-shear (k_i = g_i)"},
    {.type = CLI_OPT_NUMBER, .id = E_BULK_RATIO, .name = "--bulk-ratio", .arg = "R", .def = "1000",
     .example = "1000",
     .help = "K0/mu0 that sets D1 = 2/K0, mu0 = 2 C10 (default 1000,\n"
             "Poisson's ratio 0.4995)"},
    {.type = CLI_OPT_POSITIVE, .id = E_DENSITY, .name = "--density", .arg = "RHO", .unit = "kg/m^3",
     .help = "also write the density, given in kg/m^3 (VHB 4910: about 960)"},
    {.type = CLI_OPT_STRING, .id = E_NAME, .name = "--name", .arg = "NAME", .def = "DEAPFIT",
     .help = "material name (default DEAPFIT)"},
    {.type = CLI_OPT_COUNT, .id = E_MATERIAL_ID, .name = "--material-id", .arg = "N", .lo = 1,
     .hi = 0, .def = "1", .example = "2",
     .help = "Ansys material number (MAT, TB, MP; default 1; --format ansys only)"},
    {.type = CLI_OPT_OUTPUT, .id = CLI_ID_OUTPUT, .name = "--output", .alias = "-o", .arg = "FILE",
     .help = "output file (default: standard output)"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force", .flags = CLI_OPT_FORCE,
     .help = "replace an existing output file"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_export_table = {
    .command = "export", .help_cmd = "export", .width = 20, .opts = export_opts,
    .usage =
        "Usage: deapfit export --format abaqus|ansys PARAMS.json [-o FILE] [options]\n"
        "Writes the parameter file's material as FE input cards: Abaqus *MATERIAL,\n"
        "*HYPERELASTIC, YEOH and *VISCOELASTIC, TIME=PRONY (g_i, k_i, tau_i), or Ansys APDL\n"
        "TB,HYPER,..,YEOH and TB,PRONY,..,SHEAR. Every convention is written on the card as a\n"
        "comment: the moduli (instantaneous or long-term), D1, the units, the viscoelastic\n"
        "formulation the set was fitted in (a warning goes to stderr when it is the\n"
        "nominal-stress QLV, which FE codes do not integrate), the constants the fit flagged\n"
        "as not identifiable, and what CalculiX makes of the Abaqus card: it ignores\n"
        "MODULI= and *VISCOELASTIC and runs a purely elastic material (too stiff at long\n"
        "times by 1/g_inf with the default instantaneous moduli).\n",
    .epilogue = "Exit codes: 0 ok, 2 usage, 3 bad parameter file or a set that cannot be exported,\n"
                "5 output, 10 out of memory.\n"};

typedef struct export_args {
  deap_fe_options o;
  const char *params, *output, *format_name;
  int force, material_id_given;
} export_args;

static int export_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  export_args *a = ctx;
  if (!o) {
    if (a->params)
      return cli_opt_error(&cli_export_table, "one parameter file only (got '%s' and '%s')",
                           a->params, v->text);
    a->params = v->text;
    return 0;
  }
  switch (o->id) {
  case E_FORMAT:
    a->format_name = v->text;
    deap_fe_format_parse(v->text, &a->o.format);
    break;
  case E_UNITS: deap_fe_units_parse(v->text, &a->o.units); break;
  case E_MODULI:
    a->o.moduli = v->choice ? DEAP_FE_MODULI_LONG_TERM : DEAP_FE_MODULI_INSTANTANEOUS;
    break;
  case E_BULK: a->o.bulk = v->choice ? DEAP_FE_BULK_AS_SHEAR : DEAP_FE_BULK_ELASTIC; break;
  case E_BULK_RATIO:
    if (!(v->number > 1)) return cli_opt_bad(&cli_export_table, o, v->text, "K0/mu0 > 1");
    a->o.bulk_ratio = v->number;
    break;
  case E_DENSITY: a->o.density_kg_m3 = v->number; break;
  case E_NAME: a->o.material_name = v->text; break;
  case E_MATERIAL_ID:
    if (v->count > 2147483647L) return cli_opt_bad(&cli_export_table, o, v->text, "a material number");
    a->o.material_id = (int)v->count;
    a->material_id_given = 1;
    break;
  case CLI_ID_OUTPUT: a->output = v->text; break;
  case CLI_ID_FORCE: a->force = 1; break;
  default: break;
  }
  return 0;
}

/* The material parameters the fit flagged as not identifiable, as deap_fe_options wants them. */
static unsigned long flagged(const deap_params *p) {
  const deap_material *m = deap_params_material(p);
  unsigned long mask = 0;
  for (size_t i = 0; i < deap_material_n_params(m) && i < 8 * sizeof mask; i++) {
    char name[16];
    int ok = 1;
    if (!deap_params_get(p, deap_uq_param_name(i, name, sizeof name), NULL, NULL, &ok) && !ok)
      mask |= 1ul << i;
  }
  return mask;
}

int cli_export_main(int argc, char **argv) {
  export_args a = {.o = deap_fe_default_options(), .output = "-"};
  const int prc = cli_opt_parse(&cli_export_table, argc, argv, export_opt, &a);
  if (prc) return prc == CLI_OPT_HELP_SHOWN ? CLI_OK : prc;
  if (!a.params || !a.format_name)
    return cli_opt_error(&cli_export_table, "usage: deapfit export --format abaqus|ansys PARAMS.json "
                                            "[-o FILE]");
  if (a.o.format == DEAP_FE_ANSYS && a.o.moduli == DEAP_FE_MODULI_LONG_TERM)
    return cli_opt_error(&cli_export_table, "--moduli long-term applies to --format abaqus only "
                                            "(Ansys reads TB,HYPER beside TB,PRONY as instantaneous "
                                            "constants)");
  if (a.material_id_given && a.o.format != DEAP_FE_ANSYS)
    return cli_opt_error(&cli_export_table, "--material-id applies to --format ansys only (the "
                                            "Abaqus card names the material: --name)");
  deap_fe_options o = a.o;
  const char *params = a.params, *output = a.output;
  const int force = a.force;
  deap_error err;
  deap_error_clear(&err);
  deap_params *p = deap_params_alloc();
  if (!p || deap_params_read(params, p, &err)) {
    if (p) cli_print_error(&err);
    deap_params_free(p);
    return CLI_EINPUT;
  }
  o.source = params;
  o.not_identifiable = flagged(p);
  char *text = NULL;
  int rc = deap_fe_export(deap_params_material(p), &o, &text, &err);
  const char *warning = deap_fe_formulation_warning(deap_params_material(p));
  deap_params_free(p);
  if (rc) {
    cli_print_error(&err);
    return rc == DEAP_ENOMEM ? CLI_ENOMEM : CLI_EINPUT;
  }
  if (warning) fprintf(stderr, "deapfit export: warning: %s\n", warning);
  rc = deap_atomic_write_string(output, force, text, &err);
  free(text);
  if (rc) {
    cli_print_error(&err);
    return CLI_EOUTPUT;
  }
  if (strcmp(output, "-")) fprintf(stderr, "deapfit export: wrote %s\n", output);
  return CLI_OK;
}
