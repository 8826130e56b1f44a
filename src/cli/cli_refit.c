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
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* Options of fit that take a value, and which of them are output options (not recorded). */
static const char *const valued[] = {"--tensile",        "--relax",       "--mode",
                                     "--gauge-length",   "--area",        "--columns",
                                     "--prony-terms",    "--criterion",   "--branch",
                                     "--weight",         "--backend",     "--linear-solver",
                                     "--max-iterations", "--threads",     "--max-rows",
                                     "--starts",         "--check-range", "-o",
                                     "--output",         "--scene",       "--plot",
                                     "--stretch-rate"};
static const char *const output_opts[] = {
    "-o", "--output", "--scene", "--plot", "--force", "--json", "-v", "--verbose", "--no-simulate",
    "--threads" /* results are identical for any thread count */};

static int in_list(const char *a, const char *const *list, size_t n) {
  for (size_t i = 0; i < n; i++)
    if (!strcmp(a, list[i])) return 1;
  return 0;
}
#define IN(a, list) in_list((a), (list), sizeof(list) / sizeof(list)[0])

static int is_file(const char *path) {
  struct stat st;
  return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* An input file as an absolute path (as given when it cannot be resolved). */
static json_t *abs_path(const char *path) {
  char buf[PATH_MAX];
  return json_string(realpath(path, buf) ? buf : path);
}

char *cli_fit_arguments_json(int argc, char **argv, int main_job) {
  json_t *a = json_array();
  if (!a) return NULL;
  int positional = 0;
  for (int i = 1; i < argc; i++) {
    const char *s = argv[i];
    const int takes = IN(s, valued) && i + 1 < argc;
    if (IN(s, output_opts)) {
      i += takes;
      continue;
    }
    if (takes) {
      const int file = !strcmp(s, "--tensile") || !strcmp(s, "--relax");
      json_array_append_new(a, json_string(s));
      json_array_append_new(a, file ? abs_path(argv[i + 1]) : json_string(argv[i + 1]));
      i++;
    } else if (main_job && s[0] != '-' && positional < 2 && is_file(s)) {
      /* the main job's positional files: first tensile, second relaxation */
      json_array_append_new(a, json_string(positional++ == 0 ? "--tensile" : "--relax"));
      json_array_append_new(a, abs_path(s));
    } else {
      json_array_append_new(a, json_string(s));
    }
  }
  char *text = json_dumps(a, JSON_COMPACT);
  json_decref(a);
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

static void refit_usage(FILE *out) {
  fprintf(out,
          "Usage: deapfit refit PARAMS.json (-o OUT.json | --json) [--force] [--plot DIR] [-v]\n"
          "Fits again with the arguments recorded in PARAMS.json (\"tool.arguments\": the input\n"
          "files, modes, gauge length, area, columns, term count, criterion, branch, weights,\n"
          "row cap, starts, backend, ...) and the output options given here. The input files\n"
          "must still be where they were (absolute paths); their SHA-256 is compared with the\n"
          "recorded one and a changed file is reported. Parameter files written before this\n"
          "key existed cannot be refitted.\n");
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
  const char *params = NULL, *output = NULL;
  char **extra = calloc((size_t)argc + 1, sizeof *extra);
  int n_extra = 0;
  if (!extra) return CLI_EUSAGE;
  for (int i = 1; i < argc; i++) {
    if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
      refit_usage(stdout);
      free(extra);
      return CLI_OK;
    }
    if (argv[i][0] != '-' && !params) params = argv[i];
    else extra[n_extra++] = argv[i];
    if ((!strcmp(argv[i], "-o") || !strcmp(argv[i], "--output")) && i + 1 < argc)
      output = argv[i + 1];
  }
  if (!params) {
    refit_usage(stderr);
    free(extra);
    return CLI_EUSAGE;
  }
  json_error_t e;
  json_t *root = json_load_file(params, 0, &e);
  json_t *args = json_object_get(json_object_get(root, "tool"), "arguments");
  if (!root || !json_is_array(args)) {
    if (!root) fprintf(stderr, "deapfit refit: %s:%d:%d: %s\n", params, e.line, e.column, e.text);
    else
      fprintf(stderr,
              "deapfit refit: %s has no \"tool.arguments\" (written before deapfit "
              "recorded its fit arguments): fit again with deapfit fit\n",
              params);
    json_decref(root);
    free(extra);
    return CLI_EINPUT;
  }
  const size_t n_args = json_array_size(args);
  char **av = calloc(n_args + (size_t)n_extra + 2, sizeof *av);
  int ac = 0, rc = CLI_EINPUT;
  if (av) {
    av[ac++] = "fit";
    for (size_t i = 0; i < n_args; i++) {
      const char *s = json_string_value(json_array_get(args, i));
      if (!s) break;
      av[ac++] = (char *)s;
    }
    for (int i = 0; i < n_extra; i++) av[ac++] = extra[i];
    fprintf(stderr, "deapfit refit: deapfit");
    for (int i = 0; i < ac; i++) fprintf(stderr, " %s", av[i]);
    fprintf(stderr, "\n");
    rc = ac - 1 - n_extra == (int)n_args ? cli_fit_main(ac, av, 0) : CLI_EINPUT;
    if (rc == CLI_OK && output && strcmp(output, "-")) compare_inputs(root, output);
  }
  free(av);
  json_decref(root);
  free(extra);
  return rc;
}
