/* The deapfit command under interruption and in batches, run as a child process (fork/exec,
 * argv arrays, no shell) in a fresh temporary directory per test:
 *  - SIGINT, SIGTERM, SIGHUP while `synth --points N -o big.csv` writes: the process dies of that
 *    signal (status 130, 143, 129 in a shell) and leaves neither the temporary nor big.csv;
 *    SIGKILL leaves only ".big.csv.deapfit-tmp.PID", which a later run ignores; a file-size limit
 *    (SIGXFSZ) is a write error with exit 5 and nothing left;
 *  - every output is checked before the work: an existing -o with a bad input exits 5, not 3;
 *    a FIFO is refused and stays a FIFO; a dangling link gets its own message;
 *  - `fit --batch DIR|LIST -o OUTDIR`: one parameter file per good input, byte-identical to the
 *    single-file command's, a summary (text and JSON) naming each failure, exit 7 when any file
 *    failed; targets checked before any fit; and the JSON summary and every file byte-identical
 *    for 1 and 2 threads. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <jansson.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define SAMPLE_DIR DEAP_SOURCE_DIR "/datasets/vhb4910-synthetic"
#define TRUTH SAMPLE_DIR "/truth-params.json"

typedef struct env {
  char *dir; /* the program's working directory */
  char *cap; /* its captured stdout and stderr */
} env;

typedef struct run {
  int rc;     /* exit status, or -1 when killed */
  int signal; /* the signal that ended it, else 0 */
  char *out, *err;
} run;

static int setup(void **state) {
  env *e = calloc(1, sizeof *e);
  if (!e || !(e->dir = tu_tempdir()) || !(e->cap = tu_tempdir())) return -1;
  *state = e;
  return 0;
}

static int teardown(void **state) {
  env *e = *state;
  tu_rmtree(e->dir);
  tu_rmtree(e->cap);
  free(e->dir);
  free(e->cap);
  free(e);
  return 0;
}

/* The whole file, "" when it cannot be read. */
static char *slurp(const char *path) {
  char *text = tu_read_file(path);
  return text ? text : calloc(1, 1);
}

static void in_dir(const env *e, const char *name, char *out, size_t n) {
  snprintf(out, n, "%s/%s", e->dir, name);
}

/* Start `deapfit ARGV...` (NULL-terminated) in e->dir; fsize_limit > 0 sets RLIMIT_FSIZE. */
static pid_t start(const env *e, long fsize_limit, const char *const *argv) {
  char outp[1024], errp[1024];
  snprintf(outp, sizeof outp, "%s/stdout", e->cap);
  snprintf(errp, sizeof errp, "%s/stderr", e->cap);
  fflush(NULL);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    int o = open(outp, O_WRONLY | O_CREAT | O_TRUNC, 0644), r = open(errp, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (o < 0 || r < 0 || dup2(o, 1) < 0 || dup2(r, 2) < 0 || chdir(e->dir) != 0) _exit(120);
    if (fsize_limit > 0) {
      struct rlimit rl = {(rlim_t)fsize_limit, (rlim_t)fsize_limit};
      if (setrlimit(RLIMIT_FSIZE, &rl) != 0) _exit(121);
    }
    const char *av[64] = {DEAP_CLI};
    for (int i = 0; argv[i] && i < 62; i++) av[i + 1] = argv[i];
    execv(DEAP_CLI, (char *const *)av);
    _exit(122);
  }
  return pid;
}

static run finish(const env *e, pid_t pid) {
  int status;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  run r = {WIFEXITED(status) ? WEXITSTATUS(status) : -1, WIFSIGNALED(status) ? WTERMSIG(status) : 0, NULL, NULL};
  char p[1024];
  snprintf(p, sizeof p, "%s/stdout", e->cap);
  r.out = slurp(p);
  snprintf(p, sizeof p, "%s/stderr", e->cap);
  r.err = slurp(p);
  return r;
}

#define DEAPFIT(e, ...) finish((e), start((e), 0, (const char *const[]){__VA_ARGS__, NULL}))

static void run_free(run *r) {
  free(r->out);
  free(r->err);
}

#define EXPECT_RC(r, want, what)                                                               \
  do {                                                                                         \
    if ((r).rc != (want))                                                                      \
      fail_msg("%s: exit %d (signal %d), expected %d; stderr: %.800s", (what), (r).rc,         \
               (r).signal, (want), (r).err);                                                   \
  } while (0)

#define EXPECT_SUBSTR(hay, needle, what)                                                       \
  do {                                                                                         \
    if (!strstr((hay), (needle))) fail_msg("%s: '%s' not in: %.1200s", (what), (needle), (hay)); \
  } while (0)

/* The names in dir containing the temporary tag; the first goes to first. */
static int temps_in(const char *dir, char *first, size_t n) {
  DIR *d = opendir(dir);
  assert_non_null(d);
  int count = 0;
  struct dirent *de;
  while ((de = readdir(d)) != NULL)
    if (strstr(de->d_name, ".deapfit-tmp.") && count++ == 0 && first) snprintf(first, n, "%s", de->d_name);
  closedir(d);
  return count;
}

static int exists(const char *path) {
  struct stat st;
  return lstat(path, &st) == 0;
}

static void sleep_ms(long ms) {
  struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
  nanosleep(&ts, NULL);
}

/* Start a large synth and wait (up to 120 s) until its temporary exists. */
static pid_t start_big_synth(const env *e, const char *points) {
  pid_t pid = start(e, 0, (const char *const[]){"synth", TRUTH, "--points", points, "-o", "big.csv", NULL});
  for (int i = 0; i < 2400 && temps_in(e->dir, NULL, 0) == 0; i++) sleep_ms(50);
  if (temps_in(e->dir, NULL, 0) == 0) {
    kill(pid, SIGKILL);
    fail_msg("synth never created its temporary");
  }
  sleep_ms(200); /* well into the writing */
  return pid;
}

static const char *big_points(void) { return tu_sanitized() ? "300000" : "2000000"; }

static void test_signals_remove_the_temporary(void **state) {
  env *e = *state;
  static const int sigs[] = {SIGINT, SIGTERM, SIGHUP};
  char big[1024];
  in_dir(e, "big.csv", big, sizeof big);
  for (size_t s = 0; s < 3; s++) {
    pid_t pid = start_big_synth(e, big_points());
    assert_int_equal(kill(pid, sigs[s]), 0);
    run r = finish(e, pid);
    if (r.signal != sigs[s]) fail_msg("signal %d: ended with exit %d / signal %d", sigs[s], r.rc, r.signal);
    char left[256] = "";
    if (temps_in(e->dir, left, sizeof left)) fail_msg("signal %d left %s", sigs[s], left);
    assert_false(exists(big));
    run_free(&r);
  }
}

/* SIGKILL cannot be caught: what it leaves is named .big.csv.deapfit-tmp.PID and is in nobody's
 * way (the next run writes big.csv beside it). */
static void test_sigkill_leftover_is_recognisable(void **state) {
  env *e = *state;
  pid_t pid = start_big_synth(e, big_points());
  assert_int_equal(kill(pid, SIGKILL), 0);
  run r = finish(e, pid);
  assert_int_equal(r.signal, SIGKILL);
  run_free(&r);
  char left[256], want[256], big[1024];
  assert_int_equal(temps_in(e->dir, left, sizeof left), 1);
  snprintf(want, sizeof want, ".big.csv.deapfit-tmp.%ld", (long)pid);
  assert_string_equal(left, want);
  in_dir(e, "big.csv", big, sizeof big);
  assert_false(exists(big));
  r = DEAPFIT(e, "synth", TRUTH, "--points", "50", "-o", "big.csv");
  EXPECT_RC(r, 0, "synth after a SIGKILL");
  assert_true(exists(big));
  run_free(&r);
}

static void test_file_size_limit_is_a_write_error(void **state) {
  env *e = *state;
  run r = finish(e, start(e, 1 << 20, (const char *const[]){"synth", TRUTH, "--points", "200000", "-o", "x.csv", NULL}));
  EXPECT_RC(r, 5, "synth past RLIMIT_FSIZE");
  EXPECT_SUBSTR(r.err, "x.csv: write failed (File too large); nothing was written", "the message");
  assert_int_equal(temps_in(e->dir, NULL, 0), 0);
  char x[1024];
  in_dir(e, "x.csv", x, sizeof x);
  assert_false(exists(x));
  run_free(&r);
}

static void spit(const char *path, const char *text) {
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  fputs(text, f);
  assert_int_equal(fclose(f), 0);
}

/* An existing output stops the command before it reads anything: with a bad input file as well,
 * the exit is 5 (output), not 3 (input). */
static void test_outputs_checked_before_the_work(void **state) {
  env *e = *state;
  char p[1024];
  in_dir(e, "bad.csv", p, sizeof p);
  spit(p, "stretch,stress [Pa]\n1,0\nx,1\n");
  in_dir(e, "out.json", p, sizeof p);
  spit(p, "keep me\n");
  run r = DEAPFIT(e, "fit", "--tensile", "bad.csv", "-o", "out.json");
  EXPECT_RC(r, 5, "fit with an existing -o");
  EXPECT_SUBSTR(r.err, "out.json: output file exists", "fit");
  run_free(&r);
  r = DEAPFIT(e, "bad.csv", "-o", "out.json", "--no-simulate");
  EXPECT_RC(r, 5, "main job with an existing -o");
  run_free(&r);
  r = DEAPFIT(e, "simulate", TRUTH, "--trajectory", "out.json");
  EXPECT_RC(r, 5, "simulate --trajectory existing");
  run_free(&r);
  r = DEAPFIT(e, "fit", "--tensile", "bad.csv", "-o", "out.json", "--force");
  EXPECT_RC(r, 3, "with --force the bad input is what fails");
  run_free(&r);
  char *kept = slurp(p);
  assert_string_equal(kept, "keep me\n");
  free(kept);

  in_dir(e, "fifo", p, sizeof p);
  assert_int_equal(mkfifo(p, 0600), 0);
  r = DEAPFIT(e, "synth", TRUTH, "--points", "20", "-o", "fifo", "--force");
  EXPECT_RC(r, 5, "synth -o FIFO --force");
  EXPECT_SUBSTR(r.err, "fifo: is a FIFO (named pipe): deapfit writes regular files only", "FIFO");
  struct stat st;
  assert_int_equal(lstat(p, &st), 0);
  assert_true(S_ISFIFO(st.st_mode));
  run_free(&r);

  in_dir(e, "link.csv", p, sizeof p);
  assert_int_equal(symlink("nowhere.csv", p), 0);
  r = DEAPFIT(e, "synth", TRUTH, "--points", "20", "-o", "link.csv");
  EXPECT_RC(r, 5, "synth -o dangling-link");
  EXPECT_SUBSTR(r.err, "is a symbolic link to 'nowhere.csv', which does not exist", "dangling link");
  if (strstr(r.err, "appeared")) fail_msg("wrong message: %s", r.err);
  run_free(&r);
}

/* A --plot directory that already holds figures stops the main command before it reads any
 * input (a missing input file then is not what fails: exit 5, not 3), with nothing written: no
 * parameter file, no figure, no temporary. A --plot path that is a file, or whose parent does
 * not exist, is refused the same way; with --force the missing input is what fails. */
static void test_plot_dir_checked_before_the_work(void **state) {
  env *e = *state;
  char p[1024];
  in_dir(e, "figs", p, sizeof p);
  assert_int_equal(mkdir(p, 0777), 0);
  in_dir(e, "figs/index.html", p, sizeof p);
  spit(p, "<html>old</html>\n");
  run r = DEAPFIT(e, "missing.csv", "-o", "new.json", "--plot", "figs");
  EXPECT_RC(r, 5, "main job with an existing --plot directory");
  EXPECT_SUBSTR(r.err, "figs: the directory exists and holds index.html", "the message");
  EXPECT_SUBSTR(r.err, "use --force", "says how to replace");
  if (strstr(r.err, "missing.csv")) fail_msg("the input was read first: %s", r.err);
  run_free(&r);
  char *kept = slurp(p);
  assert_string_equal(kept, "<html>old</html>\n");
  free(kept);
  in_dir(e, "new.json", p, sizeof p);
  assert_false(exists(p));
  in_dir(e, "figs", p, sizeof p);
  assert_int_equal(temps_in(p, NULL, 0), 0);
  assert_int_equal(temps_in(e->dir, NULL, 0), 0);
  size_t entries = 0;
  DIR *d = opendir(p);
  assert_non_null(d);
  for (struct dirent *de; (de = readdir(d));) entries += de->d_name[0] != '.';
  closedir(d);
  assert_int_equal(entries, 1); /* index.html alone */

  r = DEAPFIT(e, "fit", "--tensile", "missing.csv", "-o", "new.json", "--plot", "figs");
  EXPECT_RC(r, 5, "fit with an existing --plot directory");
  run_free(&r);
  in_dir(e, "plain", p, sizeof p);
  spit(p, "not a directory\n");
  r = DEAPFIT(e, "missing.csv", "--plot", "plain");
  EXPECT_RC(r, 5, "--plot naming a file");
  EXPECT_SUBSTR(r.err, "plain: exists and is not a directory", "file");
  run_free(&r);
  r = DEAPFIT(e, "missing.csv", "--plot", "no/such/dir");
  EXPECT_RC(r, 5, "--plot without its parent");
  EXPECT_SUBSTR(r.err, "is not a writable directory", "parent");
  run_free(&r);
  r = DEAPFIT(e, "missing.csv", "--plot", "figs", "--force");
  EXPECT_RC(r, 3, "with --force the missing input is what fails");
  run_free(&r);
  r = DEAPFIT(e, "missing.csv", "--plot", "empty-new");
  EXPECT_RC(r, 3, "a --plot directory still to be made is fine");
  run_free(&r);
}

/* Progress (stderr): silent by default when stderr is not a terminal (a pipe here), whole lines
 * naming each long stage with --progress, silent again with --quiet; stdout the same in all
 * three. */
static void test_progress_lines(void **state) {
  env *e = *state;
  const char *t = SAMPLE_DIR "/tensile.csv", *x = SAMPLE_DIR "/relax.csv";
  run quiet_by_default = DEAPFIT(e, t, x, "--no-simulate", "--prony-terms", "1");
  EXPECT_RC(quiet_by_default, 0, "main job, stderr a pipe");
  assert_string_equal(quiet_by_default.err, "");
  run r = DEAPFIT(e, t, x, "--no-simulate", "--prony-terms", "1", "--progress");
  EXPECT_RC(r, 0, "main job --progress");
  EXPECT_SUBSTR(r.err, "deapfit: reading files   0%", "reading");
  EXPECT_SUBSTR(r.err, "deapfit: fitting every row", "the all-rows fit");
  EXPECT_SUBSTR(r.err, "deapfit: leave-one-file-out folds", "the folds");
  EXPECT_SUBSTR(r.err, "deapfit: block bootstrap of the parameters: done in", "the bootstrap");
  if (strchr(r.err, '\r')) fail_msg("carriage return in the lines of a pipe: %s", r.err);
  /* every line of stderr is a whole progress line */
  for (const char *l = r.err; *l; l = strchr(l, '\n') + 1) {
    if (strncmp(l, "deapfit: ", 9) || !strchr(l, '\n')) fail_msg("not a whole progress line: %s", l);
  }
  /* the report does not change (but for the time the folds took) */
  const char *a = strstr(r.out, "Parameters"), *b = strstr(quiet_by_default.out, "Parameters");
  assert_non_null(a);
  assert_non_null(b);
  assert_memory_equal(a, b, 400);
  run_free(&r);
  r = DEAPFIT(e, t, x, "--no-simulate", "--prony-terms", "1", "--progress", "--quiet");
  EXPECT_RC(r, 0, "--quiet wins");
  assert_string_equal(r.err, "");
  run_free(&r);
  run_free(&quiet_by_default);
}

/* ---- batches ---- */

/* in/: two tensile tests, one relaxation test (small, from the truth), a bad file, a hidden
 * CSV, a leftover temporary and a non-CSV file (the last three are not inputs). */
static void make_batch_inputs(const env *e) {
  char p[1024];
  in_dir(e, "in", p, sizeof p);
  assert_int_equal(mkdir(p, 0777), 0);
  run r = DEAPFIT(e, "synth", TRUTH, "--points", "120", "--seed", "3", "--noise-rel", "0.003", "-o", "in/a.csv");
  EXPECT_RC(r, 0, "synth a");
  run_free(&r);
  r = DEAPFIT(e, "synth", TRUTH, "--points", "150", "--seed", "4", "--noise-rel", "0.003", "-o", "in/c.csv");
  EXPECT_RC(r, 0, "synth c");
  run_free(&r);
  r = DEAPFIT(e, "synth", TRUTH, "--protocol", "relaxation", "--stretch-max", "3", "--ramp-time", "2",
              "--hold-time", "300", "--points", "300", "--seed", "5", "--noise-rel", "0.003", "-o", "in/d_relax.csv");
  EXPECT_RC(r, 0, "synth d_relax");
  run_free(&r);
  in_dir(e, "in/b.csv", p, sizeof p);
  spit(p, "stretch,stress [Pa]\n1,0\n1.1,x\n");
  in_dir(e, "in/.hidden.csv", p, sizeof p);
  spit(p, "junk\n");
  in_dir(e, "in/.a.csv.deapfit-tmp.12345", p, sizeof p);
  spit(p, "half a file\n");
  in_dir(e, "in/notes.txt", p, sizeof p);
  spit(p, "not an input\n");
}

static json_t *parse_json(const char *text) {
  json_error_t je;
  json_t *j = json_loads(text, 0, &je);
  if (!j) fail_msg("not JSON (%s): %.400s", je.text, text);
  return j;
}

static void expect_same_file(const env *e, const char *a, const char *b) {
  char pa[1024], pb[1024];
  in_dir(e, a, pa, sizeof pa);
  in_dir(e, b, pb, sizeof pb);
  char *ta = slurp(pa), *tb = slurp(pb);
  if (!ta[0] || strcmp(ta, tb) != 0) fail_msg("%s and %s differ (or are empty)", a, b);
  free(ta);
  free(tb);
}

static void test_batch_dir(void **state) {
  env *e = *state;
  make_batch_inputs(e);
  run r = DEAPFIT(e, "fit", "--batch", "in", "-o", "out", "--relax-match", "*relax*");
  EXPECT_RC(r, 7, "batch with one bad file");
  EXPECT_SUBSTR(r.out, "deapfit batch: 4 files from in: 3 fitted, 1 failed; parameter files in out", "summary");
  EXPECT_SUBSTR(r.out, "  ok      in/a.csv (tensile) -> out/a.json", "summary a");
  EXPECT_SUBSTR(r.out, "  FAILED  in/b.csv (exit 3): in/b.csv:3:2", "summary b");
  EXPECT_SUBSTR(r.out, "  ok      in/d_relax.csv (relaxation) -> out/d_relax.json", "summary d");
  EXPECT_SUBSTR(r.err, "in/b.csv:3:2", "the fit's own message on stderr");
  run_free(&r);
  char p[1024];
  in_dir(e, "out", p, sizeof p);
  assert_int_equal(temps_in(p, NULL, 0), 0);
  static const char *const absent[] = {"out/b.json", "out/.hidden.json", "out/notes.json", "out/.a.json"};
  for (size_t i = 0; i < 4; i++) {
    in_dir(e, absent[i], p, sizeof p);
    if (exists(p)) fail_msg("%s written", absent[i]);
  }
  /* each file is what the single-file command writes */
  r = DEAPFIT(e, "fit", "--tensile", "in/a.csv", "-o", "single_a.json");
  EXPECT_RC(r, 0, "single a");
  run_free(&r);
  r = DEAPFIT(e, "fit", "--relax", "in/d_relax.csv", "-o", "single_d.json");
  EXPECT_RC(r, 0, "single d");
  run_free(&r);
  expect_same_file(e, "out/a.json", "single_a.json");
  expect_same_file(e, "out/d_relax.json", "single_d.json");

  /* a second run: every target exists, nothing is fitted or touched */
  in_dir(e, "out/a.json", p, sizeof p);
  struct stat before, after;
  assert_int_equal(stat(p, &before), 0);
  r = DEAPFIT(e, "fit", "--batch", "in", "-o", "out", "--relax-match", "*relax*");
  EXPECT_RC(r, 5, "batch over existing outputs");
  EXPECT_SUBSTR(r.err, "out/a.json: output file exists", "a listed");
  EXPECT_SUBSTR(r.err, "out/c.json: output file exists", "c listed");
  EXPECT_SUBSTR(r.err, "nothing fitted", "nothing fitted");
  assert_int_equal(stat(p, &after), 0);
  assert_true(before.st_mtime == after.st_mtime && before.st_ino == after.st_ino);
  run_free(&r);

  /* --json, --force */
  r = DEAPFIT(e, "fit", "--batch", "in", "-o", "out", "--relax-match", "*relax*", "--json", "--force");
  EXPECT_RC(r, 7, "batch --json");
  json_t *j = parse_json(r.out);
  assert_string_equal(json_string_value(json_object_get(j, "schema")), "deapfit.batch/1");
  json_t *counts = json_object_get(j, "counts"), *files = json_object_get(j, "files");
  assert_int_equal(json_integer_value(json_object_get(counts, "files")), 4);
  assert_int_equal(json_integer_value(json_object_get(counts, "failed")), 1);
  json_t *b = json_array_get(files, 1);
  assert_string_equal(json_string_value(json_object_get(b, "input")), "in/b.csv");
  assert_string_equal(json_string_value(json_object_get(b, "status")), "failed");
  assert_int_equal(json_integer_value(json_object_get(b, "exit_code")), 3);
  assert_true(json_is_null(json_object_get(b, "output")));
  EXPECT_SUBSTR(json_string_value(json_object_get(b, "message")), "in/b.csv:3:2", "JSON message");
  json_t *a = json_array_get(files, 0);
  assert_string_equal(json_string_value(json_object_get(a, "status")), "ok");
  char ap[1024];
  in_dir(e, "out/a.json", ap, sizeof ap);
  json_t *afile = json_load_file(ap, 0, NULL);
  assert_non_null(afile);
  double c10 = json_number_value(json_object_get(json_object_get(json_object_get(afile, "yeoh"), "C10"), "value"));
  assert_true(json_number_value(json_object_get(a, "C10_Pa")) == c10);
  assert_string_equal(json_string_value(json_object_get(json_array_get(files, 3), "kind")), "relaxation");
  json_decref(afile);
  json_decref(j);
  run_free(&r);
}

static void test_batch_list_and_refusals(void **state) {
  env *e = *state;
  make_batch_inputs(e);
  char p[1024];
  in_dir(e, "list.txt", p, sizeof p);
  spit(p, "# inputs\n\nin/a.csv\n  in/b.csv  \n");
  run r = DEAPFIT(e, "fit", "--batch", "list.txt", "-o", "out");
  EXPECT_RC(r, 7, "batch from a list");
  EXPECT_SUBSTR(r.out, "2 files from list.txt: 1 fitted, 1 failed", "list summary");
  run_free(&r);
  r = DEAPFIT(e, "fit", "--tensile", "in/a.csv", "-o", "single_a.json");
  EXPECT_RC(r, 0, "single a");
  run_free(&r);
  expect_same_file(e, "out/a.json", "single_a.json");

  in_dir(e, "in2", p, sizeof p);
  assert_int_equal(mkdir(p, 0777), 0);
  in_dir(e, "list2.txt", p, sizeof p);
  spit(p, "in/a.csv\nin2/a.csv\n");
  r = DEAPFIT(e, "fit", "--batch", "list2.txt", "-o", "out3");
  EXPECT_RC(r, 2, "two inputs, one NAME");
  EXPECT_SUBSTR(r.err, "would both be written to out3/a.json", "duplicate NAME");
  run_free(&r);
  r = DEAPFIT(e, "fit", "--batch", "in2", "-o", "out3");
  EXPECT_RC(r, 3, "no CSV in the directory");
  EXPECT_SUBSTR(r.err, "no *.csv", "empty dir");
  run_free(&r);
  r = DEAPFIT(e, "fit", "--batch", "in", "-o", "out4", "--bogus");
  EXPECT_RC(r, 2, "an unknown fit option stops the batch before any fit");
  EXPECT_SUBSTR(r.err, "deapfit fit --batch: unknown option '--bogus'", "the table's usage message");
  run_free(&r);
  r = DEAPFIT(e, "fit", "--batch", "in", "-o", "out4", "--max-rows", "2");
  EXPECT_RC(r, 2, "a fit option the fit refuses stops the batch");
  EXPECT_SUBSTR(r.err, "--max-rows 2 cannot be honoured", "the fit's usage message");
  EXPECT_SUBSTR(r.err, "batch stopped", "stopped");
  run_free(&r);
  r = DEAPFIT(e, "fit", "--batch", "in", "-o", "out4", "--tensile", "in/a.csv");
  EXPECT_RC(r, 2, "--tensile in a batch");
  run_free(&r);
  r = DEAPFIT(e, "help", "batch");
  EXPECT_RC(r, 0, "help batch");
  EXPECT_SUBSTR(r.out, "--relax-match GLOB", "help batch");
  run_free(&r);
}

/* --file-timeout: a FIFO nobody writes to (its fit blocks in open) is stopped after 1 s and
 * reported as "timeout" (text and JSON); the files after it are fitted; exit 7; the whole batch
 * well under the time the hang would take. A bad value is a usage error. */
static void test_batch_file_timeout(void **state) {
  env *e = *state;
  make_batch_inputs(e);
  char p[1024];
  in_dir(e, "in/hang.csv", p, sizeof p);
  assert_int_equal(mkfifo(p, 0600), 0);
  in_dir(e, "list.txt", p, sizeof p);
  spit(p, "in/a.csv\nin/hang.csv\nin/c.csv\n");
  struct timespec t0, t1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  run r = DEAPFIT(e, "fit", "--batch", "list.txt", "-o", "out", "--file-timeout", "1", "--json");
  clock_gettime(CLOCK_MONOTONIC, &t1);
  EXPECT_RC(r, 7, "batch with a hanging file");
  const double wall = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
  if (!(wall < 60)) fail_msg("batch took %.1f s", wall);
  json_t *j = parse_json(r.out);
  json_t *files = json_object_get(j, "files");
  assert_int_equal(json_array_size(files), 3);
  const char *want[3] = {"ok", "timeout", "ok"};
  for (size_t i = 0; i < 3; i++) {
    const char *st = json_string_value(json_object_get(json_array_get(files, i), "status"));
    if (!st || strcmp(st, want[i])) fail_msg("file %zu: status %s, expected %s", i, st ? st : "?", want[i]);
  }
  EXPECT_SUBSTR(json_string_value(json_object_get(json_array_get(files, 1), "message")),
                "timeout: the fit was stopped after 1 s", "timeout message");
  assert_int_equal(json_integer_value(json_object_get(json_object_get(j, "counts"), "timeout")), 1);
  json_decref(j);
  run_free(&r);
  in_dir(e, "out/hang.json", p, sizeof p);
  assert_false(exists(p));
  assert_int_equal(temps_in(e->dir, NULL, 0) + 0, 0);
  r = DEAPFIT(e, "fit", "--batch", "list.txt", "-o", "out2", "--file-timeout", "1");
  EXPECT_RC(r, 7, "text summary");
  EXPECT_SUBSTR(r.out, "  TIMEOUT in/hang.csv: timeout: the fit was stopped after 1 s", "text timeout");
  run_free(&r);
  r = DEAPFIT(e, "fit", "--batch", "list.txt", "-o", "out3", "--file-timeout", "0");
  EXPECT_RC(r, 2, "--file-timeout 0");
  run_free(&r);
}

/* The batch's summary and files do not depend on the thread count (the auto Prony search of
 * the relaxation file runs its term counts on threads). */
static void test_batch_summary_is_deterministic(void **state) {
  env *e = *state;
  make_batch_inputs(e);
  char *first = NULL, p[1024];
  char *files[3] = {NULL, NULL, NULL};
  static const char *const names[3] = {"out/a.json", "out/c.json", "out/d_relax.json"};
  static const char *const threads[2] = {"1", "2"};
  for (int t = 0; t < 2; t++) {
    run r = DEAPFIT(e, "fit", "--batch", "in", "-o", "out", "--relax-match", "*relax*", "--json",
                    "--force", "--threads", threads[t]);
    EXPECT_RC(r, 7, "batch");
    if (!first) {
      first = strdup(r.out);
    } else if (strcmp(first, r.out) != 0) {
      fail_msg("summary differs for %s threads:\n%s\n---\n%s", threads[t], first, r.out);
    }
    for (int i = 0; i < 3; i++) {
      in_dir(e, names[i], p, sizeof p);
      char *text = slurp(p);
      if (!files[i]) files[i] = text;
      else {
        if (strcmp(files[i], text) != 0) fail_msg("%s differs for %s threads", names[i], threads[t]);
        free(text);
      }
    }
    run_free(&r);
  }
  free(first);
  for (int i = 0; i < 3; i++) free(files[i]);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_signals_remove_the_temporary, setup, teardown),
      cmocka_unit_test_setup_teardown(test_sigkill_leftover_is_recognisable, setup, teardown),
      cmocka_unit_test_setup_teardown(test_file_size_limit_is_a_write_error, setup, teardown),
      cmocka_unit_test_setup_teardown(test_outputs_checked_before_the_work, setup, teardown),
      cmocka_unit_test_setup_teardown(test_plot_dir_checked_before_the_work, setup, teardown),
      cmocka_unit_test_setup_teardown(test_progress_lines, setup, teardown),
      cmocka_unit_test_setup_teardown(test_batch_dir, setup, teardown),
      cmocka_unit_test_setup_teardown(test_batch_list_and_refusals, setup, teardown),
      cmocka_unit_test_setup_teardown(test_batch_file_timeout, setup, teardown),
      cmocka_unit_test_setup_teardown(test_batch_summary_is_deterministic, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
