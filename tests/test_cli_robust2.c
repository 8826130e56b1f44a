/* The deapfit command on issue 24's command-line items (robustness, second pass), run as a child
 * process (fork/exec, argv arrays, no shell, its own process group killed after a time limit:
 * a hang is a failure, not a stuck test) in a fresh temporary directory per test:
 *  - an output that is one of the inputs (the same inode: the file itself, a hard link, a
 *    symbolic link to it) is refused with --force too, exit 5, the input byte-identical, in fit,
 *    the main command, predict, export, synth, simulate and refit;
 *  - FIFOs never block: a FIFO named *.json in the literature directory is skipped with a
 *    warning by `check --list` and `check`; `check --against FIFO` and `refit FIFO` exit 3; a
 *    refit whose recorded input became a FIFO exits 3 before the fit; in a batch (DIR or LIST) a
 *    FIFO, a directory named *.csv, a link loop and a dangling link are failed entries, counted;
 *  - the literature listing warns about unparsable sets (naming the file), says nothing of a
 *    file of another schema, and has no fixed cut (41 sets listed, by name);
 *  - options no longer ignored (check --stretch-max <= 1, synth --no-stretch outside
 *    relaxation), a JSON file read as CSV named as JSON, a bad --scene found before the fit,
 *    predict silent on stdout before a bad input, a too-short fit naming its file. */
#include "cli_fixture.h" /* setup/teardown: a working and a capture directory; spit */

#include <fcntl.h>
#include <jansson.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define LITERATURE DEAP_SOURCE_DIR "/datasets/literature"
#define TIME_LIMIT_S 60 /* far above any of these runs (each well under 10 s): a hang */

typedef cli_env env; /* dir: the program's working directory; cap: its stdout and stderr */

typedef struct run {
  int rc;   /* exit status, or -1 when killed */
  int hung; /* killed at the time limit */
  char *out, *err;
} run;

static char *slurp(const char *path) {
  char *text = tu_read_file(path);
  return text ? text : calloc(1, 1);
}

/* `deapfit ARGV...` (NULL-terminated) in e->dir, DEAPFIT_LITERATURE_DIR = lit when not NULL,
 * killed after TIME_LIMIT_S. */
static run deapfit(const env *e, const char *lit, const char *const *argv) {
  char outp[1024], errp[1024];
  snprintf(outp, sizeof outp, "%s/stdout", e->cap);
  snprintf(errp, sizeof errp, "%s/stderr", e->cap);
  fflush(NULL);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    int o = open(outp, O_WRONLY | O_CREAT | O_TRUNC, 0644), r = open(errp, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (o < 0 || r < 0 || dup2(o, 1) < 0 || dup2(r, 2) < 0 || chdir(e->dir) != 0) _exit(120);
    if (setpgid(0, 0) != 0) _exit(123); /* its own group: a hang is killed with its children */
    if (lit && setenv("DEAPFIT_LITERATURE_DIR", lit, 1) != 0) _exit(121);
    const char *av[64] = {DEAP_CLI};
    for (int i = 0; argv[i] && i < 62; i++) av[i + 1] = argv[i];
    execv(DEAP_CLI, (char *const *)av);
    _exit(122);
  }
  run r = {.rc = -1};
  int status = 0;
  for (int waited_ms = 0;; waited_ms += 20) {
    const pid_t w = waitpid(pid, &status, WNOHANG);
    assert_true(w >= 0);
    if (w == pid) break;
    if (waited_ms > TIME_LIMIT_S * 1000) {
      kill(-pid, SIGKILL);
      assert_int_equal(waitpid(pid, &status, 0), pid);
      r.hung = 1;
      break;
    }
    const struct timespec ts = {0, 20000000L};
    nanosleep(&ts, NULL);
  }
  if (!r.hung && WIFEXITED(status)) r.rc = WEXITSTATUS(status);
  r.out = slurp(outp);
  r.err = slurp(errp);
  return r;
}

#define DEAPFIT(e, lit, ...) deapfit((e), (lit), (const char *const[]){__VA_ARGS__, NULL})

static void run_free(run *r) {
  free(r->out);
  free(r->err);
}

/* cli_fixture.h's EXPECT_RC, plus the hang this runner can report */
#undef EXPECT_RC
#define EXPECT_RC(r, want, what)                                                               \
  do {                                                                                         \
    if ((r).hung) fail_msg("%s: still running after %d s (a hang)", (what), TIME_LIMIT_S);     \
    if ((r).rc != (want))                                                                      \
      fail_msg("%s: exit %d, expected %d; stderr: %.800s", (what), (r).rc, (want), (r).err);   \
  } while (0)

static void in_dir(const env *e, const char *name, char *out, size_t n) {
  snprintf(out, n, "%s/%s", e->dir, name);
}

static void copy(const char *from, const char *to) {
  size_t n = 0;
  char *text = tu_read_file_len(from, &n);
  assert_non_null(text);
  FILE *f = fopen(to, "wb");
  assert_non_null(f);
  assert_int_equal(fwrite(text, 1, n, f), n);
  assert_int_equal(fclose(f), 0);
  free(text);
}

/* The file's bytes equal those of the copy made before (the input was not replaced). */
static void expect_same_file(const env *e, const char *name, const char *before, const char *what) {
  char p[1024], q[1024];
  in_dir(e, name, p, sizeof p);
  in_dir(e, before, q, sizeof q);
  size_t na = 0, nb = 0;
  char *a = tu_read_file_len(p, &na), *b = tu_read_file_len(q, &nb);
  if (!a || !b || na != nb || memcmp(a, b, na)) fail_msg("%s: %s was changed", what, name);
  free(a);
  free(b);
}

/* t.csv, r.csv (the bundled synthetic tests) and p.json fitted from them, with copies. */
static void make_inputs(const env *e) {
  char p[1024];
  in_dir(e, "t.csv", p, sizeof p);
  copy(SAMPLE_DIR "/tensile.csv", p);
  in_dir(e, "t0.csv", p, sizeof p);
  copy(SAMPLE_DIR "/tensile.csv", p);
  in_dir(e, "r.csv", p, sizeof p);
  copy(SAMPLE_DIR "/relax.csv", p);
  run r = DEAPFIT(e, NULL, "fit", "--tensile", "t.csv", "--relax", "r.csv", "-o", "p.json");
  EXPECT_RC(r, 0, "fit of the bundled tests");
  run_free(&r);
  char q[1024];
  in_dir(e, "p.json", p, sizeof p);
  in_dir(e, "p0.json", q, sizeof q);
  copy(p, q);
}

/* Issue 24, overwrites: `fit --tensile F -o F --force` replaced the data file. An output that
 * is an input (same st_dev/st_ino) is refused whatever --force says, exit 5, input unchanged, in
 * every command through the option table's output check. */
static void test_output_is_an_input(void **state) {
  env *e = *state;
  make_inputs(e);
  char p[1024], q[1024];
  in_dir(e, "t.csv", p, sizeof p);
  in_dir(e, "hard.csv", q, sizeof q);
  assert_int_equal(link(p, q), 0);
  in_dir(e, "sym.csv", q, sizeof q);
  assert_int_equal(symlink("t.csv", q), 0);
  static const struct {
    const char *what, *argv[12], *input, *copy;
  } cases[] = {
      {"fit -o its tensile file", {"fit", "--tensile", "t.csv", "-o", "t.csv", "--force"}, "t.csv", "t0.csv"},
      {"fit -o its relaxation file", {"fit", "--tensile", "t.csv", "--relax", "r.csv", "-o", "r.csv", "--force"}, "t.csv", "t0.csv"},
      {"fit -o a hard link to its input", {"fit", "--tensile", "t.csv", "-o", "hard.csv", "--force"}, "t.csv", "t0.csv"},
      {"fit of a symbolic link -o its target", {"fit", "--tensile", "sym.csv", "-o", "t.csv", "--force"}, "t.csv", "t0.csv"},
      {"main command -o its input", {"t.csv", "-o", "t.csv", "--force"}, "t.csv", "t0.csv"},
      {"predict -o its parameter file", {"predict", "p.json", "-o", "p.json", "--force"}, "p.json", "p0.json"},
      {"export -o its parameter file", {"export", "p.json", "-o", "p.json", "--force"}, "p.json", "p0.json"},
      {"synth --trace -o the trace", {"synth", "p.json", "--trace", "t.csv", "-o", "t.csv", "--force"}, "t.csv", "t0.csv"},
      {"simulate --trajectory its parameter file", {"simulate", "p.json", "--trajectory", "p.json", "--force"}, "p.json", "p0.json"},
      {"refit -o its parameter file", {"refit", "p.json", "-o", "p.json", "--force"}, "p.json", "p0.json"},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    run r = deapfit(e, NULL, cases[i].argv);
    EXPECT_RC(r, 5, cases[i].what);
    EXPECT_SUBSTR(r.err, "is also an input of this command", cases[i].what);
    if (r.out[0]) fail_msg("%s: printed on stdout: %.200s", cases[i].what, r.out);
    expect_same_file(e, cases[i].input, cases[i].copy, cases[i].what);
    run_free(&r);
  }
  /* the r.csv case: the relaxation file unchanged too */
  in_dir(e, "r.csv", p, sizeof p);
  char *now = tu_read_file(p), *was = tu_read_file(SAMPLE_DIR "/relax.csv");
  assert_non_null(now);
  assert_non_null(was);
  assert_string_equal(now, was);
  free(now);
  free(was);
  /* another path is still written (the check is not a blanket refusal) */
  run r = DEAPFIT(e, NULL, "fit", "--tensile", "t.csv", "-o", "other.json");
  EXPECT_RC(r, 0, "fit -o another file");
  run_free(&r);
}

/* A literature directory with one good set, a FIFO hang.json nobody writes to, an unparsable
 * bad.json, a file of another schema (silently not a set) and 40 copies of the good set. */
static void make_literature(const env *e, char *lit, size_t n) {
  in_dir(e, "lit", lit, n);
  assert_int_equal(mkdir(lit, 0755), 0);
  char p[1200];
  snprintf(p, sizeof p, "%s/wang2016.json", lit);
  copy(LITERATURE "/wang2016.json", p);
  for (int i = 0; i < 40; i++) {
    snprintf(p, sizeof p, "%s/copy%02d.json", lit, i);
    copy(LITERATURE "/wang2016.json", p);
  }
  snprintf(p, sizeof p, "%s/hang.json", lit);
  assert_int_equal(mkfifo(p, 0600), 0);
  snprintf(p, sizeof p, "%s/bad.json", lit);
  spit(p, "{\"schema\": \"deapfit.params/1\", oops\n");
  snprintf(p, sizeof p, "%s/electrical.json", lit);
  spit(p, "{\"schema\": \"deapfit.literature-electrical/1\"}\n");
}

/* Issue 24, hangs and unclear messages of `check`: a FIFO *.json in the literature directory
 * hung `check --list` and `check`; unparsable sets were skipped silently; more than 32 sets were
 * cut to 32 in directory order. */
static void test_check_literature_directory(void **state) {
  env *e = *state;
  make_inputs(e);
  char lit[1024];
  make_literature(e, lit, sizeof lit);
  run r = DEAPFIT(e, lit, "check", "--list");
  EXPECT_RC(r, 0, "check --list");
  EXPECT_SUBSTR(r.err, "warning: literature set skipped: ", "the warning");
  EXPECT_SUBSTR(r.err, "hang.json: is a FIFO (named pipe), not a regular parameter file: not read",
                "the FIFO named");
  EXPECT_SUBSTR(r.err, "bad.json:1:", "the unparsable set named with its line");
  if (strstr(r.err, "electrical")) fail_msg("a file of another schema warned about: %s", r.err);
  /* 41 sets (no cut at 32), sorted by name, the FIFO and the bad file not among them */
  int lines = 0;
  for (const char *c = r.out; *c; c++) lines += *c == '\n';
  if (lines != 41) fail_msg("%d sets listed, expected 41: %s", lines, r.out);
  assert_true(strncmp(r.out, "copy00\ncopy01\n", 14) == 0);
  EXPECT_SUBSTR(r.out, "copy39\nwang2016\n", "the last sets, by name");
  if (strstr(r.out, "hang") || strstr(r.out, "bad")) fail_msg("a skipped set listed: %s", r.out);
  run_free(&r);
  /* the context form reads every set: it ends, with the same warnings */
  r = DEAPFIT(e, lit, "check", "p.json", "--json");
  if (r.hung) fail_msg("check PARAMS with a FIFO in the literature directory hung");
  if (r.rc != 0 && r.rc != 8 && r.rc != 9) fail_msg("check PARAMS: exit %d: %s", r.rc, r.err);
  EXPECT_SUBSTR(r.err, "hang.json: is a FIFO", "context form");
  EXPECT_SUBSTR(r.out, "\"copy39\"", "the 41st set compared");
  run_free(&r);
}

/* Issue 24, hangs: `check --against FIFO` (a file or a bundled NAME that is one), `refit FIFO`
 * and a refit whose recorded input became a FIFO are refused, exit 3, at once. */
static void test_fifo_inputs_refused(void **state) {
  env *e = *state;
  make_inputs(e);
  char lit[1024], p[1024];
  make_literature(e, lit, sizeof lit);
  in_dir(e, "ref.json", p, sizeof p);
  assert_int_equal(mkfifo(p, 0600), 0);
  run r = DEAPFIT(e, lit, "check", "p.json", "--against", "ref.json");
  EXPECT_RC(r, 3, "check --against FIFO");
  EXPECT_SUBSTR(r.err, "ref.json: is a FIFO (named pipe), not a regular parameter file or reference",
                "--against FIFO");
  run_free(&r);
  r = DEAPFIT(e, lit, "check", "--tensile", "t.csv", "--against", "ref.json");
  EXPECT_RC(r, 3, "check --tensile --against FIFO");
  run_free(&r);
  r = DEAPFIT(e, lit, "check", "p.json", "--against", "hang");
  EXPECT_RC(r, 3, "check --against NAME of a FIFO");
  EXPECT_SUBSTR(r.err, "hang.json: is a FIFO", "--against NAME");
  run_free(&r);
  r = DEAPFIT(e, NULL, "refit", "ref.json");
  EXPECT_RC(r, 3, "refit FIFO");
  EXPECT_SUBSTR(r.err, "ref.json: is a FIFO (named pipe), not a regular parameter file", "refit FIFO");
  run_free(&r);
  /* p.json records t.csv and r.csv by absolute path: r.csv becomes a FIFO */
  in_dir(e, "r.csv", p, sizeof p);
  assert_int_equal(unlink(p), 0);
  assert_int_equal(mkfifo(p, 0600), 0);
  r = DEAPFIT(e, NULL, "refit", "p.json", "-o", "again.json");
  EXPECT_RC(r, 3, "refit of a recorded FIFO");
  EXPECT_SUBSTR(r.err, "r.csv: is a FIFO (named pipe), not a regular recorded input file", "recorded FIFO");
  if (strstr(r.err, "are not a command line")) fail_msg("misleading second message: %s", r.err);
  in_dir(e, "again.json", p, sizeof p);
  struct stat st;
  assert_true(stat(p, &st) != 0);
  run_free(&r);
}

/* Issue 24, unclear messages: `check --stretch-max 0.5` was ignored (0 meant "the batch's
 * range"), `synth --no-stretch` silently ignored outside relaxation, and a JSON file passed as
 * CSV read "misplaced quote (column '{')". */
static void test_ignored_options_and_json_as_csv(void **state) {
  env *e = *state;
  make_inputs(e);
  static const char *const stretches[] = {"0.5", "1", "0"};
  for (size_t i = 0; i < 3; i++) {
    run r = DEAPFIT(e, NULL, "check", "p.json", "--stretch-max", stretches[i]);
    EXPECT_RC(r, 2, stretches[i]);
    EXPECT_SUBSTR(r.err, "deapfit check: --stretch-max expects a stretch > 1, got '", stretches[i]);
    run_free(&r);
  }
  run r = DEAPFIT(e, NULL, "check", "p.json", "--stretch-max", "2.5");
  if (r.rc != 0 && r.rc != 8 && r.rc != 9) fail_msg("check --stretch-max 2.5: exit %d: %s", r.rc, r.err);
  run_free(&r);
  static const char *const protocols[] = {"tensile", "cyclic"};
  for (size_t i = 0; i < 2; i++) {
    r = DEAPFIT(e, NULL, "synth", "p.json", "--protocol", protocols[i], "--no-stretch", "-o", "s.csv");
    EXPECT_RC(r, 2, protocols[i]);
    EXPECT_SUBSTR(r.err, "--no-stretch applies to --protocol relaxation only", protocols[i]);
    char p[1024];
    in_dir(e, "s.csv", p, sizeof p);
    struct stat st;
    if (stat(p, &st) == 0) fail_msg("synth --protocol %s --no-stretch wrote s.csv", protocols[i]);
    run_free(&r);
  }
  r = DEAPFIT(e, NULL, "synth", "p.json", "--protocol", "relaxation", "--no-stretch", "-o", "s.csv");
  EXPECT_RC(r, 0, "relaxation --no-stretch");
  run_free(&r);
  char p[1024];
  in_dir(e, "s.csv", p, sizeof p);
  char *text = tu_read_file(p);
  assert_non_null(text);
  EXPECT_SUBSTR(text, "time [s],stress [Pa]\n", "no stretch column");
  free(text);
  /* a parameter file and a JSON array as the tensile test, and a scene-like file with a comment
   * line first: named as JSON with line:column, exit 3 */
  in_dir(e, "arr.csv", p, sizeof p);
  spit(p, "# a comment\n  [\n  {\"a\": 1}\n]\n");
  static const struct {
    const char *file, *where;
  } js[] = {{"p.json", "p.json:1:1: looks like JSON (it starts with '{'), not a CSV test file"},
            {"arr.csv", "arr.csv:2:3: looks like JSON (it starts with '['), not a CSV test file"}};
  for (size_t i = 0; i < 2; i++) {
    r = DEAPFIT(e, NULL, "fit", "--tensile", js[i].file, "-o", "j.json");
    EXPECT_RC(r, 3, js[i].file);
    EXPECT_SUBSTR(r.err, js[i].where, js[i].file);
    if (strstr(r.err, "misplaced quote")) fail_msg("the old message: %s", r.err);
    run_free(&r);
  }
  /* the bundled tensile file still reads */
  in_dir(e, "unit.csv", p, sizeof p);
  copy(SAMPLE_DIR "/tensile.csv", p);
  r = DEAPFIT(e, NULL, "fit", "--tensile", "unit.csv", "-o", "u.json");
  EXPECT_RC(r, 0, "the bundled tensile file");
  run_free(&r);
}

/* The bundled design scene with one value replaced (old must occur in it). */
static void scene_with(const env *e, const char *name, const char *old, const char *new_text) {
  char *text = tu_read_file(DEAP_SOURCE_DIR "/datasets/scenes/paper-design-lp3.json");
  assert_non_null(text);
  char *at = strstr(text, old);
  assert_non_null(at);
  char p[1024];
  in_dir(e, name, p, sizeof p);
  FILE *f = fopen(p, "wb");
  assert_non_null(f);
  fwrite(text, 1, (size_t)(at - text), f);
  fputs(new_text, f);
  fputs(at + strlen(old), f);
  assert_int_equal(fclose(f), 0);
  free(text);
}

/* Issue 24: a bad --scene was found after the whole fit had run and -o was written. The main
 * command reads and validates it before any work: exit 3, nothing written, nothing on stdout
 * (malformed JSON, a negative frequency); `check --scene` the same; a good scene still runs. */
static void test_bad_scene_before_the_work(void **state) {
  env *e = *state;
  make_inputs(e);
  scene_with(e, "fneg.json", "\"frequency_Hz\": 10.0", "\"frequency_Hz\": -10.0");
  scene_with(e, "trunc.json", "\"frequency_Hz\": 10.0\n}", "\"frequency_Hz\": 10.0\n");
  static const struct {
    const char *file, *says;
  } bad[] = {{"fneg.json", "frequency must be positive"}, {"trunc.json", "trunc.json:"}};
  char p[1024];
  for (size_t i = 0; i < 2; i++) {
    run r = DEAPFIT(e, NULL, "t.csv", "r.csv", "--scene", bad[i].file, "-o", "main.json");
    EXPECT_RC(r, 3, bad[i].file);
    EXPECT_SUBSTR(r.err, bad[i].says, bad[i].file);
    if (r.out[0]) fail_msg("%s: the fit ran (stdout: %.300s)", bad[i].file, r.out);
    in_dir(e, "main.json", p, sizeof p);
    struct stat st;
    if (stat(p, &st) == 0) fail_msg("%s: -o written before the scene was read", bad[i].file);
    run_free(&r);
    r = DEAPFIT(e, NULL, "check", "--tensile", "t.csv", "--scene", bad[i].file);
    EXPECT_RC(r, 3, "check --scene");
    EXPECT_SUBSTR(r.err, bad[i].says, "check --scene");
    if (r.out[0]) fail_msg("check %s: printed %.300s", bad[i].file, r.out);
    run_free(&r);
  }
  scene_with(e, "f20.json", "\"frequency_Hz\": 10.0", "\"frequency_Hz\": 20.0");
  run r = DEAPFIT(e, NULL, "t.csv", "r.csv", "--scene", "f20.json", "-o", "main.json");
  EXPECT_RC(r, 0, "a good scene");
  EXPECT_SUBSTR(r.out, "Generator scene: f20.json", "the scene simulated");
  run_free(&r);
}

/* Issue 24: `predict` printed its table header on stdout before a bad-input error. Text: nothing
 * on stdout when a file cannot be read (first or later); JSON: one whole document naming the
 * error; good files: the table. */
static void test_predict_prints_nothing_before_bad_input(void **state) {
  env *e = *state;
  make_inputs(e);
  run r = DEAPFIT(e, NULL, "predict", "p.json", "--tensile", "p.json");
  EXPECT_RC(r, 3, "predict of a JSON file");
  if (r.out[0]) fail_msg("stdout before the error: %s", r.out);
  run_free(&r);
  r = DEAPFIT(e, NULL, "predict", "p.json", "--tensile", "t.csv", "--tensile", "missing.csv");
  EXPECT_RC(r, 3, "predict with a missing second file");
  if (r.out[0]) fail_msg("stdout with a bad second file: %s", r.out);
  run_free(&r);
  r = DEAPFIT(e, NULL, "predict", "p.json", "--tensile", "t.csv", "--tensile", "missing.csv", "--json");
  EXPECT_RC(r, 3, "predict --json with a missing file");
  EXPECT_SUBSTR(r.out, "\"error\": \"a file could not be predicted (see stderr)\"\n}\n", "the JSON document");
  run_free(&r);
  r = DEAPFIT(e, NULL, "predict", "p.json", "--tensile", "t.csv");
  EXPECT_RC(r, 0, "predict");
  assert_true(strncmp(r.out, "model: QLV on the ", 18) == 0);
  EXPECT_SUBSTR(r.out, "\nworst RMS ", "the table");
  run_free(&r);
}

/* Issue 24: in DIR batches a FIFO, a subdirectory named *.csv, a symbolic link loop and a
 * dangling link were skipped without a word and missing from the counts; a LIST naming a FIFO
 * blocked forever without --file-timeout. Each is now a "failed" entry (exit 3) with its
 * reason, counted; the good files are fitted; the batch exits 7 and ends at once. */
static void test_batch_special_entries(void **state) {
  env *e = *state;
  make_inputs(e);
  char p[1024], q[1024];
  in_dir(e, "in", p, sizeof p);
  assert_int_equal(mkdir(p, 0755), 0);
  in_dir(e, "in/a.csv", p, sizeof p);
  copy(SAMPLE_DIR "/tensile.csv", p);
  in_dir(e, "in/fifo.csv", p, sizeof p);
  assert_int_equal(mkfifo(p, 0600), 0);
  in_dir(e, "in/sub.csv", p, sizeof p);
  assert_int_equal(mkdir(p, 0755), 0);
  in_dir(e, "in/dangling.csv", p, sizeof p);
  assert_int_equal(symlink("nowhere.csv", p), 0);
  in_dir(e, "in/loop.csv", p, sizeof p);
  assert_int_equal(symlink("loop.csv", p), 0);
  run r = DEAPFIT(e, NULL, "fit", "--batch", "in", "-o", "out", "--json");
  EXPECT_RC(r, 7, "DIR batch with special entries");
  json_t *j = json_loads(r.out, 0, NULL);
  if (!j) fail_msg("no JSON summary: %s", r.out);
  json_t *files = json_object_get(j, "files");
  assert_int_equal(json_array_size(files), 5);
  static const struct {
    const char *input, *status, *says;
  } want[] = {{"in/a.csv", "ok", NULL},
              {"in/dangling.csv", "failed", "a symbolic link to a file that does not exist"},
              {"in/fifo.csv", "failed", "is a FIFO (named pipe), not a regular test file"},
              {"in/loop.csv", "failed", "Too many levels of symbolic links"},
              {"in/sub.csv", "failed", "is a directory, not a regular test file"}};
  for (size_t i = 0; i < 5; i++) {
    json_t *f = json_array_get(files, i);
    const char *in = json_string_value(json_object_get(f, "input"));
    const char *st = json_string_value(json_object_get(f, "status"));
    if (!in || strcmp(in, want[i].input) || !st || strcmp(st, want[i].status))
      fail_msg("entry %zu: %s %s, expected %s %s", i, in ? in : "?", st ? st : "?", want[i].input,
               want[i].status);
    if (want[i].says) {
      EXPECT_SUBSTR(json_string_value(json_object_get(f, "message")), want[i].says, want[i].input);
      assert_int_equal(json_integer_value(json_object_get(f, "exit_code")), 3);
    }
  }
  json_t *counts = json_object_get(j, "counts");
  assert_int_equal(json_integer_value(json_object_get(counts, "failed")), 4);
  json_decref(j);
  run_free(&r);
  /* a LIST naming a FIFO, no --file-timeout: refused, not a hang; the file after it fitted */
  in_dir(e, "in/c.csv", p, sizeof p);
  copy(SAMPLE_DIR "/tensile.csv", p);
  in_dir(e, "list.txt", q, sizeof q);
  spit(q, "in/fifo.csv\nin/c.csv\n");
  r = DEAPFIT(e, NULL, "fit", "--batch", "list.txt", "-o", "out2");
  EXPECT_RC(r, 7, "LIST naming a FIFO");
  EXPECT_SUBSTR(r.out, "FAILED  in/fifo.csv (exit 3): in/fifo.csv: is a FIFO (named pipe)", "text summary");
  EXPECT_SUBSTR(r.out, "give --file-timeout S to read it within a limit", "the way out named");
  EXPECT_SUBSTR(r.out, "ok      in/c.csv", "the next file fitted");
  run_free(&r);
}

/* Issue 24: a constant-stretch file gave "1 data rows for 3 parameters" naming no file. The
 * message names the file, its rows used of those it holds, and why (the loading branch ends at
 * the peak stretch); exit 3. */
static void test_constant_stretch_names_the_file(void **state) {
  env *e = *state;
  char p[1024];
  in_dir(e, "const.csv", p, sizeof p);
  spit(p, "time [s],stretch [-],stress [Pa]\n0,2,100\n1,2,110\n2,2,105\n3,2,100\n4,2,90\n");
  run r = DEAPFIT(e, NULL, "fit", "--tensile", "const.csv", "-o", "c.json");
  EXPECT_RC(r, 3, "constant stretch");
  EXPECT_SUBSTR(r.err, "1 data rows for 3 parameters: a fit needs more rows than parameters "
                       "(const.csv: 1 of 5 rows, the loading branch up to the peak stretch",
                "the file named");
  run_free(&r);
}

/* Issue 24: `--max-iterations 1` reported "after 5 iterations". Explained, not changed: the
 * limit bounds each pass of the solver (a first pass, then up to 4 with parameters held at
 * their bounds), and the message now says so; exit 4 and nothing written. */
static void test_max_iterations_message(void **state) {
  env *e = *state;
  make_inputs(e);
  run r = DEAPFIT(e, NULL, "fit", "--tensile", "t.csv", "--relax", "r.csv", "--max-iterations", "1",
                  "-o", "mi.json");
  EXPECT_RC(r, 4, "--max-iterations 1");
  EXPECT_SUBSTR(r.err, "the fit did not converge after ", "the count");
  EXPECT_SUBSTR(r.err, "the iteration limit (max_iterations) bounds each of the solver's passes, "
                       "not their total", "the count explained");
  char p[1024];
  in_dir(e, "mi.json", p, sizeof p);
  struct stat st;
  assert_true(stat(p, &st) != 0);
  run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_output_is_an_input, setup, teardown),
      cmocka_unit_test_setup_teardown(test_check_literature_directory, setup, teardown),
      cmocka_unit_test_setup_teardown(test_fifo_inputs_refused, setup, teardown),
      cmocka_unit_test_setup_teardown(test_ignored_options_and_json_as_csv, setup, teardown),
      cmocka_unit_test_setup_teardown(test_bad_scene_before_the_work, setup, teardown),
      cmocka_unit_test_setup_teardown(test_predict_prints_nothing_before_bad_input, setup, teardown),
      cmocka_unit_test_setup_teardown(test_batch_special_entries, setup, teardown),
      cmocka_unit_test_setup_teardown(test_constant_stretch_names_the_file, setup, teardown),
      cmocka_unit_test_setup_teardown(test_max_iterations_message, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
