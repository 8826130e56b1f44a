/* `deapfit export`: a parameter file as finite-element input cards (the work is deap_fe_export). */
#include "cli.h"
#include "deapfit/fe_export.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static void export_usage(FILE *out) {
  fprintf(out,
          "Usage: deapfit export --format abaqus|ansys PARAMS.json [-o FILE] [options]\n"
          "Writes the parameter file's material as FE input cards: Abaqus (also read by\n"
          "CalculiX) *MATERIAL, *HYPERELASTIC, YEOH and *VISCOELASTIC, TIME=PRONY (g_i, k_i,\n"
          "tau_i), or Ansys APDL TB,HYPER,..,YEOH and TB,PRONY,..,SHEAR. Every convention is\n"
          "written on the card as a comment: the moduli (instantaneous or long-term), D1, the\n"
          "units, and the viscoelastic formulation the set was fitted in (a warning goes to\n"
          "stderr when it is the nominal-stress QLV, which FE codes do not integrate).\n"
          "  --format F           abaqus (or calculix) | ansys (required)\n"
          "  --units U            SI (Pa, kg/m^3, s; default) | mm-N-s | mm-tonne-s (both MPa,\n"
          "                       tonne/mm^3, s: the same consistent system)\n"
          "  --moduli M           instantaneous (default: deapfit's constants, Abaqus\n"
          "                       MODULI=INSTANTANEOUS) | long-term (g_inf x them, Abaqus only)\n"
          "  --bulk B             elastic (default: k_i = 0, the bulk modulus does not relax) |\n"
          "                       as-shear (k_i = g_i)\n"
          "  --bulk-ratio R       K0/mu0 that sets D1 = 2/K0, mu0 = 2 C10 (default 1000,\n"
          "                       Poisson's ratio 0.4995)\n"
          "  --density RHO        also write the density, given in kg/m^3 (VHB 4910: about 960)\n"
          "  --name NAME          material name (default DEAPFIT)\n"
          "  -o, --output FILE    output file (default: standard output)\n"
          "  --force              replace an existing output file\n"
          "Exit codes: 0 ok, 2 usage, 3 bad parameter file or a set that cannot be exported,\n"
          "5 output.\n");
}

/* One option with a value; returns 1 if taken, 0 if not mine, -1 on a bad value. */
static int parse_valued(const char *a, const char *v, deap_fe_options *o, const char **output,
                        const char **format_name) {
  if (!strcmp(a, "--format")) {
    *format_name = v;
    if (deap_fe_format_parse(v, &o->format)) {
      fprintf(stderr, "deapfit export: --format expects abaqus or ansys, got '%s'\n", v);
      return -1;
    }
  } else if (!strcmp(a, "--units")) {
    if (deap_fe_units_parse(v, &o->units)) {
      fprintf(stderr, "deapfit export: --units expects SI, mm-N-s or mm-tonne-s, got '%s'\n", v);
      return -1;
    }
  } else if (!strcmp(a, "--moduli")) {
    if (!strcmp(v, "instantaneous")) o->moduli = DEAP_FE_MODULI_INSTANTANEOUS;
    else if (!strcmp(v, "long-term")) o->moduli = DEAP_FE_MODULI_LONG_TERM;
    else {
      fprintf(stderr, "deapfit export: --moduli expects instantaneous or long-term, got '%s'\n", v);
      return -1;
    }
  } else if (!strcmp(a, "--bulk")) {
    if (!strcmp(v, "elastic")) o->bulk = DEAP_FE_BULK_ELASTIC;
    else if (!strcmp(v, "as-shear")) o->bulk = DEAP_FE_BULK_AS_SHEAR;
    else {
      fprintf(stderr, "deapfit export: --bulk expects elastic or as-shear, got '%s'\n", v);
      return -1;
    }
  } else if (!strcmp(a, "--bulk-ratio")) {
    if (cli_parse_double(a, v, &o->bulk_ratio)) return -1;
    if (!(o->bulk_ratio > 1)) {
      fprintf(stderr, "deapfit export: --bulk-ratio expects K0/mu0 > 1, got '%s'\n", v);
      return -1;
    }
  } else if (!strcmp(a, "--density")) {
    if (cli_parse_positive(a, v, "kg/m^3", &o->density_kg_m3)) return -1;
  } else if (!strcmp(a, "--name")) {
    o->material_name = v;
  } else if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
    *output = v;
  } else {
    return 0;
  }
  return 1;
}

int cli_export_main(int argc, char **argv) {
  deap_fe_options o = deap_fe_default_options();
  const char *params = NULL, *output = "-", *format_name = NULL;
  int force = 0;
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
      export_usage(stdout);
      return CLI_OK;
    }
    if (!strcmp(a, "--force")) {
      force = 1;
      continue;
    }
    if (a[0] != '-' || !a[1]) {
      if (params) {
        fprintf(stderr, "deapfit export: one parameter file only (got '%s' and '%s')\n", params, a);
        return CLI_EUSAGE;
      }
      params = a;
      continue;
    }
    if (i + 1 >= argc) {
      fprintf(stderr, "deapfit export: %s needs a value (see deapfit help export)\n", a);
      return CLI_EUSAGE;
    }
    const int r = parse_valued(a, argv[i + 1], &o, &output, &format_name);
    if (r < 0) return CLI_EUSAGE;
    if (r == 0) {
      fprintf(stderr, "deapfit export: unknown option '%s' (see deapfit help export)\n", a);
      return CLI_EUSAGE;
    }
    i++;
  }
  if (!params || !format_name) {
    fprintf(stderr, "deapfit export: usage: deapfit export --format abaqus|ansys PARAMS.json "
                    "[-o FILE]\n");
    return CLI_EUSAGE;
  }
  deap_error err;
  deap_error_clear(&err);
  deap_params *p = deap_params_alloc();
  if (!p || deap_params_read(params, p, &err)) {
    if (p) cli_print_error(&err);
    deap_params_free(p);
    return CLI_EINPUT;
  }
  o.source = params;
  char *text = NULL;
  int rc = deap_fe_export(deap_params_material(p), &o, &text, &err);
  const char *warning = deap_fe_formulation_warning(deap_params_material(p));
  deap_params_free(p);
  if (rc) {
    cli_print_error(&err);
    return rc == DEAP_ENOMEM ? CLI_EOUTPUT : CLI_EINPUT;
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
