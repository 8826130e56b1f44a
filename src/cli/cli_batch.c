/* `deapfit fit --batch DIR|LIST -o OUTDIR [fit options]`: one fit per file, each in a child
 * process running exactly `deapfit fit --tensile FILE -o OUTDIR/NAME.json [fit options]` (so a
 * batch fit and a single fit cannot differ, and a crash or a signal in one file's fit costs that
 * file only), then a summary (text, or JSON with --json) on stdout. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <fnmatch.h>
#include <jansson.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define BATCH_SCHEMA "deapfit.batch/1"

enum { B_BATCH = CLI_ID_LOCAL, B_RELAX_MATCH, B_FILE_TIMEOUT };

static const cli_opt batch_opts[] = {
    {.type = CLI_OPT_GROUP, .group = cli_opts_help},
    {.type = CLI_OPT_STRING, .id = B_BATCH, .name = "--batch", .arg = "DIR|LIST"},
    {.type = CLI_OPT_TEXT, .left = "DIR",
     .help = "every *.csv in DIR (not recursive; names starting with '.' are\n"
             "skipped), in byte order of the names"},
    {.type = CLI_OPT_TEXT, .left = "LIST",
     .help = "a text file with one input path per line, in that order; blank\n"
             "lines and lines starting with '#' are skipped"},
    {.type = CLI_OPT_DIR, .id = CLI_ID_OUTPUT, .name = "--output", .alias = "-o", .arg = "OUTDIR",
     .left = "-o OUTDIR", .help = "directory for the parameter files (created if missing)"},
    {.type = CLI_OPT_STRING, .id = B_RELAX_MATCH, .name = "--relax-match", .arg = "GLOB",
     .help = "files whose name matches GLOB (e.g. '*relax*') are relaxation\n"
             "tests (--relax); every other file is a tensile test (--tensile)"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_JSON, .name = "--json",
     .help = "print the summary as JSON (schema " BATCH_SCHEMA ")"},
    {.type = CLI_OPT_FLAG, .id = CLI_ID_FORCE, .name = "--force", .flags = CLI_OPT_FORCE,
     .help = "replace existing parameter files in OUTDIR"},
    {.type = CLI_OPT_POSITIVE, .id = B_FILE_TIMEOUT, .name = "--file-timeout", .arg = "S", .unit = "s",
     .help = "stop a file's fit after S seconds of wall time (SIGTERM, then\n"
             "SIGKILL 5 s later): it is reported as \"timeout\" and the batch\n"
             "goes on (default: no limit)"},
    {.type = CLI_OPT_TEXT, .left = "fit options",
     .help = "passed to every fit (see deapfit help fit); not --tensile/--relax"},
    {.type = CLI_OPT_END},
};

const cli_opt_table cli_batch_table = {
    .command = "fit --batch", .help_cmd = "batch", .width = 20, .opts = batch_opts,
    .pass = &cli_fit_table,
    .usage =
        "Usage: deapfit fit --batch DIR|LIST -o OUTDIR [--relax-match GLOB] [--json] [--force]\n"
        "                   [fit options]\n"
        "\n"
        "Fits every file on its own, exactly as 'deapfit fit --tensile FILE -o OUTDIR/NAME.json\n"
        "[fit options]' would (NAME: the file name without its extension), and prints a summary.\n",
    .epilogue =
        "Before any fit, every OUTDIR/NAME.json is checked: one that exists (without --force) or\n"
        "cannot be written stops the batch with exit 5; two inputs with one NAME are a usage\n"
        "error. A file that fails is reported and the batch goes on; a usage error in the fit\n"
        "options stops it (exit 2). Exit codes: 0 every file fitted, 7 at least one failed,\n"
        "2 usage, 3 unreadable DIR or LIST, 5 outputs, 10 out of memory.\n"};

typedef struct batch_job {
  char *input;
  char *output;
  deap_test_kind kind;
  int exit_code;  /* of the fit; -1 when it died of a signal */
  int signal;     /* that signal, else 0 */
  int timed_out;  /* stopped by --file-timeout */
  char message[1024]; /* the fit's last line on stderr when it failed */
  deap_params *params; /* read back from the file written; NULL when failed */
} batch_job;

typedef struct batch_args {
  const char *source, *outdir, *relax_match;
  int json, force;
  double file_timeout; /* s of wall time per file, 0 = no limit */
  char **pass; /* the fit options, in order */
  int n_pass;
} batch_args;

int cli_fit_or_batch_main(int argc, char **argv) {
  return cli_opt_given(&cli_batch_table, argc, argv, "--batch") ? cli_batch_main(argc, argv)
                                                                 : cli_fit_main(argc, argv, 0);
}

/* The batch's own options into a; every fit option (t->pass) into a->pass, as fit takes it. */
static int batch_opt(void *ctx, const cli_opt *o, const cli_opt_value *v) {
  batch_args *a = ctx;
  if (!o)
    return cli_opt_error(&cli_batch_table, "unexpected argument '%s' (see deapfit help batch)",
                         v->text);
  if (v->passed) {
    if (o->id == CLI_ID_TENSILE || o->id == CLI_ID_RELAX)
      return cli_opt_error(&cli_batch_table, "'%s': the inputs come from the batch's DIR or LIST "
                                             "only (see deapfit help batch)", o->name);
    a->pass[a->n_pass++] = (char *)o->name;
    if (v->text) a->pass[a->n_pass++] = (char *)v->text;
    return 0;
  }
  switch (o->id) {
  case B_BATCH: a->source = v->text; break;
  case CLI_ID_OUTPUT: a->outdir = v->text; break;
  case B_RELAX_MATCH: a->relax_match = v->text; break;
  case B_FILE_TIMEOUT: a->file_timeout = v->number; break;
  case CLI_ID_JSON: a->json = 1; break;
  case CLI_ID_FORCE: a->force = 1; break;
  default: break;
  }
  return 0;
}

/* Returns CLI_OK, or an exit code after printing why (CLI_OPT_HELP_SHOWN: --help printed). */
static int parse_args(int argc, char **argv, batch_args *a) {
  a->pass = calloc((size_t)argc * 2 + 1, sizeof *a->pass);
  if (!a->pass) return cli_out_of_memory();
  const int rc = cli_opt_parse(&cli_batch_table, argc, argv, batch_opt, a);
  if (rc) return rc;
  if (!a->source || !a->outdir)
    return cli_opt_error(&cli_batch_table, "give --batch DIR|LIST and -o OUTDIR (see deapfit help batch)");
  if (!strcmp(a->outdir, "-"))
    return cli_opt_error(&cli_batch_table, "-o names a directory for the parameter files, not '-'");
  return CLI_OK;
}

static int cmp_str(const void *x, const void *y) {
  return strcmp(*(char *const *)x, *(char *const *)y);
}

static int has_csv_suffix(const char *name) {
  size_t n = strlen(name);
  return n > 4 && !strcasecmp(name + n - 4, ".csv");
}

static char *join(const char *dir, const char *name) {
  size_t n = strlen(dir) + strlen(name) + 2;
  char *p = malloc(n);
  if (p) snprintf(p, n, "%s%s%s", dir, dir[strlen(dir) - 1] == '/' ? "" : "/", name);
  return p;
}

/* Appends a copy of path to *list; 0 or -1 on out of memory. */
static int push(char ***list, size_t *n, size_t *cap, const char *path, int copy) {
  if (*n == *cap) {
    size_t nc = *cap ? *cap * 2 : 16;
    char **nl = realloc(*list, nc * sizeof *nl);
    if (!nl) return -1;
    *list = nl;
    *cap = nc;
  }
  char *c = copy ? strdup(path) : (char *)path;
  if (!c) return -1;
  (*list)[(*n)++] = c;
  return 0;
}

static int read_dir(const char *dir, char ***list, size_t *n) {
  DIR *d = opendir(dir);
  if (!d) return errno;
  size_t cap = 0;
  struct dirent *de;
  int e = 0;
  while (!e && (de = readdir(d)) != NULL) {
    if (de->d_name[0] == '.' || !has_csv_suffix(de->d_name)) continue;
    char *p = join(dir, de->d_name);
    /* every NAME.csv, a FIFO, a directory or a broken link too: each is reported and counted
     * as failed (run_job), never dropped without a word */
    if (!p) e = ENOMEM;
    else if (push(list, n, &cap, p, 0)) free(p), e = ENOMEM;
  }
  closedir(d);
  if (!e && *n) qsort(*list, *n, sizeof **list, cmp_str);
  return e;
}

static int read_list(const char *path, char ***list, size_t *n) {
  FILE *f = fopen(path, "r");
  if (!f) return errno;
  size_t cap = 0;
  char line[4096];
  int e = 0;
  while (!e && fgets(line, sizeof line, f)) {
    size_t len = strlen(line);
    while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r' || line[len - 1] == ' '))
      line[--len] = '\0';
    const char *s = line;
    while (*s == ' ' || *s == '\t') s++;
    if (!*s || *s == '#') continue;
    if (push(list, n, &cap, s, 1)) e = ENOMEM;
  }
  if (ferror(f)) e = EIO;
  fclose(f);
  return e;
}

/* NAME of OUTDIR/NAME.json: the file name without its last extension. */
static char *output_for(const char *outdir, const char *input) {
  const char *slash = strrchr(input, '/');
  const char *base = slash ? slash + 1 : input;
  const char *dot = strrchr(base, '.');
  size_t len = dot && dot != base ? (size_t)(dot - base) : strlen(base);
  char *name = malloc(len + 6);
  if (!name) return NULL;
  memcpy(name, base, len);
  memcpy(name + len, ".json", 6);
  char *out = join(outdir, name);
  free(name);
  return out;
}

static int prepare_outdir(const char *outdir) {
  struct stat st;
  if (stat(outdir, &st) == 0) {
    if (S_ISDIR(st.st_mode)) return CLI_OK;
    fprintf(stderr, "deapfit: %s: -o of a batch must be a directory\n", outdir);
    return CLI_EOUTPUT;
  }
  if (mkdir(outdir, 0777) != 0) {
    fprintf(stderr, "deapfit: %s: cannot create the output directory: %s\n", outdir, strerror(errno));
    return CLI_EOUTPUT;
  }
  return CLI_OK;
}

/* Kinds, targets, and every check that can be made before any fit. */
static int plan(const batch_args *a, batch_job *jobs, size_t n) {
  for (size_t i = 0; i < n; i++) {
    const char *slash = strrchr(jobs[i].input, '/');
    const char *base = slash ? slash + 1 : jobs[i].input;
    jobs[i].kind = a->relax_match && fnmatch(a->relax_match, base, 0) == 0 ? DEAP_TEST_RELAXATION
                                                                            : DEAP_TEST_TENSILE;
    jobs[i].output = output_for(a->outdir, jobs[i].input);
    if (!jobs[i].output) return cli_out_of_memory();
    for (size_t j = 0; j < i; j++)
      if (!strcmp(jobs[j].output, jobs[i].output)) {
        fprintf(stderr, "deapfit fit --batch: '%s' and '%s' would both be written to %s; rename one\n",
                jobs[j].input, jobs[i].input, jobs[i].output);
        return CLI_EUSAGE;
      }
  }
  int rc = prepare_outdir(a->outdir);
  if (rc) return rc;
  for (size_t i = 0; i < n; i++) { /* every target, so one run lists them all */
    deap_error err;
    deap_error_clear(&err);
    if (deap_output_check(jobs[i].output, a->force, &err)) {
      cli_print_error(&err);
      rc = CLI_EOUTPUT;
    }
  }
  if (rc == CLI_EOUTPUT) fprintf(stderr, "deapfit fit --batch: nothing fitted\n");
  return rc;
}

/* Child: `fit --tensile|--relax INPUT -o OUTPUT [--force] [options]`, report to /dev/null,
 * messages into the pipe. Never returns. */
static void run_child(const batch_args *a, const batch_job *job, int err_fd) {
  int null_fd = open("/dev/null", O_WRONLY);
  if (null_fd < 0 || dup2(null_fd, STDOUT_FILENO) < 0 || dup2(err_fd, STDERR_FILENO) < 0) _exit(127);
  close(null_fd);
  close(err_fd);
  char **av = calloc((size_t)a->n_pass + 8, sizeof *av);
  if (!av) _exit(CLI_EFIT);
  int n = 0;
  av[n++] = "fit";
  av[n++] = job->kind == DEAP_TEST_RELAXATION ? "--relax" : "--tensile";
  av[n++] = job->input;
  av[n++] = "-o";
  av[n++] = job->output;
  if (a->force) av[n++] = "--force";
  for (int i = 0; i < a->n_pass; i++) av[n++] = a->pass[i];
  cli_progress_off(); /* the batch's own lines say how it goes */
  int rc = cli_fit_main(n, av, 0);
  fflush(NULL);
  _exit(rc);
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Wait until fd is readable or the deadline (s, monotonic; 0 = none) passes: 1 readable, 0 at
 * the deadline. */
static int wait_readable(int fd, double deadline) {
  for (;;) {
    int ms = -1;
    if (deadline > 0) {
      const double left = deadline - now_s();
      if (left <= 0) return 0;
      ms = left > 1e6 ? 1000000000 : (int)(left * 1e3) + 1;
    }
    struct pollfd p = {.fd = fd, .events = POLLIN};
    const int r = poll(&p, 1, ms);
    if (r > 0) return 1;
    if (r < 0 && errno != EINTR) return 1; /* let read() report it */
  }
}

/* Copy the child's messages to stderr as they come, keeping the last non-empty line, until the
 * pipe closes or the deadline (0 = none) passes. Returns 1 at the deadline. */
static int relay(int fd, char *last, size_t n, double deadline) {
  char buf[4096], line[1024];
  size_t used = 0;
  ssize_t got;
  last[0] = '\0';
  for (;;) {
    if (!wait_readable(fd, deadline)) return 1;
    if ((got = read(fd, buf, sizeof buf)) == 0) break;
    if (got < 0) {
      if (errno == EINTR) continue;
      break;
    }
    fwrite(buf, 1, (size_t)got, stderr);
    for (ssize_t i = 0; i < got; i++) {
      if (buf[i] != '\n') {
        if (used + 1 < sizeof line) line[used++] = buf[i];
        continue;
      }
      line[used] = '\0';
      if (used) snprintf(last, n, "%s", strncmp(line, "deapfit: ", 9) ? line : line + 9);
      used = 0;
    }
  }
  line[used] = '\0';
  if (used) snprintf(last, n, "%s", strncmp(line, "deapfit: ", 9) ? line : line + 9);
  fflush(stderr);
  return 0;
}

/* --file-timeout: SIGTERM (the fit removes its temporary file and stops), SIGKILL if it is still
 * there 5 s later; the child is reaped. */
static void stop_child(pid_t pid, int *status) {
  kill(pid, SIGTERM);
  const double give_up = now_s() + 5.0;
  for (;;) {
    const pid_t r = waitpid(pid, status, WNOHANG);
    if (r == pid || (r < 0 && errno != EINTR)) return;
    if (now_s() > give_up) {
      kill(pid, SIGKILL);
      while (waitpid(pid, status, 0) < 0 && errno == EINTR) {
      }
      return;
    }
    nanosleep(&(struct timespec){.tv_sec = 0, .tv_nsec = 20000000}, NULL);
  }
}

/* Nonzero (job->message set, exit 3) when the input is not a regular file: a directory, a
 * dangling link or a link loop always; a FIFO or device unless --file-timeout bounds the fit
 * (nobody may write to a FIFO: without a limit its open blocks the batch forever). */
static int special_input(const batch_args *a, batch_job *job) {
  struct stat st;
  const int found = stat(job->input, &st) == 0;
  if (found && (S_ISREG(st.st_mode) || (a->file_timeout > 0 && !S_ISDIR(st.st_mode)))) return 0;
  struct stat lst;
  deap_error err;
  deap_error_clear(&err);
  if (!found && errno == ENOENT && lstat(job->input, &lst) == 0 && S_ISLNK(lst.st_mode))
    snprintf(job->message, sizeof job->message, "%s: a symbolic link to a file that does not "
             "exist: not read", job->input);
  else if (!found)
    snprintf(job->message, sizeof job->message, "%s: cannot open the test file: %s", job->input,
             strerror(errno));
  else {
    char buf[1024];
    deap_input_regular(job->input, "test file", &err);
    snprintf(job->message, sizeof job->message, "%s%s", deap_error_format(&err, buf, sizeof buf),
             S_ISDIR(st.st_mode) ? "" : "; give --file-timeout S to read it within a limit");
  }
  job->exit_code = CLI_EINPUT;
  return 1;
}

static void run_job(const batch_args *a, batch_job *job) {
  int fds[2];
  if (special_input(a, job)) return;
  job->exit_code = CLI_EFIT;
  fflush(NULL);
  if (pipe(fds) != 0) {
    snprintf(job->message, sizeof job->message, "cannot start the fit: %s", strerror(errno));
    return;
  }
  pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    cli_set_child(0);
    run_child(a, job, fds[1]);
  }
  close(fds[1]);
  if (pid < 0) {
    close(fds[0]);
    snprintf(job->message, sizeof job->message, "cannot start the fit: %s", strerror(errno));
    return;
  }
  cli_set_child(pid);
  char last[sizeof job->message];
  const double deadline = a->file_timeout > 0 ? now_s() + a->file_timeout : 0;
  job->timed_out = relay(fds[0], last, sizeof last, deadline);
  int status = 0;
  if (job->timed_out) stop_child(pid, &status);
  close(fds[0]);
  while (!job->timed_out && waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  cli_set_child(0);
  if (job->timed_out) {
    job->exit_code = -1;
    snprintf(job->message, sizeof job->message, "timeout: the fit was stopped after %g s "
             "(--file-timeout)", a->file_timeout);
    return;
  }
  if (WIFSIGNALED(status)) {
    job->exit_code = -1;
    job->signal = WTERMSIG(status);
    snprintf(job->message, sizeof job->message, "the fit died of signal %d (%s)", job->signal,
             strsignal(job->signal));
    return;
  }
  job->exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : CLI_EFIT;
  if (job->exit_code != CLI_OK) {
    snprintf(job->message, sizeof job->message, "%s", last[0] ? last : "failed without a message");
    return;
  }
  job->params = malloc(sizeof *job->params);
  deap_error err;
  if (!job->params || deap_params_read(job->output, job->params, &err)) {
    free(job->params);
    job->params = NULL;
    job->exit_code = CLI_EOUTPUT;
    snprintf(job->message, sizeof job->message, "the parameter file written cannot be read back");
  }
}

static json_t *num_or_null(double v) { return isfinite(v) ? json_real(v) : json_null(); }

static json_t *job_json(const batch_job *j) {
  json_t *o = json_object();
  json_object_set_new(o, "input", json_string(j->input));
  json_object_set_new(o, "kind", json_string(j->kind == DEAP_TEST_RELAXATION ? "relaxation" : "tensile"));
  json_object_set_new(o, "status", json_string(j->params ? "ok" : j->timed_out ? "timeout" : "failed"));
  json_object_set_new(o, "exit_code", j->exit_code >= 0 ? json_integer(j->exit_code) : json_null());
  if (j->signal) json_object_set_new(o, "signal", json_integer(j->signal));
  json_object_set_new(o, "output", j->params ? json_string(j->output) : json_null());
  if (!j->params) {
    json_object_set_new(o, "message", json_string(j->message));
    return o;
  }
  const deap_params *p = j->params;
  json_object_set_new(o, "C10_Pa", num_or_null(p->material.C10));
  json_object_set_new(o, "C20_Pa", num_or_null(p->material.C20));
  json_object_set_new(o, "C30_Pa", num_or_null(p->material.C30));
  json_object_set_new(o, "prony_terms", json_integer(p->material.n_prony));
  json_object_set_new(o, "r2", num_or_null(p->r2));
  json_object_set_new(o, "rms_Pa", num_or_null(p->rms_Pa));
  json_object_set_new(o, "converged", json_boolean(p->converged));
  return o;
}

static void print_json(const batch_args *a, const batch_job *jobs, size_t n, size_t failed) {
  json_t *root = json_object(), *files = json_array(), *counts = json_object(), *tool = json_object();
  json_object_set_new(root, "schema", json_string(BATCH_SCHEMA));
  json_object_set_new(root, "source", json_string(a->source));
  json_object_set_new(root, "output_dir", json_string(a->outdir));
  json_object_set_new(root, "relax_match", a->relax_match ? json_string(a->relax_match) : json_null());
  for (size_t i = 0; i < n; i++) json_array_append_new(files, job_json(&jobs[i]));
  json_object_set_new(root, "files", files);
  json_object_set_new(counts, "files", json_integer((json_int_t)n));
  json_object_set_new(counts, "ok", json_integer((json_int_t)(n - failed)));
  json_object_set_new(counts, "failed", json_integer((json_int_t)failed));
  size_t timeouts = 0;
  for (size_t i = 0; i < n; i++) timeouts += jobs[i].timed_out;
  json_object_set_new(counts, "timeout", json_integer((json_int_t)timeouts));
  json_object_set_new(root, "counts", counts);
  json_object_set_new(tool, "name", json_string("deapfit"));
  json_object_set_new(tool, "version", json_string(deap_version()));
  json_object_set_new(root, "tool", tool);
  char *text = json_dumps(root, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
  if (text) printf("%s\n", text);
  free(text);
  json_decref(root);
}

static void print_text(const batch_args *a, const batch_job *jobs, size_t n, size_t failed) {
  printf("deapfit batch: %zu file%s from %s: %zu fitted, %zu failed; parameter files in %s\n", n,
         n == 1 ? "" : "s", a->source, n - failed, failed, a->outdir);
  for (size_t i = 0; i < n; i++) {
    const batch_job *j = &jobs[i];
    if (j->params)
      printf("  ok      %s (%s) -> %s: C10 %.6g kPa, %d Prony term%s, R^2 %.6f%s\n", j->input,
             j->kind == DEAP_TEST_RELAXATION ? "relaxation" : "tensile", j->output,
             j->params->material.C10 / 1e3, j->params->material.n_prony,
             j->params->material.n_prony == 1 ? "" : "s", j->params->r2,
             j->params->converged ? "" : ", NOT CONVERGED");
    else if (j->timed_out)
      printf("  TIMEOUT %s: %s\n", j->input, j->message);
    else if (j->signal)
      printf("  FAILED  %s: %s\n", j->input, j->message);
    else
      printf("  FAILED  %s (exit %d): %s\n", j->input, j->exit_code, j->message);
  }
}

/* Inputs from DIR or LIST; an exit code. */
static int collect(const char *source, char ***list, size_t *n) {
  struct stat st;
  int e = stat(source, &st) != 0 ? errno : 0;
  if (!e) e = S_ISDIR(st.st_mode) ? read_dir(source, list, n) : read_list(source, list, n);
  if (e) {
    fprintf(stderr, "deapfit: %s: cannot read the batch's inputs: %s\n", source, strerror(e));
    return CLI_EINPUT;
  }
  if (*n == 0) {
    fprintf(stderr, "deapfit: %s: no input files (%s)\n", source,
            S_ISDIR(st.st_mode) ? "no *.csv in the directory" : "the list names none");
    return CLI_EINPUT;
  }
  return CLI_OK;
}

static int run_all(const batch_args *a, batch_job *jobs, size_t n) {
  size_t failed = 0;
  for (size_t i = 0; i < n; i++) {
    run_job(a, &jobs[i]);
    failed += jobs[i].params == NULL;
    int sig = jobs[i].timed_out ? 0 : jobs[i].signal;
    if (sig == SIGINT || sig == SIGTERM || sig == SIGHUP || sig == SIGQUIT) {
      /* interrupted, not a bad file: stop as the fit did */
      signal(sig, SIG_DFL);
      raise(sig);
    }
    if (jobs[i].exit_code == CLI_EUSAGE) {
      fprintf(stderr, "deapfit fit --batch: the fit options are wrong for %s; batch stopped\n",
              jobs[i].input);
      return CLI_EUSAGE;
    }
  }
  if (a->json) print_json(a, jobs, n, failed);
  else print_text(a, jobs, n, failed);
  return failed ? CLI_EBATCH : CLI_OK;
}

int cli_batch_main(int argc, char **argv) {
  batch_args a = {0};
  char **inputs = NULL;
  size_t n = 0;
  batch_job *jobs = NULL;
  int rc = parse_args(argc, argv, &a);
  if (rc == CLI_OPT_HELP_SHOWN) rc = CLI_OK;
  else if (!rc && !(rc = collect(a.source, &inputs, &n))) {
    jobs = calloc(n, sizeof *jobs);
    if (!jobs) rc = cli_out_of_memory();
    for (size_t i = 0; jobs && i < n; i++) jobs[i].input = inputs[i];
    if (!rc && !(rc = plan(&a, jobs, n))) rc = run_all(&a, jobs, n);
  }
  for (size_t i = 0; jobs && i < n; i++) {
    free(jobs[i].output);
    free(jobs[i].params);
  }
  for (size_t i = 0; i < n; i++) free(inputs[i]);
  free(inputs);
  free(jobs);
  free(a.pass);
  return rc;
}
