/* The command line's help: `deapfit help COMMAND` prints that command's own usage for every
 * command (the table's list), an unknown command exits 2 with the list, --version prints the
 * library version, the man page built from the same texts has a section per command, and the
 * main command without -o says that no parameter file was written. */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/version.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* What each command's help must contain: its own usage line. */
static const struct {
  const char *command, *usage;
} expected[] = {
    {"main", "deapfit TENSILE.csv [RELAX.csv]"},
    {"fit", "Usage: deapfit fit --tensile"},
    {"batch", "Usage: deapfit fit --batch DIR|LIST"},
    {"predict", "Usage: deapfit predict PARAMS.json"},
    {"simulate", "Usage: deapfit simulate PARAMS.json"},
    {"check", "Usage: deapfit check PARAMS.json"},
    {"reference", "Usage: deapfit reference --tensile"},
    {"measure", "Usage: deapfit measure TRACE.csv"},
    {"dma", "Usage: deapfit dma FILE"},
    {"sweep", "Usage: deapfit sweep PARAMS.json"},
    {"synth", "Usage: deapfit synth PARAMS.json"},
    {"refit", "Usage: deapfit refit PARAMS.json"},
    {"export", "Usage: deapfit export --format abaqus|ansys"},
};
#define N_EXPECTED (sizeof expected / sizeof expected[0])

static void test_help_every_command(void **state) {
  (void)state;
  char cmd[2048], out[32768];
  snprintf(cmd, sizeof cmd, "'%s' help --list", DEAP_CLI);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  size_t listed = 0;
  for (char *line = strtok(out, "\n"); line; line = strtok(NULL, "\n")) listed++;
  assert_int_equal(listed, N_EXPECTED); /* a new command needs its line here */
  for (size_t i = 0; i < N_EXPECTED; i++) {
    snprintf(cmd, sizeof cmd, "'%s' help %s", DEAP_CLI, expected[i].command);
    if (tu_run(cmd, out, sizeof out) != 0) fail_msg("help %s: %s", expected[i].command, out);
    if (!strstr(out, expected[i].usage))
      fail_msg("help %s lacks '%s': %.500s", expected[i].command, expected[i].usage, out);
    /* not the general help */
    if (strstr(out, "Run 'deapfit help COMMAND'"))
      fail_msg("help %s printed the general help", expected[i].command);
  }
  snprintf(cmd, sizeof cmd, "'%s' help frobnicate", DEAP_CLI);
  assert_int_equal(tu_run(cmd, out, sizeof out), 2);
  assert_non_null(strstr(out, "unknown command 'frobnicate'"));
  assert_non_null(strstr(out, "export"));
  snprintf(cmd, sizeof cmd, "'%s' help", DEAP_CLI);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  for (size_t i = 1; i < N_EXPECTED; i++) {
    char syn[64];
    if (!strcmp(expected[i].command, "batch")) snprintf(syn, sizeof syn, "deapfit fit --batch ");
    else snprintf(syn, sizeof syn, "deapfit %s ", expected[i].command);
    if (!strstr(out, syn)) fail_msg("general help lacks '%s'", syn);
  }
  snprintf(cmd, sizeof cmd, "'%s' --version", DEAP_CLI);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  char want[64];
  snprintf(want, sizeof want, "deapfit %s\n", DEAP_VERSION_STRING);
  assert_string_equal(out, want);
}

static void test_man_page(void **state) {
  (void)state;
  char path[2048];
  snprintf(path, sizeof path, "%s", DEAP_CLI);
  char *slash = strrchr(path, '/');
  assert_non_null(slash);
  strcpy(slash + 1, "deapfit.1");
  char *man = tu_read_file(path);
  if (!man) fail_msg("%s was not built (target deapfit_man)", path);
  assert_non_null(strstr(man, ".TH DEAPFIT 1"));
  for (size_t i = 0; i < N_EXPECTED; i++) {
    char sec[64], upper[32];
    size_t k = 0;
    for (; expected[i].command[k] && k < sizeof upper - 1; k++)
      upper[k] = (char)(expected[i].command[k] - 'a' + 'A');
    upper[k] = '\0';
    snprintf(sec, sizeof sec, ".SH COMMAND: %s\n", upper);
    if (!strstr(man, sec)) fail_msg("man page lacks '%s'", sec);
  }
  assert_non_null(strstr(man, "--bulk-ratio R")); /* the export help, verbatim */
  free(man);
}

static void test_main_without_output(void **state) {
  (void)state;
  char cmd[2048], out[65536];
  snprintf(cmd, sizeof cmd, "'%s' '%s/datasets/vhb4910-synthetic/tensile.csv' --no-simulate",
           DEAP_CLI, DEAP_SOURCE_DIR);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_non_null(strstr(out, "No parameter file was written: give -o PARAMS.json"));
}

/* The parameter file records the fit's arguments; refit from another directory reproduces the
 * fitted numbers exactly (same inputs, same options), reports a changed input, and refuses a
 * file without the record. */
static void test_refit(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  assert_non_null(dir);
  char cmd[4096], out[65536], p1[1024], p2[1024];
  snprintf(cmd, sizeof cmd, "cp '%s/datasets/vhb4910-synthetic/'*.csv '%s'", DEAP_SOURCE_DIR, dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  snprintf(p1, sizeof p1, "%s/p1.json", dir);
  snprintf(p2, sizeof p2, "%s/p2.json", dir);
  snprintf(cmd, sizeof cmd,
           "cd '%s' && '%s' tensile.csv --mode uniaxial relax.csv --prony-terms 2 "
           "--max-rows 500 --weight range -o p1.json --no-simulate",
           dir, DEAP_CLI);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("fit: %.2000s", out);
  char *a = tu_read_file(p1);
  assert_non_null(strstr(a, "\"arguments\""));
  assert_non_null(strstr(a, "\"--weight\",\n      \"range\""));
  snprintf(cmd, sizeof cmd, "cd / && '%s' refit '%s' -o '%s'", DEAP_CLI, p1, p2);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("refit: %.2000s", out);
  assert_non_null(strstr(out, "the same 2 input file(s)"));
  char *b = tu_read_file(p2);
  /* everything from "yeoh" to "inputs" (constants, Prony terms, covariance, fit summary) */
  const char *ya = strstr(a, "\"yeoh\""), *yb = strstr(b, "\"yeoh\"");
  /* up to the prediction error, whose per-file paths are the inputs as given (relative in the
   * first fit, absolute in the refit) */
  const char *ia = strstr(a, "\"prediction_error\""), *ib = strstr(b, "\"prediction_error\"");
  if (!ia || !ib) ia = strstr(a, "\"inputs\""), ib = strstr(b, "\"inputs\"");
  assert_true(ya && yb && ia && ib && ia > ya && ib > yb);
  assert_int_equal(ia - ya, ib - yb);
  assert_memory_equal(ya, yb, (size_t)(ia - ya));
  free(b);
  free(a);
  /* a changed input is reported */
  snprintf(cmd, sizeof cmd, "cd '%s' && sed -i '$d' tensile.csv && '%s' refit p1.json -o p3.json",
           dir, DEAP_CLI);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("refit after a change: %.2000s", out);
  assert_non_null(strstr(out, "SHA-256 differs"));
  /* a parameter file without the record */
  snprintf(cmd, sizeof cmd, "'%s' refit '%s/datasets/vhb4910-synthetic/truth-params.json' --json",
           DEAP_CLI, DEAP_SOURCE_DIR);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  assert_non_null(strstr(out, "no \"tool.arguments\""));
  tu_rmtree(dir);
  free(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_help_every_command),
      cmocka_unit_test(test_man_page),
      cmocka_unit_test(test_main_without_output),
      cmocka_unit_test(test_refit),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
