/* `deapfit dma FILE [--reference-temperature C] [--prony-terms N] [--json] [-o OUT.json]`: the
 * master curve of a DMA sweep by time-temperature superposition, WLF and Arrhenius fitted to its
 * shifts, and its Prony series. */
#include "cli.h"
#include "deapfit/dma.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { D_REFERENCE = CLI_ID_LOCAL, D_TERMS, D_OVERLAP };

static const cli_opt dma_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_NUMBER,
     .id = D_REFERENCE,
     .name = "--reference-temperature",
     .arg = "C",
     .unit = "C",
     .example = "25",
     .help = "the temperature (C) the master curve is built at: one of the\n"
             "sweep's (default the middle one)"},
    {.type = CLI_OPT_COUNT,
     .id = D_TERMS,
     .name = "--prony-terms",
     .arg = "N|auto",
     .lo = 1,
     .hi = DEAP_DMA_MAX_TERMS,
     .choices = "auto",
     .def = "auto",
     .example = "4",
     .help = "Prony terms of the master curve (default auto: 1-16 by AICc)"},
    {.type = CLI_OPT_FLAG,
     .id = D_OVERLAP,
     .name = "--overlap-shifts",
     .help = "keep the shifts of the overlap construction, their error\n"
             "propagated into the series (default: refined jointly with it)"},
    {.type = CLI_OPT_FLAG,
     .id = CLI_ID_JSON,
     .name = "--json",
     .help = "the results as JSON on stdout"},
    {.type = CLI_OPT_OUTPUT,
     .id = CLI_ID_OUTPUT,
     .name = "--output",
     .alias = "-o",
     .arg = "OUT.json",
     .flags = CLI_OPT_NOREC,
     .help = "write them as a parameter-file-like JSON (temperature.reference_C,\n"
             "the shift function, temperature.shift_factors, the Prony series)"},
    {.type = CLI_OPT_FLAG,
     .id = CLI_ID_FORCE,
     .name = "--force",
     .flags = CLI_OPT_FORCE,
     .help = "replace an existing OUT.json"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_dma_table = {
    .command = "dma",
    .help_cmd = "dma",
    .width = 26,
    .opts = dma_opts,
    .usage =
        "Usage: deapfit dma FILE [--reference-temperature C] [--prony-terms N|auto]\n"
        "                   [--overlap-shifts] [--json] [-o OUT.json [--force]]\n"
        "  FILE is a DMA frequency sweep: frequency (f [Hz]), storage and loss modulus (E_stor,\n"
        "  E_loss or G', G''; or one of them with tan delta) and temperature (T [C] or [K]) per\n"
        "  row, optionally a set column; units in brackets or a units row under the header.\n",
    .epilogue =
        "Shift factors: log10 aT, reduced frequency = aT f; WLF log10 aT = -C1 (T - Tref) /\n"
        "(C2 + T - Tref); Arrhenius log10 aT = Ea / (R ln 10) (1/T - 1/Tref). Intervals 95 %.\n"
        "The joint fit with time-domain tests (fit --dma) is not there yet.\n"
        "Exit codes: 0 ok, 2 usage, 3 unreadable or unusable file, 4 fit failed, 5 output,\n"
        "10 out of memory.\n"};

/* A number, or null when it is not finite (jansson has no NaN). */
static json_t *jnum(double v) { return isfinite(v) ? json_real(v) : json_null(); }

static json_t *estimate(double value, double se, const char *unit) {
  json_t *o = json_object();
  json_object_set_new(o, "value", jnum(value));
  if (isfinite(se)) {
    json_object_set_new(o, "stderr", jnum(se));
    json_t *ci = json_array();
    json_array_append_new(ci, jnum(value - 1.96 * se));
    json_array_append_new(ci, jnum(value + 1.96 * se));
    json_object_set_new(o, "unit", json_string(unit));
    json_object_set_new(o, "ci95", ci);
  } else {
    json_object_set_new(o, "unit", json_string(unit));
  }
  return o;
}

static json_t *temperature_json(const deap_dma_result *r) {
  json_t *t = json_object();
  json_object_set_new(t, "reference_C", jnum(r->reference_c));
  json_t *wlf = json_object();
  json_object_set_new(wlf, "type", json_string("WLF"));
  json_object_set_new(wlf, "C1", estimate(r->wlf_C1, r->wlf_C1_se, "-"));
  json_object_set_new(wlf, "C2", estimate(r->wlf_C2, r->wlf_C2_se, "K"));
  json_object_set_new(wlf, "rms_log10_aT", jnum(r->wlf_rms));
  json_object_set_new(t, "shift_function", wlf);
  json_t *arr = json_object();
  json_object_set_new(arr, "type", json_string("Arrhenius"));
  json_object_set_new(arr, "activation_energy",
                      estimate(r->arrhenius_Ea, r->arrhenius_Ea_se, "J/mol"));
  json_object_set_new(arr, "rms_log10_aT", jnum(r->arrhenius_rms));
  json_object_set_new(t, "arrhenius", arr);
  json_t *list = json_array();
  for (size_t i = 0; i < r->n_temps; ++i) {
    json_t *o = json_object();
    json_object_set_new(o, "temperature_C", jnum(r->temperature_c[i]));
    json_object_set_new(o, "log10_aT", jnum(r->log10_aT[i]));
    json_object_set_new(o, "log10_aT_stderr", jnum(r->log10_aT_se[i]));
    json_object_set_new(o, "overlap_log10_aT", jnum(r->overlap_log10_aT[i]));
    json_object_set_new(o, "points", json_integer((json_int_t)r->n_points[i]));
    json_array_append_new(list, o);
  }
  json_object_set_new(t, "shift_factors", list);
  return t;
}

static json_t *result_json(const deap_dma_sweep *s, const deap_dma_result *r) {
  json_t *root = json_object();
  json_object_set_new(root, "schema", json_string("deapfit.dma/1"));
  json_object_set_new(root, "deapfit_version", json_string(deap_version()));
  json_t *src = json_object();
  json_object_set_new(src, "path", json_string(s->path));
  json_object_set_new(src, "sha256", json_string(s->sha256));
  json_object_set_new(src, "notes", json_string(s->notes));
  json_object_set_new(root, "source", src);
  json_object_set_new(root, "modulus",
                      json_string(r->shear ? "shear (G', G'')" : "tensile (E', E'')"));
  json_object_set_new(root, "temperature", temperature_json(r));
  json_t *p = json_object();
  json_object_set_new(p, "E_inf", estimate(r->e_inf, r->e_inf_se, "Pa"));
  json_object_set_new(p, "E_0", estimate(r->e0, NAN, "Pa"));
  json_object_set_new(p, "g_inf", estimate(r->e_inf / r->e0, NAN, "-"));
  json_t *terms = json_array();
  for (int k = 0; k < r->n_terms; ++k) {
    json_t *o = json_object();
    json_object_set_new(o, "g", estimate(r->g[k], r->g_se[k], "-"));
    json_object_set_new(o, "tau", estimate(r->tau[k], r->tau_se[k], "s"));
    json_object_set_new(o, "E", estimate(r->e[k], r->e_se[k], "Pa"));
    json_object_set_new(o, "inside_window", json_boolean(!r->outside[k]));
    json_array_append_new(terms, o);
  }
  json_object_set_new(p, "terms", terms);
  json_t *win = json_array();
  json_array_append_new(win, jnum(r->omega_min));
  json_array_append_new(win, jnum(r->omega_max));
  json_object_set_new(p, "omega_window_rad_s", win);
  json_object_set_new(p, "selection", json_string(r->selection));
  json_object_set_new(root, "prony", p);
  json_t *e = json_object();
  json_object_set_new(e, "storage_rms", jnum(r->storage_rms_pct));
  json_object_set_new(e, "storage_max", jnum(r->storage_max_pct));
  json_object_set_new(e, "loss_rms", jnum(r->loss_rms_pct));
  json_object_set_new(e, "loss_max", jnum(r->loss_max_pct));
  json_object_set_new(root, "error_pct", e);
  json_object_set_new(root, "warnings", json_string(r->warnings));
  return root;
}

/* "value +- 1.96 se" scaled, or "value (no interval: singular)". */
static const char *pm(char *buf, size_t n, double value, double se, double scale) {
  if (isfinite(se)) snprintf(buf, n, "%.4g +- %.2g", value * scale, 1.96 * se * scale);
  else snprintf(buf, n, "%.4g (no interval: singular)", value * scale);
  return buf;
}

static void print_text(const deap_dma_sweep *s, const deap_dma_result *r) {
  const char *M = r->shear ? "G" : "E";
  printf("%s: %zu rows, %zu temperatures, %s', %s''%s%s\n", s->path, s->n, r->n_temps, M, M,
         s->notes[0] ? "; " : "", s->notes);
  printf("Reference temperature %.4g C. Shift factors log10 aT (reduced frequency = aT f), 95 %% "
         "interval:\n  %10s %6s %18s %10s %10s %10s\n",
         r->reference_c, "T [C]", "points", "log10 aT", "overlap", "WLF", "Arrhenius");
  for (size_t i = 0; i < r->n_temps; ++i)
    printf("  %10.4g %6zu %9.4f +- %-6.4f %10.4f %10.4f %10.4f\n", r->temperature_c[i],
           r->n_points[i], r->log10_aT[i], 1.96 * r->log10_aT_se[i], r->overlap_log10_aT[i],
           r->n_temps > 1 ? deap_dma_wlf(r, r->temperature_c[i]) : 0,
           r->n_temps > 1 ? deap_dma_arrhenius(r, r->temperature_c[i]) : 0);
  char c1[64], c2[64], ea[64];
  if (r->n_temps < 2) {
    printf("One temperature: no shifts, no WLF or Arrhenius.\n");
  } else {
    printf("WLF:       C1 = %s, C2 = %s K (Tref %.4g C); RMS %.3g decades, chi2/dof %.3g\n",
           pm(c1, sizeof c1, r->wlf_C1, r->wlf_C1_se, 1),
           pm(c2, sizeof c2, r->wlf_C2, r->wlf_C2_se, 1), r->reference_c, r->wlf_rms,
           r->wlf_chi2_dof);
    printf("Arrhenius: Ea = %s kJ/mol; RMS %.3g decades, chi2/dof %.3g: %s fits the shifts "
           "better\n",
           pm(ea, sizeof ea, r->arrhenius_Ea, r->arrhenius_Ea_se, 1e-3), r->arrhenius_rms,
           r->arrhenius_chi2_dof, r->wlf_rms <= r->arrhenius_rms ? "WLF" : "Arrhenius");
  }
  printf("Prony series at %.4g C (%d terms; master curve omega %.3g..%.3g rad/s):\n",
         r->reference_c, r->n_terms, r->omega_min, r->omega_max);
  printf("  %s_0 = %.6g MPa, %s_inf = %.6g MPa (g_inf = %.4g)\n", M, r->e0 / 1e6, M, r->e_inf / 1e6,
         r->e_inf / r->e0);
  printf("  %3s %22s %24s\n", "k", "g_k", "tau_k [s]");
  for (int k = 0; k < r->n_terms; ++k)
    printf("  %3d %10.4g +- %-9.2g %12.4g +- %-9.2g%s\n", k + 1, r->g[k], 1.96 * r->g_se[k],
           r->tau[k], 1.96 * r->tau_se[k], r->outside[k] ? " outside the window" : "");
  if (r->selection[0]) printf("  term count by AICc: %s\n", r->selection);
  printf(
      "Error over the master curve: %s' RMS %.3g %% (max %.3g %%), %s'' RMS %.3g %% (max %.3g %%)\n",
      M, r->storage_rms_pct, r->storage_max_pct, M, r->loss_rms_pct, r->loss_max_pct);
  if (r->warnings[0]) printf("Warnings: %s\n", r->warnings);
}

typedef struct dma_args {
  const char *path, *output;
  int json, force;
  deap_dma_options o;
} dma_args;

static int dma_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  dma_args *a = ctx;
  if (!o) {
    if (a->path)
      return cli_opt_error(&cli_dma_table, "unexpected argument '%s' (see deapfit help dma)",
                           v->text);
    a->path = v->text;
    return 0;
  }
  switch (o->id) {
  case CLI_ID_JSON: a->json = 1; break;
  case CLI_ID_FORCE: a->force = 1; break;
  case CLI_ID_OUTPUT: a->output = v->text; break;
  case D_OVERLAP: a->o.refine_shifts = 0; break;
  case D_REFERENCE: a->o.reference_c = v->number; break;
  case D_TERMS: a->o.prony_terms = v->count < 0 ? 0 : (int)v->count; break;
  default: break;
  }
  return 0;
}

int cli_dma_main(int argc, char **argv) {
  dma_args a = {.o = deap_dma_default_options()};
  const int prc = cli_opt_parse(&cli_dma_table, argc, argv, dma_opt, &a);
  if (prc) return prc == CLI_OPT_HELP_SHOWN ? CLI_OK : prc;
  if (!a.path) return cli_opt_error(&cli_dma_table, "give FILE (see deapfit help dma)");
  const char *path = a.path, *output = a.output;
  const int json = a.json, force = a.force;
  const deap_dma_options o = a.o;
  int code = CLI_OK;
  deap_error err;
  deap_dma_sweep *s = NULL;
  if (deap_dma_read(path, &s, &err)) {
    cli_print_error(&err);
    return CLI_EINPUT;
  }
  deap_dma_result *r = calloc(1, sizeof *r);
  if (!r) {
    deap_dma_sweep_free(s);
    return cli_out_of_memory();
  }
  int rc = deap_dma_fit(s, &o, r, &err);
  if (rc) {
    cli_print_error(&err);
    code = rc == DEAP_EDATA || rc == DEAP_EINVAL ? CLI_EINPUT : CLI_EFIT;
  }
  json_t *root = rc ? NULL : result_json(s, r);
  char *dumped =
      root ? json_dumps(root, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17))
           : NULL;
  char *text = dumped ? malloc(strlen(dumped) + 2) : NULL; /* with its final newline */
  if (text) strcat(strcpy(text, dumped), "\n");
  free(dumped);
  if (!rc && !text) code = cli_out_of_memory();
  if (text && output && deap_atomic_write_string(output, force, text, &err)) {
    cli_print_error(&err);
    code = CLI_EOUTPUT;
  }
  if (text && json) fputs(text, stdout);
  else if (text && !(output && !strcmp(output, "-"))) print_text(s, r); /* -o -: the JSON */
  free(text);
  json_decref(root);
  free(r);
  deap_dma_sweep_free(s);
  return code;
}
