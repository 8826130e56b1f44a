/* The option tables' parser, help writer and output check (cli_opt.h). */
#include "cli_opt.h"
#include "cli.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

static void prefix(const cli_opt_table *t) {
  if (t->command) fprintf(stderr, "deapfit %s: ", t->command);
  else fprintf(stderr, "deapfit: ");
}

int cli_opt_error(const cli_opt_table *t, const char *fmt, ...) {
  va_list ap;
  prefix(t);
  va_start(ap, fmt);
  vfprintf(stderr, fmt, ap);
  va_end(ap);
  fputc('\n', stderr);
  return CLI_EUSAGE;
}

int cli_opt_bad(const cli_opt_table *t, const cli_opt *o, const char *value, const char *what) {
  return cli_opt_error(t, "%s expects %s, got '%s'", o->name, what, value ? value : "");
}

/* ---- finding entries ---- */

static int each_in(const cli_opt *e, int (*fn)(const cli_opt *, void *), void *ctx) {
  for (; e && e->type != CLI_OPT_END; e++) {
    int r = e->type == CLI_OPT_GROUP ? each_in(e->group, fn, ctx)
            : e->type == CLI_OPT_TEXT ? 0
                                      : fn(e, ctx);
    if (r) return r;
  }
  return 0;
}

int cli_opt_each(const cli_opt_table *t, int (*fn)(const cli_opt *o, void *ctx), void *ctx) {
  return each_in(t->opts, fn, ctx);
}

typedef struct find_ctx {
  const char *name;
  size_t len;
  const cli_opt *found;
} find_ctx;

static int find_fn(const cli_opt *o, void *ctx) {
  find_ctx *f = ctx;
  const char *names[2] = {o->name, o->alias};
  for (int k = 0; k < 2; k++)
    if (names[k] && strlen(names[k]) == f->len && !strncmp(names[k], f->name, f->len)) {
      f->found = o;
      return 1;
    }
  return 0;
}

/* The entry spelled name[0..len) in t's own entries (*passed 0) or in t->pass (*passed 1). */
static const cli_opt *find(const cli_opt_table *t, const char *name, size_t len, int *passed) {
  find_ctx f = {.name = name, .len = len};
  *passed = 0;
  if (cli_opt_each(t, find_fn, &f)) return f.found;
  if (t->pass && cli_opt_each(t->pass, find_fn, &f)) return *passed = 1, f.found;
  return NULL;
}

const cli_opt *cli_opt_find(const cli_opt_table *t, const char *name) {
  int passed;
  return find(t, name, strlen(name), &passed);
}

/* ---- values ---- */

/* Index of value among the '|'-separated words (icase: in any case), or -1. */
static int word_index(const char *words, const char *value, int icase) {
  const size_t n = strlen(value);
  int k = 0;
  for (const char *w = words; w && *w; k++) {
    const char *bar = strchr(w, '|');
    const size_t len = bar ? (size_t)(bar - w) : strlen(w);
    if (len == n && !(icase ? strncasecmp(w, value, n) : strncmp(w, value, n))) return k;
    w = bar ? bar + 1 : NULL;
  }
  return -1;
}

/* "a, b or c" from "a|b|c". */
static void words_text(const char *words, char *out, size_t n) {
  size_t used = 0, count = 0;
  for (const char *w = words; *w; w++) count += *w == '|';
  out[0] = '\0';
  size_t k = 0;
  for (const char *w = words; w && *w && used < n; k++) {
    const char *bar = strchr(w, '|');
    const size_t len = bar ? (size_t)(bar - w) : strlen(w);
    const char *sep = k == 0 ? "" : k == count ? " or " : ", ";
    used += (size_t)snprintf(out + used, n - used, "%s%.*s", sep, (int)len, w);
    w = bar ? bar + 1 : NULL;
  }
}

/* What an option of this entry expects, for the bad-value message. */
static void expects_text(const cli_opt *o, char *out, size_t n) {
  const char *u = o->unit ? o->unit : "";
  const char *sp = o->unit ? " " : "";
  char words[256] = "";
  if (o->choices) words_text(o->choices, words, sizeof words);
  switch (o->type) {
  case CLI_OPT_NUMBER: snprintf(out, n, "a number%s%s", sp, u); break;
  case CLI_OPT_NONNEG: snprintf(out, n, "a number >= 0%s%s", sp, u); break;
  case CLI_OPT_POSITIVE: snprintf(out, n, "a value > 0%s%s", sp, u); break;
  case CLI_OPT_COUNT:
    if (o->hi >= o->lo)
      snprintf(out, n, "%s%sa whole number from %ld to %ld", words, o->choices ? " or " : "", o->lo,
               o->hi);
    else snprintf(out, n, "%s%sa whole number >= %ld", words, o->choices ? " or " : "", o->lo);
    break;
  case CLI_OPT_CHOICE: snprintf(out, n, "%s", words); break;
  default: snprintf(out, n, "a value"); break;
  }
}

/* The value text checked against o's type into v; 0, or -1 when it does not fit. */
static int convert(const cli_opt *o, const char *text, cli_opt_value *v) {
  char *end;
  v->choice = -1;
  switch (o->type) {
  case CLI_OPT_NUMBER:
  case CLI_OPT_NONNEG:
  case CLI_OPT_POSITIVE:
    errno = 0;
    v->number = strtod(text, &end);
    if (end == text || *end || errno || !isfinite(v->number)) return -1;
    if (o->type == CLI_OPT_NONNEG && !(v->number >= 0)) return -1;
    if (o->type == CLI_OPT_POSITIVE && !(v->number > 0)) return -1;
    return 0;
  case CLI_OPT_COUNT:
    if (o->choices && (v->choice = word_index(o->choices, text, 0)) >= 0) return v->count = -1, 0;
    errno = 0;
    v->count = strtol(text, &end, 10);
    if (end == text || *end || errno || text[0] == '-' || text[0] == '+') return -1;
    if (v->count < o->lo || (o->hi >= o->lo && v->count > o->hi)) return -1;
    v->number = (double)v->count;
    return 0;
  case CLI_OPT_CHOICE:
    v->choice = word_index(o->choices, text, (o->flags & CLI_OPT_ANY_CASE) != 0);
    return v->choice >= 0 || (o->accept && !o->accept(text)) ? 0 : -1;
  default: return 0;
  }
}

/* ---- the walk ---- */

int cli_opt_walk(const cli_opt_table *t, int argc, char **argv, cli_opt_handler h, void *ctx,
                 int quiet) {
  int options = 1;
#define FAIL(...) return quiet ? CLI_EUSAGE : cli_opt_error(t, __VA_ARGS__)
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    cli_opt_value v = {.text = a, .choice = -1, .count = -1, .index = i};
    if (options && !strcmp(a, "--")) {
      options = 0;
      continue;
    }
    if (!options || a[0] != '-' || !a[1]) {
      const int r = h(ctx, NULL, &v);
      if (r) return r;
      continue;
    }
    const char *eq = a[1] == '-' ? strchr(a, '=') : NULL;
    const size_t len = eq ? (size_t)(eq - a) : strlen(a);
    const cli_opt *o = find(t, a, len, &v.passed);
    if (!o) FAIL("unknown option '%.*s' (see deapfit help %s)", (int)len, a, t->help_cmd);
    if (o->flags & CLI_OPT_NOT_HERE)
      FAIL("%s is not an option of this form of the command (see deapfit help %s)", o->name,
           t->help_cmd);
    if (o->flags & CLI_OPT_HELP) {
      if (!quiet) cli_opt_help(t, stdout);
      return CLI_OPT_HELP_SHOWN;
    }
    if (o->type == CLI_OPT_FLAG) {
      if (eq) FAIL("%s takes no value, got '%s'", o->name, eq + 1);
      v.text = NULL;
    } else {
      v.text = eq ? eq + 1 : i + 1 < argc ? argv[++i] : NULL;
      if (!v.text) FAIL("%s needs a value (see deapfit help %s)", o->name, t->help_cmd);
      if (o->flags & CLI_OPT_TWO_VALUES) {
        v.text2 = i + 1 < argc ? argv[++i] : NULL;
        if (!v.text2) FAIL("%s needs two values (see deapfit help %s)", o->name, t->help_cmd);
      }
      if (convert(o, v.text, &v)) {
        if (quiet) return CLI_EUSAGE;
        char what[320];
        expects_text(o, what, sizeof what);
        return cli_opt_bad(t, o, v.text, what);
      }
    }
    const int r = h(ctx, o, &v);
    if (r) return r;
  }
#undef FAIL
  return CLI_OK;
}

/* ---- outputs ---- */

typedef struct outputs_ctx {
  const char **paths, **inputs;
  size_t n, n_inputs;
  const char **plot_dirs;
  size_t n_plot;
  int force;
} outputs_ctx;

static int outputs_fn(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  outputs_ctx *c = ctx;
  if (o && (o->flags & CLI_OPT_FORCE)) c->force = 1;
  if (o && o->type == CLI_OPT_OUTPUT) c->paths[c->n++] = v->text;
  if (o && o->type == CLI_OPT_DIR && o->id == CLI_ID_PLOT) c->plot_dirs[c->n_plot++] = v->text;
  /* positional arguments and input options: what an output must never replace */
  if ((!o || o->type == CLI_OPT_INPUT) && v->text) c->inputs[c->n_inputs++] = v->text;
  return 0;
}

/* A --plot directory before any work, by the rules of -o: it may be missing (its parent must be
 * a writable directory) or an existing directory; one that already holds figures or an
 * index.html (a file --plot writes) is replaced only with --force; anything else exits 5. */
static int check_plot_dir(const char *dir, int force) {
  struct stat st;
  if (stat(dir, &st) != 0) {
    char parent[1024];
    snprintf(parent, sizeof parent, "%s", dir);
    size_t n = strlen(parent);
    while (n > 1 && parent[n - 1] == '/') parent[--n] = '\0';
    char *slash = strrchr(parent, '/');
    if (!slash) snprintf(parent, sizeof parent, ".");
    else if (slash == parent) parent[1] = '\0';
    else *slash = '\0';
    if (stat(parent, &st) != 0 || !S_ISDIR(st.st_mode) || access(parent, W_OK | X_OK) != 0) {
      fprintf(stderr, "deapfit: --plot %s: cannot be created: %s is not a writable directory\n",
              dir, parent);
      return CLI_EOUTPUT;
    }
    return CLI_OK;
  }
  if (!S_ISDIR(st.st_mode)) {
    fprintf(stderr, "deapfit: --plot %s: exists and is not a directory\n", dir);
    return CLI_EOUTPUT;
  }
  if (access(dir, W_OK | X_OK) != 0) {
    fprintf(stderr, "deapfit: --plot %s: the directory is not writable\n", dir);
    return CLI_EOUTPUT;
  }
  if (force) return CLI_OK;
  DIR *d = opendir(dir);
  if (!d) {
    fprintf(stderr, "deapfit: --plot %s: cannot read the directory: %s\n", dir, strerror(errno));
    return CLI_EOUTPUT;
  }
  const char *found = NULL;
  char name[256];
  for (struct dirent *e; !found && (e = readdir(d));) {
    const char *dot = strrchr(e->d_name, '.');
    if (!strcmp(e->d_name, "index.html") || (dot && (!strcmp(dot, ".png") || !strcmp(dot, ".svg")))) {
      snprintf(name, sizeof name, "%s", e->d_name);
      found = name;
    }
  }
  closedir(d);
  if (found) {
    fprintf(stderr, "deapfit: --plot %s: the directory exists and holds %s (and maybe more figures); "
            "not replaced (use --force)\n", dir, found);
    return CLI_EOUTPUT;
  }
  return CLI_OK;
}

int cli_opt_check_outputs(const cli_opt_table *t, int argc, char **argv) {
  outputs_ctx c = {.paths = calloc((size_t)argc + 1, sizeof *c.paths),
                   .plot_dirs = calloc((size_t)argc + 1, sizeof *c.plot_dirs),
                   .inputs = calloc((size_t)argc + 1, sizeof *c.inputs)};
  if (!c.paths || !c.plot_dirs || !c.inputs) {
    free(c.paths);
    free(c.plot_dirs);
    free(c.inputs);
    fprintf(stderr, "deapfit: out of memory\n");
    return CLI_ENOMEM;
  }
  int rc = cli_opt_walk(t, argc, argv, outputs_fn, &c, 1);
  for (size_t i = 0; rc == CLI_OK && i < c.n; i++) {
    deap_error err;
    deap_error_clear(&err);
    if (deap_output_check_inputs(c.paths[i], c.force, c.inputs, c.n_inputs, &err)) {
      cli_print_error(&err);
      rc = CLI_EOUTPUT;
    }
  }
  for (size_t i = 0; rc == CLI_OK && i < c.n_plot; i++) rc = check_plot_dir(c.plot_dirs[i], c.force);
  free(c.paths);
  free(c.plot_dirs);
  free(c.inputs);
  return rc == CLI_OPT_HELP_SHOWN ? CLI_OK : rc;
}

int cli_opt_parse(const cli_opt_table *t, int argc, char **argv, cli_opt_handler h, void *ctx) {
  const int rc = cli_opt_walk(t, argc, argv, h, ctx, 0);
  return rc ? rc : cli_opt_check_outputs(t, argc, argv);
}

typedef struct given_ctx {
  const char *name;
  int found;
} given_ctx;

static int given_fn(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  given_ctx *g = ctx;
  (void)v;
  if (o && !strcmp(o->name, g->name)) g->found = 1;
  return 0;
}

int cli_opt_given(const cli_opt_table *t, int argc, char **argv, const char *name) {
  given_ctx g = {.name = name};
  cli_opt_walk(t, argc, argv, given_fn, &g, 1);
  return g.found;
}

/* ---- help ---- */

/* The left column of o's help line. */
static void left_text(const cli_opt *o, char *out, size_t n) {
  if (o->left) {
    snprintf(out, n, "%s", o->left);
    return;
  }
  const int short_alias = o->alias && o->alias[1] != '-';
  snprintf(out, n, "%s%s%s%s%s", short_alias ? o->alias : "", short_alias ? ", " : "", o->name,
           o->arg ? " " : "", o->arg ? o->arg : "");
}

static void help_entries(const cli_opt *e, int width, FILE *out) {
  for (; e && e->type != CLI_OPT_END; e++) {
    if (e->type == CLI_OPT_GROUP) {
      help_entries(e->group, width, out);
      continue;
    }
    if (!e->help || (e->flags & CLI_OPT_SHOWN_ABOVE)) continue;
    if (e->type == CLI_OPT_TEXT && !e->left) {
      fprintf(out, "%s\n", e->help);
      continue;
    }
    char left[256];
    left_text(e, left, sizeof left);
    const int wide = (int)strlen(left) > width;
    fprintf(out, "  %-*s%s", width, left, wide ? "  " : " ");
    for (const char *s = e->help; s;) {
      const char *nl = strchr(s, '\n');
      fprintf(out, "%.*s\n", nl ? (int)(nl - s) : (int)strlen(s), s);
      s = nl ? nl + 1 : NULL;
      if (s) fprintf(out, "%*s", width + 3, "");
    }
  }
}

void cli_opt_help(const cli_opt_table *t, FILE *out) {
  if (t->usage) fputs(t->usage, out);
  help_entries(t->opts, t->width, out);
  if (t->epilogue) fputs(t->epilogue, out);
}

static int list_fn(const cli_opt *o, void *ctx) {
  FILE *out = ctx;
  if (o->flags & (CLI_OPT_HELP | CLI_OPT_NOT_HERE)) return 0;
  const int values = o->type == CLI_OPT_FLAG ? 0 : o->flags & CLI_OPT_TWO_VALUES ? 2 : 1;
  const int number = o->type >= CLI_OPT_NUMBER && o->type <= CLI_OPT_COUNT;
  char example[128] = "-", bad[64] = "-";
  if (o->example) snprintf(example, sizeof example, "%s", o->example);
  else if (o->type == CLI_OPT_CHOICE) {
    const char *bar = strchr(o->choices, '|');
    snprintf(example, sizeof example, "%.*s", bar ? (int)(bar - o->choices) : (int)strlen(o->choices),
             o->choices);
  } else if (o->type == CLI_OPT_COUNT) snprintf(example, sizeof example, "%ld", o->lo);
  else if (values) snprintf(example, sizeof example, "%s", number ? "1" : "x");
  if (o->type == CLI_OPT_NONNEG) snprintf(bad, sizeof bad, "-1");
  else if (o->type == CLI_OPT_POSITIVE) snprintf(bad, sizeof bad, "0");
  else if (o->type == CLI_OPT_COUNT && o->hi >= o->lo) snprintf(bad, sizeof bad, "%ld", o->hi + 1);
  else if (number) snprintf(bad, sizeof bad, "x");
  else if (o->type == CLI_OPT_CHOICE) snprintf(bad, sizeof bad, "no-such-word");
  const char *kind = o->type == CLI_OPT_FLAG ? "flag" : number ? "number"
                     : o->type == CLI_OPT_CHOICE ? "choice" : "text";
  fprintf(out, "%s\t%s\t%d\t%s\t%s\t%s\t%s\t%s\t%s\n", o->name, o->alias ? o->alias : "-",
          values, example, bad, kind, o->choices ? o->choices : "-", o->unit ? o->unit : "-",
          o->def ? o->def : "-");
  return 0;
}

void cli_opt_list(const cli_opt_table *t, FILE *out) { cli_opt_each(t, list_fn, out); }
