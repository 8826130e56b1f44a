/* `deapfit check`: argv, the bundled literature sets, printing. The work is in src/check.c. */
#define _POSIX_C_SOURCE 200809L /* strdup */
#include "cli_check.h"
#include "cli.h"
#include "cli_qa.h"

#include <dirent.h>
#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <sys/stat.h>


enum {
  K_AGAINST = CLI_ID_LOCAL,
  K_LIST,
  K_Z_WARN,
  K_Z_FAIL,
  K_TOLERANCE,
  K_RMS_WARN,
  K_RMS_FAIL,
  K_STRETCH_MAX,
  K_SCENE,
  K_HISTORY
};

static const cli_opt check_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_STRING, .id = K_AGAINST, .name = "--against", .arg = "NAME|FILE",
     .help = "a set of datasets/literature (" DEAP_LITERATURE_DIR ") or a parameter\n"
             "file, compared inside the set's \"valid_for\" range only; or a\n"
             "reference of deapfit reference (REF.json): the batch's files against\n"
             "the specimen scatter it measured, inside its coverage only; or\n"
             "hossain2012-curves: the batch's loading stress against published\n"
             "curves, band from their spread (exit 0/8/9, 0 if not covered). Without\n"
             "--against: every bundled set as context, no verdict"},
    {.type = CLI_OPT_DIR, .id = K_HISTORY, .name = "--history", .arg = "DIR|LIST",
     .help = "with --against REF.json: a control chart of batches (DIR's\n"
             "subdirectories in name order, or LIST's directories, one a line):\n"
             "points beyond the FAIL limit and an EWMA (lambda 0.2, 3 sd)\n"
             "flagged; exit 0 no flag, 9 a flag"},
    {.type = CLI_OPT_DIR, .id = CLI_ID_PLOT, .name = "--plot", .arg = "DIR",
     .help = "with --history: a control chart per measure (PNG, SVG) and\n"
             "DIR/index.html (replaced only with --force)"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force", .flags = CLI_OPT_FORCE,
     .help = "replace the figures of --plot"},
    {.type = CLI_OPT_FLAG, .id = K_LIST, .name = "--list", .help = "list the bundled sets"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_JSON, .name = "--json", .help = "the report as JSON"},
    {.type = CLI_OPT_NONNEG, .id = K_Z_WARN, .name = "--z-warn", .arg = "Z", .def = "2",
     .left = "--z-warn Z, --z-fail Z", .help = "model form: band multiples for WARN / FAIL (2, 3)"},
    {.type = CLI_OPT_NONNEG, .id = K_Z_FAIL, .name = "--z-fail", .arg = "Z", .def = "3",
     .flags = CLI_OPT_SHOWN_ABOVE, .help = "(above)"},
    {.type = CLI_OPT_NONNEG, .id = K_TOLERANCE, .name = "--tolerance", .arg = "REL", .def = "0.10",
     .help = "model tolerance added to every band (0.10 = 10% of the reference)"},
    {.type = CLI_OPT_NONNEG, .id = K_RMS_WARN, .name = "--rms-warn", .arg = "R", .def = "0.15",
     .left = "--rms-warn R, --rms-fail R", .example = "0.1",
     .help = "QA form: relative RMS for WARN / FAIL (0.15, 0.30)"},
    {.type = CLI_OPT_NONNEG, .id = K_RMS_FAIL, .name = "--rms-fail", .arg = "R", .def = "0.30",
     .flags = CLI_OPT_SHOWN_ABOVE, .help = "(above)"},
    {.type = CLI_OPT_NONNEG, .id = K_STRETCH_MAX, .name = "--stretch-max", .arg = "L",
     .example = "2", .help = "curves up to stretch L > 1 (default: the batch's tested range)"},
    {.type = CLI_OPT_INPUT, .id = K_SCENE, .name = "--scene", .arg = "S.json",
     .help = "scene of the energy criterion (default: the paper's design scene)"},
    {.type = CLI_OPT_GROUP, .group = cli_opts_input_files},
    {.type = CLI_OPT_GROUP, .group = cli_opts_reading},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_check_table = {
    .command = "check", .help_cmd = "check", .width = 21, .opts = check_opts,
    .usage =
        "Usage: deapfit check PARAMS.json [--against NAME|FILE] [options]\n"
        "       deapfit check --tensile F... [--relax F...] [--stretch-rate R] [--against ...]\n"
        "  Model form: the batch's stress curves (uniaxial, equibiaxial, instantaneous) over its\n"
        "  tested stretch range, its relaxation function and the default scene's energy against\n"
        "  the reference, each relative to the combined uncertainty band.\n"
        "  QA form: the reference model's prediction of the measured tests (relative RMS).\n",
    .epilogue = "Exit: 0 PASS (or context only), 8 WARN, 9 FAIL; 2 usage, 3 bad input, 10 out of memory.\n"};

/* The bundled sets: $DEAPFIT_LITERATURE_DIR, else the source tree's datasets/literature (a build
 * tree), else PREFIX/share/deapfit/literature beside an installed binary (PREFIX/bin/deapfit). */
static const char *lit_dir(void) {
  static char installed[4096];
  const char *e = getenv("DEAPFIT_LITERATURE_DIR");
  if (e && *e) return e;
  struct stat st;
  if (stat(DEAP_LITERATURE_DIR, &st) == 0 && S_ISDIR(st.st_mode)) return DEAP_LITERATURE_DIR;
  ssize_t n = readlink("/proc/self/exe", installed, sizeof installed - 64);
  if (n > 0) {
    installed[n] = '\0';
    char *slash = strrchr(installed, '/');
    if (slash) {
      *slash = '\0';
      strcat(installed, "/../share/deapfit/literature");
      return installed;
    }
  }
  return DEAP_LITERATURE_DIR;
}

typedef char set_name[64]; /* a set's file stem */

/* Nonzero when path is JSON stating a "schema" other than deapfit.params/N. */
static int other_schema(const char *path) {
  json_t *root = json_load_file(path, 0, NULL);
  const char *schema = json_string_value(json_object_get(root, "schema"));
  const int other = schema && strncmp(schema, "deapfit.params/", 15) != 0;
  json_decref(root);
  return other;
}

/* Bundled parameter sets (schema deapfit.params/1), names = file stems, sorted. */
static size_t list_sets(set_name **out) {
  DIR *d = opendir(lit_dir());
  size_t n = 0, cap = 0;
  set_name *names = NULL;
  *out = NULL;
  if (!d) return 0;
  struct dirent *e;
  while ((e = readdir(d))) {
    const size_t len = strlen(e->d_name);
    if (len < 6 || strcmp(e->d_name + len - 5, ".json")) continue;
    if (len >= sizeof names[0]) {
      fprintf(stderr, "deapfit: check: warning: literature set skipped: %s/%s: a name of %zu "
                      "characters (at most %zu)\n", lit_dir(), e->d_name, len - 5, sizeof names[0] - 6);
      continue;
    }
    if (n == cap) {
      set_name *more = realloc(names, (cap = cap ? 2 * cap : 16) * sizeof *names);
      if (!more) {
        fprintf(stderr, "deapfit: check: warning: out of memory listing the literature sets: "
                        "the rest of %s not read\n", lit_dir());
        break;
      }
      names = more;
    }
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", lit_dir(), e->d_name);
    deap_params *p = malloc(sizeof *p);
    deap_error err;
    deap_error_clear(&err);
    /* a FIFO or device is not opened (nobody may write to it: the open would block); a file of
     * another deapfit schema (the electrical literature values) is not a set, said nothing of */
    if (!deap_input_regular(path, "parameter file", &err) && other_schema(path)) {
      /* not a parameter set */
    } else if (err.message[0] || (p && deap_params_read(path, p, &err))) {
      char buf[2048];
      fprintf(stderr, "deapfit: check: warning: literature set skipped: %s\n",
              deap_error_format(&err, buf, sizeof buf));
    } else if (p) {
      memcpy(names[n], e->d_name, len - 5);
      names[n++][len - 5] = '\0';
    }
    free(p);
  }
  closedir(d);
  if (n) qsort(names, n, sizeof names[0], (int (*)(const void *, const void *))strcmp);
  *out = names;
  return n;
}

static int load_dist(const char *path, deap_param_dist *d) {
  deap_error err;
  deap_error_clear(&err);
  const int rc = deap_uq_dist_read(path, d, &err);
  if (rc) cli_print_error(&err);
  return rc ? -1 : 0;
}

/* NAME (bundled) or FILE into d; the name into label, the file's path into path. */
static void ref_path(const char *spec, char *path, size_t np) {
  if (strchr(spec, '/') || strstr(spec, ".json")) snprintf(path, np, "%s", spec);
  else snprintf(path, np, "%s/%s.json", lit_dir(), spec);
}

/* Nonzero (printed) when the --against spec names something that exists but is not a regular
 * file (a FIFO nobody writes to would block the reader forever). */
static int against_special(const char *spec) {
  char path[1024];
  struct stat st;
  ref_path(spec, path, sizeof path);
  if (stat(path, &st) != 0 || S_ISREG(st.st_mode)) return 0;
  deap_error err;
  deap_error_clear(&err);
  deap_input_regular(path, "parameter file or reference", &err);
  cli_print_error(&err);
  return 1;
}

static int load_ref(const char *spec, deap_param_dist *d, char *label, size_t n, char *path, size_t np) {
  ref_path(spec, path, np);
  snprintf(label, n, "%s", spec);
  if (against_special(spec)) return -1;
  return load_dist(path, d);
}

/* The "inputs[].sha256" of a parameter file into in (appended; at most 32). */
static void file_inputs(const char *path, cli_batch_inputs *in) {
  json_t *root = json_load_file(path, 0, NULL), *a = json_object_get(root, "inputs");
  for (size_t i = 0; json_is_array(a) && i < json_array_size(a) && in->n < 32; i++) {
    const char *h = json_string_value(json_object_get(json_array_get(a, i), "sha256"));
    if (h && strlen(h) == 64) memcpy(in->sha256[in->n++], h, 65);
  }
  json_decref(root);
}

/* How many of set's inputs are among the batch's. */
static size_t shared_inputs(const char *set_path, const cli_batch_inputs *batch) {
  cli_batch_inputs ref = {.n = 0};
  if (!batch || !batch->n) return 0;
  file_inputs(set_path, &ref);
  size_t k = 0;
  for (size_t i = 0; i < ref.n; i++)
    for (size_t j = 0; j < batch->n; j++)
      if (!strcmp(ref.sha256[i], batch->sha256[j])) {
        k++;
        break;
      }
  return k;
}

typedef int (*check_fn)(const deap_param_dist *ref, const void *ctx, const deap_check_options *opt,
                        deap_check_report *rep, deap_error *err);

/* A set's "valid_for" {"modes": [...], "stretch_max": L} into opt (ref_modes, ref_stretch_max).
 * Returns 0, or 1 when the set states no stretch range (stretch_max null: not compared). A file
 * without "valid_for" (a user's own parameter file) is not restricted. */
static int apply_valid_for(const char *path, deap_check_options *opt) {
  json_t *root = json_load_file(path, 0, NULL), *v = json_object_get(root, "valid_for");
  int rc = 0;
  if (json_is_object(v)) {
    const json_t *modes = json_object_get(v, "modes"), *lmax = json_object_get(v, "stretch_max");
    opt->ref_modes = 0;
    for (size_t i = 0; i < json_array_size(modes); i++) {
      deap_mode m;
      const char *t = json_string_value(json_array_get(modes, i));
      if (t && !deap_mode_parse(t, &m)) opt->ref_modes |= 1u << m;
    }
    if (!json_is_number(lmax) || !opt->ref_modes) rc = 1;
    else opt->ref_stretch_max = json_number_value(lmax);
  }
  json_decref(root);
  return rc;
}

/* Run fn against spec (a bundled set's NAME or a FILE), inside the set's valid range. */
static int run_against(const char *spec, check_fn fn, const void *ctx, const deap_check_options *base,
                       deap_check_report *rep, char *label, size_t n) {
  deap_param_dist *d = malloc(sizeof *d);
  deap_check_options o = *base;
  char path[1024];
  deap_error err;
  int rc = d ? load_ref(spec, d, label, n, path, sizeof path) : -1;
  if (!rc && apply_valid_for(path, &o)) {
    fprintf(stderr, "deapfit: check: %s states no tests or stretch range it is valid for "
                    "(\"valid_for\"): not compared\n", spec);
    rc = -1;
  }
  if (!rc && fn(d, ctx, &o, rep, &err)) cli_print_error(&err), rc = -1;
  if (!rc && o.ref_stretch_max > 1) {
    const size_t len = strlen(label);
    snprintf(label + len, n - len, " (valid to stretch %.3g)", o.ref_stretch_max);
  }
  free(d);
  return rc;
}

static void print_report(FILE *o, const deap_check_report *r, const char *label, int context);

/* Without --against: each bundled set as context, no verdict; sets fitted to the batch's own
 * inputs, sets stating no valid range and sets the batch cannot be compared with are listed as
 * not compared. Text on out (may be NULL), JSON {"schema": "deapfit.check-context/1",
 * "context": [...]} into *json_out (may be NULL). Returns 0, or -1 without any bundled set. */
static int literature_context(const cli_batch_inputs *inputs, check_fn fn, const void *ctx,
                              const deap_check_options *base, FILE *out, char **json_out) {
  set_name *names;
  const size_t k = list_sets(&names);
  deap_param_dist *d = malloc(sizeof *d);
  deap_check_report *rep = malloc(sizeof *rep);
  json_t *arr = json_array();
  if (!k || !d || !rep) {
    if (!k) fprintf(stderr, "deapfit: check: no bundled literature set in %s\n", lit_dir());
    free(d), free(rep), free(names), json_decref(arr);
    return -1;
  }
  if (out)
    fprintf(out, "Literature context (not a verdict: each bundled VHB 4910 set inside the range it "
                 "is valid for; judge a batch with --against REF.json from deapfit reference, or "
                 "--against NAME):\n");
  for (size_t i = 0; i < k; i++) {
    char path[1024], label[512], why[160] = "";
    deap_check_options o = *base;
    deap_error err;
    snprintf(path, sizeof path, "%s/%s.json", lit_dir(), names[i]);
    const size_t shared = shared_inputs(path, inputs);
    if (shared) snprintf(why, sizeof why, "fitted to %zu of this batch's input files", shared);
    else if (apply_valid_for(path, &o)) snprintf(why, sizeof why, "states no tests or stretch range it is valid for");
    else if (load_ref(names[i], d, label, sizeof label, path, sizeof path)) snprintf(why, sizeof why, "unreadable");
    else if (fn(d, ctx, &o, rep, &err)) snprintf(why, sizeof why, "%.150s", err.message);
    json_t *j = json_object();
    json_object_set_new(j, "set", json_string(names[i]));
    if (why[0]) {
      if (out) fprintf(out, "  %s: not compared (%s)\n", names[i], why);
      json_object_set_new(j, "not_compared", json_string(why));
    } else {
      if (o.ref_stretch_max > 1) {
        const size_t len = strlen(label);
        snprintf(label + len, sizeof label - len, " (valid to stretch %.3g)", o.ref_stretch_max);
      }
      if (out) print_report(out, rep, label, 1);
      char *t = deap_check_report_to_json(rep, names[i]);
      json_t *r = t ? json_loads(t, 0, NULL) : NULL;
      free(t);
      if (r) json_object_del(r, "verdict"); /* context, not a verdict */
      json_object_set_new(j, "report", r ? r : json_null());
    }
    json_array_append_new(arr, j);
  }
  if (json_out) {
    json_t *root = json_pack("{s:s,s:s,s:o}", "schema", "deapfit.check-context/1", "note",
                             "literature context, not a verdict: per-criterion PASS/WARN/FAIL "
                             "describe the distance to each set", "context", arr);
    *json_out = root ? json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(8)) : NULL;
    json_decref(root);
  } else {
    json_decref(arr);
  }
  free(names);
  free(d);
  free(rep);
  return 0;
}

typedef struct model_ctx {
  const deap_param_dist *batch;
} model_ctx;

static int model_fn(const deap_param_dist *ref, const void *ctx, const deap_check_options *opt,
                    deap_check_report *rep, deap_error *err) {
  const model_ctx *c = ctx;
  return deap_check_models(c->batch, ref, opt, rep, err);
}

typedef struct qa_ctx {
  const deap_record *const *recs;
  size_t n;
} qa_ctx;

static int qa_fn(const deap_param_dist *ref, const void *ctx, const deap_check_options *opt,
                 deap_check_report *rep, deap_error *err) {
  const qa_ctx *c = ctx;
  return deap_check_records(ref, c->recs, c->n, opt, rep, err);
}

/* context: a literature set as context, the criteria's distances without an overall verdict. */
static void print_report(FILE *o, const deap_check_report *r, const char *label, int context) {
  if (context) fprintf(o, "Context: %s\n", label);
  else fprintf(o, "Check against %s: %s\n", label, deap_verdict_name(r->verdict));
  for (size_t i = 0; i < r->n_criteria; i++) {
    const deap_check_criterion *c = &r->crit[i];
    fprintf(o, "  %-4s %-28s %8.3g (warn > %g, fail > %g)  %s\n", deap_verdict_name(c->verdict),
            c->name, c->metric, c->warn, c->fail, c->detail);
  }
  if (r->n_params) {
    fprintf(o, "  parameters (shown, not deciding; they are correlated):\n");
    for (size_t i = 0; i < r->n_params; i++) {
      const deap_check_param *p = &r->param[i];
      const double s = i < DEAP_YEOH_N ? 1e3 : 1;
      /* a constant the fit flagged (not identifiable, on a bound) is never shown as a number */
      if (p->batch_flagged) fprintf(o, "    %-6s batch %-22s", p->name, "not identified");
      else {
        fprintf(o, "    %-6s batch %10.4g", p->name, p->batch / s);
        if (isfinite(p->batch_sd) && p->batch_sd > 0) fprintf(o, " +- %-8.3g", p->batch_sd / s);
        else fprintf(o, "            ");
      }
      if (p->ref_flagged) fprintf(o, "  reference %s", "not identified");
      else {
        fprintf(o, "  reference %10.4g", p->ref / s);
        if (isfinite(p->ref_sd) && p->ref_sd > 0) fprintf(o, " +- %.3g", p->ref_sd / s);
      }
      fprintf(o, "%s\n", i < DEAP_YEOH_N ? " kPa" : "");
    }
  }
}

int cli_check_nearest(const deap_param_dist *batch, const cli_batch_inputs *inputs,
                      const deap_scene *scene, FILE *out, char **json_out) {
  deap_check_options o = deap_check_default_options();
  o.scene = scene;
  model_ctx c = {.batch = batch};
  if (out) fprintf(out, "\n");
  return literature_context(inputs, model_fn, &c, &o, out, json_out);
}

/* The context of the check's command (text, or JSON on stdout). */
static int context(const cli_batch_inputs *in, check_fn fn, const void *ctx, const deap_check_options *o,
                   int json) {
  char *text = NULL;
  if (literature_context(in, fn, ctx, o, json ? NULL : stdout, json ? &text : NULL)) return CLI_EINPUT;
  if (text) puts(text);
  free(text);
  return CLI_OK;
}

/* A copy of rec with time = cumulative |d stretch| / rate (a constant-rate test). */
typedef struct check_args {
  const char *params, *against, *scene, *history, *plot_dir;
  int force;
  int json, list;
  double rate;
  deap_check_options opt;
  deap_read_options ro;
} check_args;

typedef struct check_parse {
  check_args *a;
  const char **files;
  deap_test_kind *kinds;
  deap_mode *modes;
  size_t *n_files;
  deap_mode mode; /* of the files after the last --mode */
} check_parse;

static int check_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  check_parse *c = ctx;
  check_args *a = c->a;
  if (!o) {
    if (a->params)
      return cli_opt_error(&cli_check_table, "unexpected argument '%s' (see deapfit help check)",
                           v->text);
    a->params = v->text;
    return 0;
  }
  switch (o->id) {
  case CLI_ID_JSON: a->json = 1; break;
  case K_LIST: a->list = 1; break;
  case K_AGAINST: a->against = v->text; break;
  case K_SCENE: a->scene = v->text; break;
  case K_HISTORY: a->history = v->text; break;
  case CLI_ID_PLOT: a->plot_dir = v->text; break;
  case CLI_ID_FORCE: a->force = 1; break;
  case CLI_ID_TENSILE:
  case CLI_ID_RELAX:
    c->kinds[*c->n_files] = o->id == CLI_ID_TENSILE ? DEAP_TEST_TENSILE : DEAP_TEST_RELAXATION;
    c->modes[*c->n_files] = c->mode;
    c->files[(*c->n_files)++] = v->text;
    break;
  case CLI_ID_MODE: deap_mode_parse(v->text, &c->mode); break;
  case K_Z_WARN: a->opt.z_warn = v->number; break;
  case K_Z_FAIL: a->opt.z_fail = v->number; break;
  case K_TOLERANCE: a->opt.model_tol = v->number; break;
  case K_RMS_WARN: a->opt.rms_warn = v->number; break;
  case K_RMS_FAIL: a->opt.rms_fail = v->number; break;
  case K_STRETCH_MAX:
    /* 0 would mean "the batch's range" to the library: never silently */
    if (!(v->number > 1)) return cli_opt_bad(&cli_check_table, o, v->text, "a stretch > 1");
    a->opt.stretch_max = v->number;
    break;
  case CLI_ID_GAUGE_LENGTH: a->ro.gauge_length_m = v->number * 1e-3; break;
  case CLI_ID_AREA: a->ro.area_m2 = v->number * 1e-6; break;
  case CLI_ID_COLUMNS: a->ro.columns = v->text; break;
  case CLI_ID_STRETCH_RATE: a->rate = v->number; break;
  default: break;
  }
  return 0;
}

/* CLI_OK, CLI_OPT_HELP_SHOWN or an exit code (printed). */
static int parse_args(int argc, char **argv, check_args *a, const char **files, deap_test_kind *kinds,
                      deap_mode *modes, size_t *n_files) {
  check_parse c = {.a = a, .files = files, .kinds = kinds, .modes = modes, .n_files = n_files,
                   .mode = DEAP_MODE_UNIAXIAL};
  const int rc = cli_opt_parse(&cli_check_table, argc, argv, check_opt, &c);
  if (rc) return rc;
  if (a->opt.z_fail < a->opt.z_warn || a->opt.rms_fail < a->opt.rms_warn)
    return cli_opt_error(&cli_check_table, "each fail threshold must be at least its warn threshold");
  return CLI_OK;
}

static int finish(const deap_check_report *rep, const char *label, int json) {
  if (json) {
    char *t = deap_check_report_to_json(rep, label);
    if (t) puts(t);
    free(t);
  } else {
    print_report(stdout, rep, label, 0);
  }
  static const int code[] = {CLI_OK, CLI_WARN, CLI_FAIL}; /* PASS, WARN, FAIL */
  return (unsigned)rep->verdict < 3 ? code[rep->verdict] : CLI_FAIL;
}

int cli_check_main(int argc, char **argv) {
  check_args a = {.opt = deap_check_default_options(), .ro = deap_read_default_options()};
  const char **files = calloc((size_t)argc + 1, sizeof *files);
  deap_test_kind *kinds = calloc((size_t)argc + 1, sizeof *kinds);
  deap_mode *modes = calloc((size_t)argc + 1, sizeof *modes);
  deap_record **recs = calloc((size_t)argc + 1, sizeof *recs);
  deap_param_dist *batch = malloc(sizeof *batch);
  deap_check_report *rep = malloc(sizeof *rep);
  size_t n = 0;
  deap_scene scene;
  char label[512];
  deap_error err;
  deap_error_clear(&err);
  int rc = files && kinds && modes && recs && batch && rep
               ? parse_args(argc, argv, &a, files, kinds, modes, &n)
               : cli_out_of_memory();
  if (rc == CLI_OPT_HELP_SHOWN) rc = CLI_OK;
  else if (rc) {
    /* printed */
  } else if (a.against && against_special(a.against)) {
    rc = CLI_EINPUT;
  } else if (a.list) {
    set_name *names;
    const size_t k = list_sets(&names);
    for (size_t i = 0; i < k; i++) printf("%s\n", names[i]);
    free(names);
    rc = CLI_OK;
  } else if (a.history) {
    if (!a.against || !cli_qa_is_reference(a.against) || a.params || n) {
      rc = cli_opt_error(&cli_check_table, "--history DIR|LIST needs --against REF.json (deapfit "
                                           "reference) and no other batch");
    } else {
      rc = cli_qa_history(a.history, a.against, &a.ro, a.rate, a.json, a.plot_dir, a.force);
    }
  } else if (!a.params == !n) {
    rc = cli_opt_error(&cli_check_table, "give either PARAMS.json or --tensile/--relax files (see "
                                         "deapfit help check)");
  } else if (a.scene && deap_scene_read(a.scene, NULL, &scene, &err)) {
    cli_print_error(&err);
    rc = CLI_EINPUT;
  } else if (a.params && a.against && cli_qa_is_reference(a.against)) {
    rc = cli_opt_error(&cli_check_table, "%s is a reference of test files: check the batch's "
                       "files (--tensile/--relax) against it, not a parameter file", a.against);
  } else if (a.params) {
    a.opt.scene = a.scene ? &scene : NULL;
    model_ctx c = {.batch = batch};
    cli_batch_inputs in = {.n = 0};
    file_inputs(a.params, &in);
    if (load_dist(a.params, batch)) rc = CLI_EINPUT;
    else if (!a.against) rc = context(&in, model_fn, &c, &a.opt, a.json);
    else rc = run_against(a.against, model_fn, &c, &a.opt, rep, label, sizeof label)
                  ? CLI_EINPUT : finish(rep, label, a.json);
  } else {
    rc = 0;
    deap_record **curves = NULL; /* one per curve: a file keyed by an id column holds several */
    size_t n_curves = 0;
    for (size_t f = 0; !rc && f < n; f++) {
      deap_read_options o = a.ro;
      o.kind = kinds[f];
      o.mode = modes[f];
      const size_t before = n_curves;
      if (cli_append_set(files[f], &o, a.rate, &curves, &n_curves, &err)) {
        cli_print_error(&err);
        rc = CLI_EINPUT;
      }
      for (size_t j = before; !rc && j < n_curves; j++)
        if (!curves[j]->time) {
          fprintf(stderr, "deapfit: %s: no time column; give --stretch-rate R (1/s) for a "
                          "constant-rate test\n", curves[j]->path);
          rc = CLI_EINPUT;
        }
    }
    free(recs); /* still empty: the curves replace it */
    recs = curves;
    n = n_curves;
    if (!rc && a.against && cli_curves_find(a.against) >= 0) {
      rc = cli_curves_check(cli_curves_find(a.against), lit_dir(),
                            (const deap_record *const *)recs, n, a.json);
      goto done;
    }
    if (!rc && a.against && cli_qa_is_reference(a.against)) {
      rc = cli_qa_check(a.against, (const deap_record *const *)recs, n, a.json);
      goto done;
    }
    qa_ctx c = {.recs = (const deap_record *const *)recs, .n = n};
    cli_batch_inputs in = {.n = 0};
    for (size_t f = 0; !rc && f < n && in.n < 32; f++)
      if (recs[f]->sha256[0]) memcpy(in.sha256[in.n++], recs[f]->sha256, 65);
    if (!rc && !a.against) rc = context(&in, qa_fn, &c, &a.opt, a.json);
    else if (!rc)
      rc = run_against(a.against, qa_fn, &c, &a.opt, rep, label, sizeof label)
               ? CLI_EINPUT : finish(rep, label, a.json);
  }
done:
  for (size_t f = 0; recs && f < n; f++) deap_record_free(recs[f]);
  free(files);
  free(kinds);
  free(modes);
  free(recs);
  free(batch);
  free(rep);
  return rc;
}
