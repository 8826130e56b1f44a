/* The parameter-file reader (deap_params_parse / deap_params_read) on what it used to take
 * silently: duplicate keys, the "unit" of a value (honoured for known units, refused for unknown
 * ones or units of another quantity), a g_inf that disagrees with 1 - sum g_k, and files too
 * big to be a parameter file (refused before jansson builds a tree: by size, unread, and by the
 * number of JSON values). Oracles: exact unit factors (35 kPa = 35000 Pa, 250 ms = 0.25 s) and
 * the writer's own output read back bit for bit. */
#define _DEFAULT_SOURCE
#include "testutil.h"
#include "deapfit/params.h"
#include "deapfit/sim.h"
#include "params_internal.h" /* the reader's fields are what these tests check */

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

/* A parameter file with the given yeoh and prony members (JSON fragments). */
static char *doc(const char *yeoh, const char *prony) {
  char *t = malloc(4096);
  assert_non_null(t);
  snprintf(t, 4096, "{\"schema\": \"deapfit.params/1\",\n \"yeoh\": {%s}%s%s}\n", yeoh,
           prony ? ",\n \"prony\": " : "", prony ? prony : "");
  return t;
}

#define YEOH_SI "\"C10\": {\"value\": 35000}, \"C20\": {\"value\": -200}, \"C30\": {\"value\": 5}"

static int parse(const char *text, deap_params *p, deap_error *err) {
  return deap_params_parse(text, "p.json", p, err);
}

#define EXPECT_REFUSED(text, code, needle)                                                     \
  do {                                                                                         \
    deap_params *p_ = malloc(sizeof *p_);                                                      \
    deap_error e_;                                                                             \
    int rc_ = parse((text), p_, &e_);                                                          \
    free(p_);                                                                                  \
    if (rc_ != (code)) fail_msg("status %d, expected %d (%s)", rc_, (code), rc_ ? e_.message : "accepted"); \
    if (!strstr(e_.message, (needle))) fail_msg("message '%s' lacks '%s'", e_.message, (needle)); \
  } while (0)

static void test_duplicate_keys_refused_naming_the_key(void **state) {
  (void)state;
  char *t = doc("\"C10\": {\"value\": 35000},\n \"C20\": {\"value\": 0}, \"C30\": {\"value\": 0},\n"
                " \"C10\": {\"value\": 99}", NULL);
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  assert_int_equal(parse(t, p, &err), DEAP_EPARSE);
  if (!strstr(err.message, "duplicate key \"C10\"")) fail_msg("message: %s", err.message);
  assert_int_equal(err.line, 4); /* where the second "C10" is */
  free(t);
  /* one level deeper, and at the top */
  t = doc(YEOH_SI, "{\"terms\": [{\"g\": {\"value\": 0.3, \"value\": 0.9}, \"tau\": {\"value\": 1}}]}");
  EXPECT_REFUSED(t, DEAP_EPARSE, "duplicate key \"value\"");
  free(t);
  EXPECT_REFUSED("{\"schema\": \"deapfit.params/1\", \"schema\": \"deapfit.params/1\", \"yeoh\": {}}",
                 DEAP_EPARSE, "duplicate key \"schema\"");
  free(p);
}

static void test_units_honoured(void **state) {
  (void)state;
  char *t = doc("\"C10\": {\"value\": 35.0, \"stderr\": 0.5, \"unit\": \"kPa\"}, "
                "\"C20\": {\"value\": -0.0002, \"unit\": \"MPa\"}, \"C30\": {\"value\": 5, \"unit\": \"Pa\"}",
                "{\"g_inf\": {\"value\": 70, \"unit\": \"%\"}, \"terms\": ["
                "{\"g\": {\"value\": 20, \"unit\": \"%\"}, \"tau\": {\"value\": 250, \"unit\": \"ms\"}},"
                "{\"g\": {\"value\": 0.1, \"unit\": \"-\"}, \"tau\": {\"value\": 2, \"unit\": \"min\"}}]}");
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  if (parse(t, p, &err)) fail_msg("refused: %s", err.message);
  assert_true(p->material.C10 == 35000.0);
  assert_true(p->stderr_C[0] == 500.0);
  assert_true(p->material.C20 == -200.0);
  assert_true(p->material.C30 == 5.0);
  assert_int_equal(p->material.n_prony, 2);
  assert_true(p->material.g[0] == 0.2);
  assert_true(p->material.tau[0] == 0.25);
  assert_true(p->material.g[1] == 0.1);
  assert_true(p->material.tau[1] == 120.0);
  free(t);
  free(p);
}

static void test_unknown_or_wrong_units_refused(void **state) {
  (void)state;
  char *t = doc("\"C10\": {\"value\": 35.0, \"unit\": \"furlongs\"}, \"C20\": {\"value\": 0}, \"C30\": {\"value\": 0}", NULL);
  EXPECT_REFUSED(t, DEAP_EUNITS, "\"yeoh.C10.unit\" is \"furlongs\", an unknown unit; expected a stress unit");
  free(t);
  t = doc("\"C10\": {\"value\": 35.0, \"unit\": \"s\"}, \"C20\": {\"value\": 0}, \"C30\": {\"value\": 0}", NULL);
  EXPECT_REFUSED(t, DEAP_EUNITS, "a unit of another quantity");
  free(t);
  t = doc(YEOH_SI, "{\"terms\": [{\"g\": {\"value\": 0.3}, \"tau\": {\"value\": 1, \"unit\": \"kPa\"}}]}");
  EXPECT_REFUSED(t, DEAP_EUNITS, "\"prony.terms[0].tau.unit\" is \"kPa\"");
  free(t);
  t = doc("\"C10\": {\"value\": 35.0, \"unit\": 3}, \"C20\": {\"value\": 0}, \"C30\": {\"value\": 0}", NULL);
  EXPECT_REFUSED(t, DEAP_EUNITS, "must be a string");
  free(t);
}

static void test_g_inf_must_agree(void **state) {
  (void)state;
  static const struct {
    const char *g_inf;
    int ok;
  } cases[] = {
      {"0.5", 1}, {"0.5000004", 1}, {"0.6", 0}, {"0.49", 0}, {"null", 1}, {"50, \"unit\": \"%\"", 1},
  };
  for (size_t c = 0; c < sizeof cases / sizeof *cases; c++) {
    char prony[512];
    snprintf(prony, sizeof prony,
             "{\"g_inf\": {\"value\": %s}, \"terms\": [{\"g\": {\"value\": 0.3}, \"tau\": {\"value\": 1}}, "
             "{\"g\": {\"value\": 0.2}, \"tau\": {\"value\": 10}}]}", cases[c].g_inf);
    char *t = doc(YEOH_SI, prony);
    if (cases[c].ok) {
      deap_params *p = malloc(sizeof *p);
      deap_error err;
      if (parse(t, p, &err)) fail_msg("g_inf %s refused: %s", cases[c].g_inf, err.message);
      free(p);
    } else {
      EXPECT_REFUSED(t, DEAP_EDATA, "but 1 - sum of the 2 g_k is 0.5");
    }
    free(t);
  }
}

/* The writer's own file (units "Pa", "-", "s", a g_inf) reads back to the same material. */
static void test_own_output_reads_back(void **state) {
  (void)state;
  deap_params *p = malloc(sizeof *p), *q = malloc(sizeof *q);
  deap_params_init(p);
  p->material.C10 = 34567.891;
  p->material.C20 = -212.5;
  p->material.C30 = 5.125;
  p->material.n_prony = 3;
  const double g[3] = {0.31, 0.17, 0.123456789}, tau[3] = {0.7, 13.0, 420.5};
  for (int k = 0; k < 3; k++) p->material.g[k] = g[k], p->material.tau[k] = tau[k];
  char *text = deap_params_to_json(p);
  assert_non_null(text);
  assert_non_null(strstr(text, "\"g_inf\""));
  deap_error err;
  if (parse(text, q, &err)) fail_msg("own output refused: %s", err.message);
  assert_memory_equal(&p->material, &q->material, sizeof p->material);
  free(text);
  free(p);
  free(q);
}

static double seconds(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Nine terms: refused naming the cap. A text of ~15 MiB holding 300,000 terms (under the size
 * cap) and one over 16 MiB: refused before any tree is built, quickly. */
static void test_caps_checked_early(void **state) {
  (void)state;
  char prony[2048] = "{\"terms\": [";
  for (int k = 0; k < 9; k++)
    strcat(prony, k ? ", {\"g\": {\"value\": 0.01}, \"tau\": {\"value\": 1}}" : "{\"g\": {\"value\": 0.01}, \"tau\": {\"value\": 1}}");
  strcat(prony, "]}");
  char *t = doc(YEOH_SI, prony);
  EXPECT_REFUSED(t, DEAP_EPARSE, "\"prony.terms\" has 9 terms; at most 8 are allowed");
  free(t);

  static const char term[] = "{\"g\":{\"value\":1e-7},\"tau\":{\"value\":1.0}},";
  const size_t n_terms = 300000, len = n_terms * (sizeof term - 1);
  char *big = malloc(len + 256);
  assert_non_null(big);
  size_t w = (size_t)sprintf(big, "{\"schema\":\"deapfit.params/1\",\"yeoh\":{" YEOH_SI "},\"prony\":{\"terms\":[");
  for (size_t k = 0; k < n_terms; k++, w += sizeof term - 1) memcpy(big + w, term, sizeof term - 1);
  strcpy(big + w - 1, "]}}");
  double t0 = seconds();
  EXPECT_REFUSED(big, DEAP_EDATA, "more than 131072 JSON values");
  double dt = seconds() - t0;
  if (dt > 2.0) fail_msg("refusing 300000 terms took %.2f s", dt);
  free(big);

  const size_t over = ((size_t)16 << 20) + 1;
  big = malloc(over + 1);
  assert_non_null(big);
  memset(big, ' ', over);
  big[0] = '{';
  big[over] = '\0';
  EXPECT_REFUSED(big, DEAP_EDATA, "larger than the 16 MiB");
  free(big);
}

/* From a file: a sparse 1 GiB file is refused by its size, unread; a FIFO delivering 20 MiB is
 * refused once past 16 MiB; a directory is named as one. */
static void test_read_caps(void **state) {
  (void)state;
  char *dir = tu_tempdir(), path[1024];
  assert_non_null(dir);
  deap_params *p = malloc(sizeof *p);
  deap_error err;
  snprintf(path, sizeof path, "%s/huge.json", dir);
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  assert_int_equal(ftruncate(fileno(f), (off_t)1 << 30), 0);
  fclose(f);
  double t0 = seconds();
  assert_int_equal(deap_params_read(path, p, &err), DEAP_EDATA);
  if (!strstr(err.message, "1073741824 bytes")) fail_msg("message: %s", err.message);
  if (seconds() - t0 > 0.5) fail_msg("the size was not checked before reading");

  snprintf(path, sizeof path, "%s/endless.json", dir);
  assert_int_equal(mkfifo(path, 0600), 0);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    signal(SIGPIPE, SIG_DFL);
    FILE *w = fopen(path, "wb");
    static char block[65536];
    memset(block, '[', sizeof block);
    /* 20 MiB, then end (a reader without the cap would take all of it and fail otherwise) */
    for (int i = 0; w && i < 320 && fwrite(block, 1, sizeof block, w) == sizeof block; i++) {
    }
    _exit(0);
  }
  assert_int_equal(deap_params_read(path, p, &err), DEAP_EDATA);
  if (!strstr(err.message, "larger than the 16 MiB")) fail_msg("message: %s", err.message);
  /* the reader stopped reading at the cap: the writer, 4 MiB short, died of SIGPIPE */
  int status;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  if (!WIFSIGNALED(status) || WTERMSIG(status) != SIGPIPE) fail_msg("the whole stream was read");

  assert_int_equal(deap_params_read(dir, p, &err), DEAP_EIO);
  if (!strstr(err.message, "is a directory")) fail_msg("message: %s", err.message);
  free(p);
  tu_rmtree(dir);
  free(dir);
}

/* The scene reader has the same capped reader (read_capped.c) with a 4 MiB cap: a sparse 1 GiB
 * scene is refused by its size, unread; /dev/zero after 4 MiB, quickly; a directory is named;
 * a real scene (the built-in one, written out) still reads back equal. */
static void test_scene_read_caps(void **state) {
  (void)state;
  char *dir = tu_tempdir(), path[1024];
  assert_non_null(dir);
  deap_scene sc;
  deap_error err;
  snprintf(path, sizeof path, "%s/huge.json", dir);
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  assert_int_equal(ftruncate(fileno(f), (off_t)1 << 30), 0);
  fclose(f);
  double t0 = seconds();
  assert_int_equal(deap_scene_read(path, NULL, &sc, &err), DEAP_EDATA);
  if (!strstr(err.message, "1073741824 bytes: larger than the 4 MiB a scene file may have"))
    fail_msg("message: %s", err.message);
  if (seconds() - t0 > 0.5) fail_msg("the size was not checked before reading");
  struct stat st;
  if (stat("/dev/zero", &st) == 0 && S_ISCHR(st.st_mode)) {
    t0 = seconds();
    assert_int_equal(deap_scene_read("/dev/zero", NULL, &sc, &err), DEAP_EDATA);
    if (!strstr(err.message, "or more: larger than the 4 MiB a scene file")) fail_msg("message: %s", err.message);
    if (seconds() - t0 > 5) fail_msg("/dev/zero read for %.1f s", seconds() - t0);
  }
  assert_int_equal(deap_scene_read(dir, NULL, &sc, &err), DEAP_EIO);
  if (!strstr(err.message, "is a directory")) fail_msg("message: %s", err.message);
  deap_scene def;
  deap_scene_default(&def);
  char *text = deap_scene_to_json(&def);
  assert_non_null(text);
  snprintf(path, sizeof path, "%s/scene.json", dir);
  f = fopen(path, "wb");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
  free(text);
  if (deap_scene_read(path, NULL, &sc, &err)) fail_msg("%s", err.message);
  assert_true(sc.prestretch == def.prestretch && sc.voltage_V == def.voltage_V);
  tu_rmtree(dir);
  free(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_duplicate_keys_refused_naming_the_key),
      cmocka_unit_test(test_units_honoured),
      cmocka_unit_test(test_unknown_or_wrong_units_refused),
      cmocka_unit_test(test_g_inf_must_agree),
      cmocka_unit_test(test_own_output_reads_back),
      cmocka_unit_test(test_caps_checked_early),
      cmocka_unit_test(test_read_caps),
      cmocka_unit_test(test_scene_read_caps),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
