/* `deapfit refit PARAMS.json`: the fit again, from the command line recorded in the parameter
 * file. The fit's writer adds "tool.arguments" (every argument that shaped the fit: input files
 * as absolute paths in their order, modes, gauge length, area, columns, term count, criterion,
 * branch, weights, row cap, starts, backend, ...; not the output options) and refit replays them
 * with the new output options; the inputs' SHA-256 recorded beside them are compared with the
 * new fit's. Defaults not given on the command line are those of the recorded tool.version. */
#define _XOPEN_SOURCE 700 /* realpath */
#include "cli.h"

#include <jansson.h>
#include <limits.h>
#include <sys/stat.h>
#include <stdlib.h>
#include <string.h>

/* The main job's positional files as absolute paths (as given when they cannot be resolved). */
static json_t *abs_path(const char *path) {
  char buf[PATH_MAX];
  return json_string(realpath(path, buf) ? buf : path);
}

/* The recorder: every option of the fit's table that shapes the fit, in argv order, under its
 * own name; input files absolute; the main job's positional files as --tensile / --relax. */
typedef struct record_ctx {
  json_t *args;
  int positional;
} record_ctx;

static int record_fn(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  record_ctx *r = ctx;
  int bad = 0;
  if (!o) {
    bad |= json_array_append_new(r->args, json_string(r->positional++ == 0 ? "--tensile" : "--relax"));
    bad |= json_array_append_new(r->args, abs_path(v->text));
  } else if (!(o->flags & CLI_OPT_NOREC)) {
    bad |= json_array_append_new(r->args, json_string(o->name));
    if (v->text)
      bad |= json_array_append_new(r->args, o->type == CLI_OPT_INPUT ? abs_path(v->text)
                                                                     : json_string(v->text));
  }
  return bad ? CLI_ENOMEM : 0;
}

char *cli_fit_arguments_json(int argc, char **argv, int main_job) {
  record_ctx r = {.args = json_array()};
  if (!r.args) return NULL;
  const int rc = cli_opt_walk(main_job ? &cli_main_table : &cli_fit_table, argc, argv, record_fn, &r, 1);
  char *text = rc ? NULL : json_dumps(r.args, JSON_COMPACT);
  json_decref(r.args);
  return text;
}

static char *params_with_arguments(const char *params_json, const char *arguments_json,
                                   const char *bootstrap_json) {
  json_error_t e;
  json_t *root = json_loads(params_json, 0, &e);
  json_t *args = arguments_json ? json_loads(arguments_json, 0, &e) : json_array();
  json_t *boot = bootstrap_json ? json_loads(bootstrap_json, 0, &e) : NULL;
  json_t *tool = root ? json_object_get(root, "tool") : NULL;
  char *out = NULL;
  if (json_is_object(tool) && json_is_array(args) && (!bootstrap_json || json_is_object(boot))) {
    if (arguments_json) json_object_set_new(tool, "arguments", args);
    else json_decref(args);
    args = NULL;
    /* beside the fit's noise-only "covariance": the one that holds for correlated residuals */
    if (boot) json_object_set_new(root, "covariance_bootstrap", boot);
    boot = NULL;
    char *t = json_dumps(root, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
    if (t) {
      const size_t n = strlen(t);
      out = malloc(n + 2);
      if (out) memcpy(out, t, n), out[n] = '\n', out[n + 1] = '\0';
      free(t);
    }
  }
  json_decref(boot);
  json_decref(args);
  json_decref(root);
  return out;
}

char *cli_params_json_with_arguments(const deap_params *p, const char *arguments_json,
                                     const deap_param_dist *bootstrap) {
  char *text = deap_params_to_json(p);
  if (!text || (!arguments_json && !bootstrap)) return text;
  char *boot = bootstrap ? deap_uq_dist_to_json(bootstrap) : NULL;
  char *with = !bootstrap || boot ? params_with_arguments(text, arguments_json, boot) : NULL;
  free(boot);
  free(text);
  return with;
}

int cli_params_write_with_arguments(const char *path, const deap_params *p, int overwrite,
                                    const char *arguments_json, const deap_param_dist *bootstrap,
                                    deap_error *err) {
  char *with = cli_params_json_with_arguments(p, arguments_json, bootstrap);
  if (!with) {
    err->code = DEAP_ENOMEM;
    snprintf(err->message, sizeof err->message, "out of memory serialising the parameters");
    return DEAP_ENOMEM;
  }
  const int rc = deap_atomic_write_string(path, overwrite, with, err);
  free(with);
  return rc;
}

enum { R_JSON = CLI_ID_LOCAL };

static const cli_opt refit_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_OUTPUT, .id = CLI_ID_OUTPUT, .name = "--output", .alias = "-o", .arg = "OUT.json",
     .flags = CLI_OPT_NOREC},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_JSON, .name = "--json", .flags = CLI_OPT_NOREC},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force", .flags = CLI_OPT_NOREC | CLI_OPT_FORCE},
    {.type = CLI_OPT_DIR, .id = CLI_ID_PLOT, .name = "--plot", .arg = "DIR", .flags = CLI_OPT_NOREC},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_VERBOSE, .name = "--verbose", .alias = "-v",
     .flags = CLI_OPT_NOREC},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_refit_table = {
    .command = "refit", .help_cmd = "refit", .width = 20, .opts = refit_opts,
    .pass = &cli_fit_table,
    .usage =
        "Usage: deapfit refit PARAMS.json (-o OUT.json | --json) [--force] [--plot DIR] [-v]\n"
        "Fits again with the arguments recorded in PARAMS.json (\"tool.arguments\": the input\n"
        "files, modes, gauge length, area, columns, term count, criterion, branch, weights,\n"
        "row cap, starts, backend, ...) and the output options given here. The input files\n"
        "must still be where they were (absolute paths); their SHA-256 is compared with the\n"
        "recorded one and a changed file is reported. Parameter files written before this\n"
        "key existed cannot be refitted.\n",
    .epilogue = "The output options (-o, --json, --force, --plot, -v) are taken from this command\n"
                "line only, never from the parameter file. Fit options given here (not input\n"
                "files) follow the recorded ones and so override them (e.g. --max-iterations N).\n"};

/* refit's own command line: the parameter file, its output options and the fit options that
 * override the recorded ones, in order. */
typedef struct refit_args {
  const char *params, *output;
  char **extra; /* the output options, as fit takes them */
  int n_extra;
} refit_args;

static int refit_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  refit_args *a = ctx;
  if (!o) {
    if (a->params)
      return cli_opt_error(&cli_refit_table, "unexpected argument '%s' (one parameter file; see "
                                             "deapfit help refit)", v->text);
    a->params = v->text;
    return 0;
  }
  if (v->passed && (o->id == CLI_ID_TENSILE || o->id == CLI_ID_RELAX))
    return cli_opt_error(&cli_refit_table, "'%s': the input files are the recorded ones (see deapfit "
                                           "help refit)", o->name);
  if (!v->passed && o->id == CLI_ID_OUTPUT) a->output = v->text;
  a->extra[a->n_extra++] = (char *)o->name;
  if (v->text) a->extra[a->n_extra++] = (char *)v->text;
  return 0;
}

/* The recorded arguments that shape the fit: an output option in the file (written by hand, or
 * by another tool) is dropped, so refit writes only where its own command line says. */
typedef struct replay_ctx {
  char **av;
  int ac;
  int special; /* a recorded input is not a regular file (printed) */
} replay_ctx;

/* A recorded input that is now a FIFO or a device is refused before the fit opens it (a FIFO
 * nobody writes to would block it forever). */
static int replay_input(replay_ctx *r, const char *path) {
  deap_error err;
  deap_error_clear(&err);
  struct stat st;
  if (stat(path, &st) != 0 || S_ISREG(st.st_mode)) return 0;
  deap_input_regular(path, "recorded input file", &err);
  cli_print_error(&err);
  r->special = 1;
  return CLI_EINPUT;
}

static int replay_fn(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  replay_ctx *r = ctx;
  if (!o) return cli_opt_error(&cli_fit_table, "unexpected argument '%s'", v->text);
  if (o->flags & CLI_OPT_NOREC) return 0;
  if (o->type == CLI_OPT_INPUT && replay_input(r, v->text)) return CLI_EINPUT;
  r->av[r->ac++] = (char *)o->name;
  if (v->text) r->av[r->ac++] = (char *)v->text;
  return 0;
}

/* The recorded inputs' sha256 against those of the new parameter file (path), printed. */
static void compare_inputs(json_t *old_root, const char *path) {
  json_error_t e;
  json_t *now = json_load_file(path, 0, &e);
  json_t *a = json_object_get(old_root, "inputs"), *b = now ? json_object_get(now, "inputs") : NULL;
  size_t changed = 0;
  for (size_t i = 0; i < json_array_size(a) && i < json_array_size(b); i++) {
    const char *sa = json_string_value(json_object_get(json_array_get(a, i), "sha256"));
    const char *sb = json_string_value(json_object_get(json_array_get(b, i), "sha256"));
    if (!sa || !sb || strcmp(sa, sb)) {
      changed++;
      fprintf(stderr,
              "deapfit refit: warning: input %zu (%s) is not the file of the original "
              "fit (SHA-256 differs)\n",
              i + 1, json_string_value(json_object_get(json_array_get(b, i), "path")));
    }
  }
  if (!changed && json_array_size(a) == json_array_size(b))
    fprintf(stderr, "deapfit refit: the same %zu input file(s) as the original fit (SHA-256)\n",
            json_array_size(a));
  json_decref(now);
}

int cli_refit_main(int argc, char **argv) {
  refit_args a = {.extra = calloc((size_t)argc * 2 + 1, sizeof *a.extra)};
  if (!a.extra) return cli_out_of_memory();
  int rc = cli_opt_parse(&cli_refit_table, argc, argv, refit_opt, &a);
  if (!rc && !a.params) rc = cli_opt_error(&cli_refit_table, "give PARAMS.json (see deapfit help refit)");
  if (rc) {
    free(a.extra);
    return rc == CLI_OPT_HELP_SHOWN ? CLI_OK : rc;
  }
  json_error_t e;
  deap_error derr;
  deap_error_clear(&derr);
  if (deap_input_regular(a.params, "parameter file", &derr)) {
    cli_print_error(&derr);
    free(a.extra);
    return CLI_EINPUT;
  }
  json_t *root = json_load_file(a.params, 0, &e);
  json_t *args = json_object_get(json_object_get(root, "tool"), "arguments");
  if (!root || !json_is_array(args)) {
    if (!root) fprintf(stderr, "deapfit refit: %s:%d:%d: %s\n", a.params, e.line, e.column, e.text);
    else
      fprintf(stderr,
              "deapfit refit: %s has no \"tool.arguments\" (written before deapfit "
              "recorded its fit arguments): fit again with deapfit fit\n",
              a.params);
    json_decref(root);
    free(a.extra);
    return CLI_EINPUT;
  }
  const size_t n_args = json_array_size(args);
  char **recorded = calloc(n_args + 2, sizeof *recorded);
  /* a recorded "--opt=value" is replayed as two arguments */
  char **av = calloc(2 * n_args + (size_t)a.n_extra + 2, sizeof *av);
  int n_rec = 0;
  rc = recorded && av ? CLI_OK : cli_out_of_memory();
  if (!rc) recorded[n_rec++] = "fit";
  for (size_t i = 0; !rc && i < n_args; i++) {
    const char *s = json_string_value(json_array_get(args, i));
    if (!s) {
      fprintf(stderr, "deapfit refit: %s: tool.arguments[%zu] is not a string\n", a.params, i);
      rc = CLI_EINPUT;
    }
    recorded[n_rec++] = (char *)s;
  }
  replay_ctx r = {.av = av};
  if (!rc) {
    av[r.ac++] = "fit";
    if (cli_opt_walk(&cli_fit_table, n_rec, recorded, replay_fn, &r, 0)) {
      if (!r.special)
        fprintf(stderr, "deapfit refit: %s: the recorded arguments are not a command line of this "
                      "deapfit's fit\n", a.params);
      rc = CLI_EINPUT;
    }
  }
  if (!rc) {
    for (int i = 0; i < a.n_extra; i++) av[r.ac++] = a.extra[i];
    fprintf(stderr, "deapfit refit: deapfit");
    for (int i = 0; i < r.ac; i++) fprintf(stderr, " %s", av[i]);
    fprintf(stderr, "\n");
    rc = cli_fit_main(r.ac, av, 0);
    if (rc == CLI_OK && a.output && strcmp(a.output, "-")) compare_inputs(root, a.output);
  }
  free(recorded);
  free(av);
  json_decref(root);
  free(a.extra);
  return rc;
}
