/* `deapfit reference` (a reference from the replicate specimens of an approved batch) and the
 * `deapfit check --against REF.json` path (a batch against it). The work is in
 * src/check_reference.c and src/check_qa.c. */
#define _POSIX_C_SOURCE 200809L /* strdup */
#include "cli_qa.h"
#include "cli.h"

#include "deapfit/io.h"

#include <dirent.h>
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

enum { R_PRONY_TERMS = CLI_ID_LOCAL, R_MAX_ROWS };

static const cli_opt reference_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_GROUP, .group = cli_opts_input_files},
    {.type = CLI_OPT_GROUP, .group = cli_opts_reading},
    {.type = CLI_OPT_COUNT, .id = R_PRONY_TERMS, .name = "--prony-terms", .arg = "N|auto",
     .choices = "auto", .lo = 0, .hi = DEAP_MAX_PRONY, .def = "auto",
     .help = "Prony terms of the fit (default auto)"},
    {.type = CLI_OPT_COUNT, .id = R_MAX_ROWS, .name = "--max-rows", .arg = "N", .lo = 0, .hi = -1,
     .help = "downsample each file to about N rows in the fit, N = 0 (all\n"
             "rows, the default) or >= 4"},
    {.type = CLI_OPT_OUTPUT, .id = CLI_ID_OUTPUT, .name = "--output", .alias = "-o",
     .arg = "REF.json", .flags = CLI_OPT_NOREC, .help = "the reference file (deapfit.reference/1)"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force",
     .flags = CLI_OPT_NOREC | CLI_OPT_FORCE, .help = "replace an existing output file"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_reference_table = {
    .command = "reference", .help_cmd = "reference", .width = 21, .opts = reference_opts,
    .usage =
        "Usage: deapfit reference --tensile F... [--relax F...] -o REF.json [options]\n"
        "  Fits the approved batch's files together (as deapfit fit) and measures the\n"
        "  specimen-to-specimen scatter of the check's measures against that fit: the median\n"
        "  log ratio of measured to predicted nominal stress on every file's constant-rate\n"
        "  loading rows (stretch 1.1 to the smallest peak), and the relaxation ratio\n"
        "  P(hold start + T) / P(hold start) at T = 10, 100, 1000 s; pooled within-rate\n"
        "  standard deviation; with fewer than 3 specimens of a measure a 3 % scatter is\n"
        "  assumed, and said so. Writes a deapfit.reference/1 file with the model, the scatter,\n"
        "  the coverage (modes, rates, stretch range, hold levels and times), content hashes of\n"
        "  the parsed numbers and the command. Check a batch with\n"
        "  deapfit check --against REF.json --tensile F... [--relax F...].\n",
    .epilogue = "Exit: 0 written, 2 usage, 3 bad input, 4 fit failed, 5 output not written, 10 out of "
                "memory.\n"};

typedef struct ref_args {
  const char *out;
  int force;
  size_t n;
  const char **files;
  deap_read_options *ro;
  deap_fit_options fo;
  deap_read_options cur; /* the reading options of the files after it */
} ref_args;

static int ref_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  ref_args *a = ctx;
  if (!o)
    return cli_opt_error(&cli_reference_table, "unexpected argument '%s' (see deapfit help "
                                               "reference)", v->text);
  switch (o->id) {
  case CLI_ID_TENSILE:
  case CLI_ID_RELAX:
    a->cur.kind = o->id == CLI_ID_TENSILE ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION;
    a->ro[a->n] = a->cur;
    a->files[a->n++] = v->text;
    break;
  case CLI_ID_MODE: deap_mode_parse(v->text, &a->cur.mode); break;
  case CLI_ID_GAUGE_LENGTH: a->cur.gauge_length_m = v->number * 1e-3; break;
  case CLI_ID_AREA: a->cur.area_m2 = v->number * 1e-6; break;
  case CLI_ID_COLUMNS: a->cur.columns = v->text; break;
  case R_PRONY_TERMS: a->fo.prony_terms = v->count < 0 ? DEAP_PRONY_AUTO : (int)v->count; break;
  case R_MAX_ROWS:
    if (v->count && v->count < DEAP_MIN_ROWS_PER_FILE)
      return cli_opt_bad(&cli_reference_table, o, v->text, "0 (all rows) or a whole number >= 4");
    a->fo.max_rows_per_file = (size_t)v->count;
    break;
  case CLI_ID_OUTPUT: a->out = v->text; break;
  case CLI_ID_FORCE: a->force = 1; break;
  default: break;
  }
  return 0;
}

/* CLI_OK, 1 (help shown) or an exit code (printed). */
static int parse_ref(int argc, char **argv, ref_args *a) {
  a->cur = deap_read_default_options();
  const int rc = cli_opt_parse(&cli_reference_table, argc, argv, ref_opt, a);
  if (rc == CLI_OPT_HELP_SHOWN) return 1;
  if (rc) return rc;
  if (!a->n || !a->out)
    return cli_opt_error(&cli_reference_table, "give the batch's files (--tensile/--relax) and -o "
                                               "REF.json (see deapfit help reference)");
  return CLI_OK;
}

/* ["deapfit", "reference", ...] with the input files as absolute paths, no output options. */
static char *command_json(int argc, char **argv) {
  char *rest = cli_fit_arguments_json(argc, argv, 0);
  json_t *a = json_pack("[s,s]", "deapfit", "reference"), *r = rest ? json_loads(rest, 0, NULL) : NULL;
  free(rest);
  if (!a || !json_is_array(r)) return json_decref(a), json_decref(r), NULL;
  json_array_extend(a, r);
  json_decref(r);
  char *text = json_dumps(a, JSON_COMPACT);
  json_decref(a);
  return text;
}

static void print_scatter(FILE *o, const deap_reference *ref) {
  static const char *const name[DEAP_REF_N_MEASURES] = {"loading stress", "relaxation ratio"};
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) {
    const deap_ref_scatter *sc = &ref->scatter[m];
    if (!sc->n) {
      fprintf(o, "  %-17s no specimen (a batch's %s is not covered)\n", name[m], name[m]);
      continue;
    }
    fprintf(o, "  %-17s sd %.4f (about %.2f %%): %s\n", name[m], sc->sd, 100 * (exp(sc->sd) - 1), sc->how);
    for (size_t g = 0; g < sc->n_groups; g++)
      fprintf(o, "      rate %.4g /s: %zu specimen%s, mean %+.4f, sd %s%.4f\n", sc->group[g].rate_per_s,
              sc->group[g].n, sc->group[g].n == 1 ? "" : "s", sc->group[g].mean,
              isfinite(sc->group[g].sd) ? "" : "(one specimen) ", isfinite(sc->group[g].sd) ? sc->group[g].sd : 0);
  }
}

static void print_coverage(FILE *o, const deap_reference *ref) {
  fprintf(o, "Coverage (a batch outside it is not judged):\n  modes:");
  for (int m = 0; m < DEAP_N_MODES; m++)
    if (ref->modes_tested[m]) fprintf(o, " %s", deap_mode_get((deap_mode)m)->name);
  fprintf(o, "\n  loading rates %.3g-%.3g /s (+-%.0f %%), loading window stretch %.3g-%.3g\n",
          ref->loading_rate_min, ref->loading_rate_max, 100 * ref->options.rate_tol, ref->options.stretch_min,
          ref->loading_stretch_hi);
  if (isfinite(ref->relax_stretch_min))
    fprintf(o, "  relaxation holds at stretch %.3g-%.3g, judged to %.0f s of hold\n", ref->relax_stretch_min,
            ref->relax_stretch_max, ref->relax_hold_min_s);
}

int cli_reference_main(int argc, char **argv) {
  ref_args a = {.fo = deap_fit_default_options()};
  a.fo.prediction_error = 0; /* the reference's scatter comes from its own specimens */
  a.files = calloc((size_t)argc + 1, sizeof *a.files);
  a.ro = calloc((size_t)argc + 1, sizeof *a.ro);
  deap_record **recs = calloc((size_t)argc + 1, sizeof *recs);
  deap_reference *ref = malloc(sizeof *ref);
  deap_params *p = deap_params_alloc();
  deap_error err;
  deap_error_clear(&err);
  int rc = a.files && a.ro && recs && ref && p ? parse_ref(argc, argv, &a) : cli_out_of_memory();
  if (rc == 1) rc = CLI_OK; /* help shown */
  else if (rc) {
    /* printed */
  } else {
    deap_record **curves = NULL; /* one per curve: a file keyed by an id column holds several */
    size_t n_curves = 0;
    for (size_t f = 0; !rc && f < a.n; f++)
      if (cli_append_set(a.files[f], &a.ro[f], 0, &curves, &n_curves, &err))
        cli_print_error(&err), rc = CLI_EINPUT;
    free(recs); /* still empty: the curves replace it */
    recs = curves;
    a.n = n_curves;
    if (!rc && deap_fit((const deap_record *const *)recs, a.n, &a.fo, p, &err))
      cli_print_error(&err), rc = CLI_EFIT;
    if (!rc && deap_reference_build(deap_params_material(p), (const deap_record *const *)recs, a.n, NULL, ref, &err))
      cli_print_error(&err), rc = CLI_EINPUT;
    char *cmd = rc ? NULL : command_json(argc, argv);
    char *model = rc ? NULL : cli_params_json_with_arguments(p, cmd, NULL);
    char *text = model ? deap_reference_to_json(ref, model, cmd) : NULL;
    if (!rc && !text) rc = cli_out_of_memory();
    if (!rc && deap_atomic_write_string(a.out, a.force, text, &err)) cli_print_error(&err), rc = CLI_EOUTPUT;
    if (!rc) {
      printf("Reference from %zu specimens, model fitted to all of them (C10 %.4g kPa, %d Prony terms)\n",
             ref->n_specimens, ref->material.C10 / 1e3, ref->material.n_prony);
      printf("Specimen scatter of the check's measures (natural log of measured / predicted stress):\n");
      print_scatter(stdout, ref);
      print_coverage(stdout, ref);
      const double z[2] = {ref->options.z_warn, ref->options.z_fail};
      if (ref->scatter[DEAP_MEASURE_LOADING].n) {
        printf("Detection limit (smallest uniform stress change flagged, WARN / FAIL):\n");
        for (size_t n = 1; n <= 5; n++)
          printf("  batch of %zu: %.2f %% / %.2f %%\n", n,
                 100 * deap_reference_detection_limit(ref, DEAP_MEASURE_LOADING, n, z[0]),
                 100 * deap_reference_detection_limit(ref, DEAP_MEASURE_LOADING, n, z[1]));
      }
      printf("Reference written: %s\n", a.out);
    }
    free(cmd);
    free(model);
    free(text);
  }
  for (size_t f = 0; recs && f < a.n; f++) deap_record_free(recs[f]);
  free(recs);
  free(a.files);
  free(a.ro);
  free(ref);
  deap_params_free(p);
  return rc;
}

int cli_qa_is_reference(const char *path) {
  json_t *root = path ? json_load_file(path, 0, NULL) : NULL;
  const char *s = json_string_value(json_object_get(root, "schema"));
  const int yes = s && !strcmp(s, "deapfit.reference/1");
  json_decref(root);
  return yes;
}

static void print_qa(FILE *o, const deap_qa_report *rep, const char *label) {
  fprintf(o, "Check against the reference %s: %s%s\n", label, deap_verdict_name(rep->verdict),
          rep->covered_any ? "" : " (nothing covered: no criterion judged)");
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) {
    const deap_qa_criterion *c = &rep->crit[m];
    if (!c->covered) {
      fprintf(o, "  %-11s %-17s %s\n", "not covered", c->name, c->detail);
      continue;
    }
    fprintf(o, "  %-11s %-17s %s; |mean| WARN above %.4f, FAIL above %.4f\n", deap_verdict_name(c->verdict),
            c->name, c->detail, c->warn, c->fail);
    fprintf(o, "      thresholds: %s\n", c->source);
    if (isfinite(c->detect_fail))
      fprintf(o, "      detection limit for this batch: a uniform stress change of %.2f %% WARNs, "
              "%.2f %% FAILs\n", 100 * c->detect_warn, 100 * c->detect_fail);
    else
      fprintf(o, "      (a uniform stress change leaves this measure unchanged)\n");
  }
  fprintf(o, "  specimens (loading, ratio: ln of measured / predicted):\n");
  for (size_t i = 0; i < rep->n_specimens; i++) {
    const deap_ref_specimen *s = &rep->specimen[i];
    fprintf(o, "    %-22s rate %.3g /s, peak %.3g, loading %+.4f, ratio %+.4f%s%s\n", s->label, s->rate_per_s,
            s->stretch_peak, s->measure[DEAP_MEASURE_LOADING], s->measure[DEAP_MEASURE_RATIO],
            s->note[0] ? "; " : "", s->note);
  }
}

int cli_qa_check(const char *ref_path, const deap_record *const *recs, size_t n, int json) {
  deap_reference *ref = malloc(sizeof *ref);
  deap_qa_report *rep = malloc(sizeof *rep);
  deap_error err;
  deap_error_clear(&err);
  int rc = ref && rep ? 0 : CLI_EINPUT;
  if (!rc && (deap_reference_read(ref_path, ref, &err) || deap_check_against(ref, recs, n, rep, &err)))
    cli_print_error(&err), rc = CLI_EINPUT;
  if (!rc && json) {
    char *t = deap_qa_report_to_json(rep, ref_path);
    if (t) puts(t);
    free(t);
  } else if (!rc) {
    print_qa(stdout, rep, ref_path);
  }
  if (!rc) rc = rep->verdict == DEAP_FAIL ? CLI_QA_FAIL : rep->verdict == DEAP_WARN ? CLI_QA_WARN : CLI_OK;
  free(ref);
  free(rep);
  return rc;
}

/* ---------------------------------------------------------------------------------------------
 * check --history DIR|LIST --against REF.json */

#define MAX_BATCH_FILES DEAP_REF_MAX_SPECIMENS

static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

static int is_dir(const char *p) {
  struct stat st;
  return stat(p, &st) == 0 && S_ISDIR(st.st_mode);
}

/* Entries of dir (subdirectories when dirs, else *.csv files), full paths, sorted by name. */
static size_t list_dir(const char *dir, int dirs, char **out, size_t max) {
  DIR *d = opendir(dir);
  size_t n = 0;
  if (!d) return 0;
  struct dirent *e;
  while ((e = readdir(d)) && n < max) {
    if (e->d_name[0] == '.') continue;
    const size_t len = strlen(e->d_name);
    char *path = malloc(strlen(dir) + len + 2);
    if (!path) break;
    sprintf(path, "%s/%s", dir, e->d_name);
    const int ok = dirs ? is_dir(path) : len > 4 && !strcmp(e->d_name + len - 4, ".csv") && !is_dir(path);
    if (ok) out[n++] = path;
    else free(path);
  }
  closedir(d);
  qsort(out, n, sizeof *out, cmp_str);
  return n;
}

/* LIST: one batch directory per line (blank lines and '#' comments skipped). */
static size_t read_list(const char *path, char **out, size_t max) {
  FILE *f = fopen(path, "r");
  char line[4096];
  size_t n = 0;
  while (f && n < max && fgets(line, sizeof line, f)) {
    line[strcspn(line, "\r\n")] = '\0';
    if (line[0] && line[0] != '#') out[n++] = strdup(line);
  }
  if (f) fclose(f);
  return n;
}

/* A batch directory's CSV files, each read as a relaxation test if it passes the relaxation
 * checks (a ramp and a steady hold), else as a tensile test. */
static int read_batch(const char *dir, const deap_read_options *ro, double rate, deap_record **recs, size_t *n) {
  char *files[MAX_BATCH_FILES];
  const size_t k = list_dir(dir, 0, files, MAX_BATCH_FILES);
  int rc = k ? CLI_OK : CLI_EINPUT;
  if (!k) fprintf(stderr, "deapfit: check --history: %s: no .csv file\n", dir);
  *n = 0;
  for (size_t i = 0; i < k; i++) {
    deap_read_options o = *ro;
    deap_error err;
    o.kind = DEAP_TEST_RELAXATION;
    if (!rc && *n >= MAX_BATCH_FILES) {
      fprintf(stderr, "deapfit: check --history: %s: more than %d curves in one batch\n", dir,
              MAX_BATCH_FILES);
      rc = CLI_EINPUT;
    }
    if (!rc && !deap_record_read(files[i], &o, &recs[*n], &err)) {
      (*n)++;
    } else if (!rc) { /* a tensile test, or several curves keyed by an id column */
      deap_record **set = NULL;
      size_t n_set = 0;
      o.kind = DEAP_TEST_TENSILE;
      if (cli_read_set(files[i], &o, rate, &set, &n_set, &err)) {
        cli_print_error(&err), rc = CLI_EINPUT;
      } else if (*n + n_set > MAX_BATCH_FILES) {
        fprintf(stderr, "deapfit: check --history: %s: more than %d curves in one batch\n", dir,
                MAX_BATCH_FILES);
        deap_record_set_free(set, n_set);
        rc = CLI_EINPUT;
      } else {
        for (size_t j = 0; j < n_set; j++) recs[(*n)++] = set[j];
        free(set);
      }
    }
    free(files[i]);
  }
  return rc;
}

static const char *base_name(const char *p) {
  const char *s = strrchr(p, '/');
  return s && s[1] ? s + 1 : p;
}

static void print_history(const deap_history *h, char *const *names) {
  static const char *const name[DEAP_REF_N_MEASURES] = {"loading stress", "relaxation ratio"};
  printf("Control chart against the reference (individual points beyond the FAIL limit; EWMA lambda %g, "
         "drift beyond %g of its standard deviations):\n", h->options.lambda, h->options.limit);
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) {
    printf("  %s (ln measured / predicted, batch mean against the reference):\n", name[m]);
    for (size_t i = 0; i < h->n; i++) {
      const deap_history_point *p = &h->pt[i][m];
      if (!p->covered) {
        printf("    %-24s not covered\n", base_name(names[i]));
        continue;
      }
      printf("    %-24s %+8.4f (limit %.4f)  EWMA %+8.4f (limit %.4f)%s%s\n", base_name(names[i]), p->mean,
             p->point_limit, p->ewma, p->ewma_limit, p->flag_point ? "  OUT OF LIMIT" : "",
             p->flag_drift ? "  DRIFT" : "");
    }
    if (h->first_flag[m]) printf("    first flag: batch %s\n", base_name(names[h->first_flag[m] - 1]));
    else printf("    no flag\n");
  }
}

static char *history_json(const deap_history *h, char *const *names, const char *ref) {
  static const char *const key[DEAP_REF_N_MEASURES] = {"loading", "ratio"};
  json_t *root = json_object(), *ms = json_object();
  json_object_set_new(root, "schema", json_string("deapfit.qa-history/1"));
  json_object_set_new(root, "reference", json_string(ref));
  json_object_set_new(root, "ewma", json_pack("{s:f,s:f}", "lambda", h->options.lambda, "limit", h->options.limit));
  int any = 0;
  for (int m = 0; m < DEAP_REF_N_MEASURES; m++) {
    json_t *pts = json_array();
    for (size_t i = 0; i < h->n; i++) {
      const deap_history_point *p = &h->pt[i][m];
      json_t *o = json_pack("{s:s,s:b}", "batch", base_name(names[i]), "covered", p->covered);
      if (p->covered) {
        json_object_set_new(o, "mean", json_real(p->mean));
        json_object_set_new(o, "point_limit", json_real(p->point_limit));
        json_object_set_new(o, "ewma", json_real(p->ewma));
        json_object_set_new(o, "ewma_limit", json_real(p->ewma_limit));
        json_object_set_new(o, "out_of_limit", json_boolean(p->flag_point));
        json_object_set_new(o, "drift", json_boolean(p->flag_drift));
      }
      json_array_append_new(pts, o);
    }
    any |= h->first_flag[m] != 0;
    json_object_set_new(ms, key[m], json_pack("{s:o,s:o}", "points", pts, "first_flag",
                                              h->first_flag[m] ? json_string(base_name(names[h->first_flag[m] - 1])) : json_null()));
  }
  json_object_set_new(root, "measures", ms);
  json_object_set_new(root, "flagged", json_boolean(any));
  char *t = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(8));
  json_decref(root);
  return t;
}

int cli_qa_history(const char *spec, const char *ref_path, const deap_read_options *ro, double rate, int json,
                   const char *plot_dir, int force) {
  char *names[DEAP_HISTORY_MAX];
  const size_t nb = is_dir(spec) ? list_dir(spec, 1, names, DEAP_HISTORY_MAX) : read_list(spec, names, DEAP_HISTORY_MAX);
  deap_reference *ref = malloc(sizeof *ref);
  deap_qa_report **reps = calloc(nb ? nb : 1, sizeof *reps);
  deap_history *h = malloc(sizeof *h);
  deap_error err;
  deap_error_clear(&err);
  int rc = ref && reps && h ? CLI_OK : CLI_EINPUT;
  if (!nb) fprintf(stderr, "deapfit: check --history: %s: no batch directory\n", spec), rc = CLI_EINPUT;
  if (!rc && deap_reference_read(ref_path, ref, &err)) cli_print_error(&err), rc = CLI_EINPUT;
  for (size_t b = 0; !rc && b < nb; b++) {
    deap_record *recs[MAX_BATCH_FILES];
    size_t n = 0;
    reps[b] = malloc(sizeof *reps[b]);
    rc = reps[b] ? read_batch(names[b], ro, rate, recs, &n) : CLI_EINPUT;
    if (!rc && deap_check_against(ref, (const deap_record *const *)recs, n, reps[b], &err)) {
      fprintf(stderr, "deapfit: check --history: batch %s:\n", names[b]);
      cli_print_error(&err);
      rc = CLI_EINPUT;
    }
    for (size_t i = 0; i < n; i++) deap_record_free(recs[i]);
  }
  if (!rc && deap_qa_history(ref, (const deap_qa_report *const *)reps, nb, NULL, h, &err))
    cli_print_error(&err), rc = CLI_EINPUT;
  if (!rc) {
    if (json) {
      char *t = history_json(h, names, ref_path);
      if (t) puts(t);
      free(t);
    } else {
      print_history(h, names);
    }
    for (int m = 0; m < DEAP_REF_N_MEASURES; m++)
      if (h->first_flag[m]) rc = CLI_QA_FAIL;
    if (plot_dir) {
      const int prc = cli_plot_history(plot_dir, force, h, names);
      if (prc) rc = prc; /* a figure not written is an output error, above the chart's verdict */
    }
  }
  for (size_t b = 0; b < nb; b++) free(reps ? reps[b] : NULL), free(names[b]);
  free(reps);
  free(ref);
  free(h);
  return rc;
}
