/* The option tables of the command line (src/cli/cli_opt.h), driven from the tables themselves
 * (`deapfit help --options COMMAND` lists every option with a value it accepts and one it
 * refuses): --opt=value and --opt value for every valued option of every command, one diagnosis
 * and one exit code per kind of error in every command, every option named in its command's
 * help, one meaning per option name across commands; and the drift the tables fixed: refit of a
 * fit with `--slack cut` beside a file named `cut`, refit never taking output options from the
 * parameter file, --mode applying to the files after it in fit, predict and check. */
#include "cli_fixture.h"

#include <ctype.h>

#define MAX_OPTS 96

/* One line of `deapfit help --options COMMAND`. */
typedef struct opt_line {
  char name[48], alias[48], example[64], bad[64], kind[16], choices[128], unit[16];
  int values;
} opt_line;

static const char *const commands[] = {"main",  "fit",   "batch", "predict", "simulate",  "check",
                                       "measure", "dma", "sweep", "synth", "refit", "reference",
                                       "export"};
#define N_COMMANDS (sizeof commands / sizeof commands[0])

/* The word that starts the command line of a command ("" for the main job, "fit" for batch). */
static const char *verb(const char *command) {
  if (!strcmp(command, "main")) return "";
  return command;
}

static size_t read_options(const cli_env *e, const char *command, opt_line *o) {
  cli_result r = cli(e, "help --options %s", command);
  EXPECT_RC(r, 0, command);
  size_t n = 0;
  for (char *line = strtok(r.out, "\n"); line && n < MAX_OPTS; line = strtok(NULL, "\n")) {
    opt_line *l = &o[n];
    if (sscanf(line, "%47[^\t]\t%47[^\t]\t%d\t%63[^\t]\t%63[^\t]\t%15[^\t]\t%127[^\t]\t%15s", l->name,
               l->alias, &l->values, l->example, l->bad, l->kind, l->choices, l->unit) != 8)
      fail_msg("help --options %s: bad line '%s'", command, line);
    n++;
  }
  cli_free(&r);
  if (n == 0) fail_msg("help --options %s lists no option", command);
  return n;
}

/* --opt=EXAMPLE and --opt EXAMPLE parse (the command's help follows: exit 0); --opt with its
 * value missing, --opt=BAD, and a flag given a value exit 2 with the table's one wording. */
static void test_every_option_both_forms(void **state) {
  const cli_env *e = *state;
  opt_line o[MAX_OPTS];
  size_t checked = 0;
  for (size_t c = 0; c < N_COMMANDS; c++) {
    const size_t n = read_options(e, commands[c], o);
    const char *cmd = commands[c];
    const char *v = verb(cmd);
    const char *prefix = !strcmp(cmd, "main") ? "deapfit: " : NULL;
    char want[160], what[200];
    if (!prefix) {
      snprintf(want, sizeof want, "deapfit %s: ", !strcmp(cmd, "batch") ? "fit --batch" : cmd);
      prefix = want;
    }
    for (size_t i = 0; i < n; i++) {
      char second[80] = "";
      if (o[i].values == 2) snprintf(second, sizeof second, " '%s'", o[i].example);
      snprintf(what, sizeof what, "%s %s", cmd, o[i].name);
      cli_result r;
      if (o[i].values == 0) {
        r = cli(e, "%s %s --help", v, o[i].name);
        EXPECT_RC(r, 0, what);
        cli_free(&r);
        r = cli(e, "%s %s=1", v, o[i].name);
        EXPECT_RC(r, 2, what);
        EXPECT_SUBSTR(r.err, "takes no value", what);
        cli_free(&r);
        continue;
      }
      r = cli(e, "%s %s='%s'%s --help", v, o[i].name, o[i].example, second);
      EXPECT_RC(r, 0, what); /* --opt=value */
      EXPECT_SUBSTR(r.out, "Usage", what);
      cli_free(&r);
      r = cli(e, "%s %s '%s'%s --help", v, o[i].name, o[i].example, second);
      EXPECT_RC(r, 0, what); /* --opt value */
      cli_free(&r);
      r = cli(e, "%s %s", v, o[i].name);
      EXPECT_RC(r, 2, what); /* the value missing */
      char msg[256];
      snprintf(msg, sizeof msg, "%s%s needs a", prefix, o[i].name);
      EXPECT_SUBSTR(r.err, msg, what);
      cli_free(&r);
      if (strcmp(o[i].bad, "-")) {
        r = cli(e, "%s %s='%s'%s", v, o[i].name, o[i].bad, second);
        EXPECT_RC(r, 2, what); /* a value of the wrong type */
        snprintf(msg, sizeof msg, "%s%s expects ", prefix, o[i].name);
        EXPECT_SUBSTR(r.err, msg, what);
        snprintf(msg, sizeof msg, ", got '%s'", o[i].bad);
        EXPECT_SUBSTR(r.err, msg, what);
        cli_free(&r);
      }
      checked++;
    }
  }
  printf("%zu valued options of %zu commands parsed as --opt=value and --opt value\n", checked,
         N_COMMANDS);
  assert_true(checked > 60);
}

/* An unknown option exits 2 with one wording, and a missing input file exits 3, in every
 * command. */
static void test_one_exit_code_per_error_kind(void **state) {
  const cli_env *e = *state;
  static const struct {
    const char *command, *bad_input;
  } cases[] = {
      {"main", "/nonexistent/t.csv"},
      {"fit", "fit --tensile /nonexistent/t.csv --json"},
      {"batch", "fit --batch /nonexistent/dir -o out"},
      {"predict", "predict /nonexistent/p.json --tensile /nonexistent/t.csv"},
      {"simulate", "simulate /nonexistent/p.json"},
      {"check", "check /nonexistent/p.json"},
      {"measure", "measure /nonexistent/trace.csv"},
      {"dma", "dma /nonexistent/sweep.csv"},
      {"sweep", "sweep /nonexistent/p.json --kind area"},
      {"synth", "synth /nonexistent/p.json -o s.csv"},
      {"refit", "refit /nonexistent/p.json --json"},
      {"reference", "reference --tensile /nonexistent/t.csv -o r.json"},
      {"export", "export --format abaqus /nonexistent/p.json"},
  };
  assert_int_equal(sizeof cases / sizeof cases[0], N_COMMANDS);
  for (size_t c = 0; c < N_COMMANDS; c++) {
    const char *cmd = cases[c].command;
    const char *v = !strcmp(cmd, "batch") ? "fit --batch d -o out" : verb(cmd);
    cli_result r = cli(e, "%s --bogus", v);
    EXPECT_RC(r, 2, cmd);
    char want[160];
    if (!strcmp(cmd, "main")) snprintf(want, sizeof want, "deapfit: unknown option '--bogus' (see deapfit help main)");
    else
      snprintf(want, sizeof want, "deapfit %s: unknown option '--bogus' (see deapfit help %s)",
               !strcmp(cmd, "batch") ? "fit --batch" : cmd, cmd);
    EXPECT_SUBSTR(r.err, want, cmd);
    cli_free(&r);
    r = cli(e, "%s", cases[c].bad_input);
    EXPECT_RC(r, 3, cases[c].bad_input);
    cli_free(&r);
  }
  cli_result r;
  /* a backend's name is exact, as the library looks it up: a usage error, not a failed fit */
  r = cli(e, "fit --tensile '%s/tensile.csv' --backend GSL --json", SAMPLE_DIR);
  EXPECT_RC(r, 2, "fit --backend GSL");
  EXPECT_SUBSTR(r.err, "deapfit fit: --backend expects gsl, ceres or lm, got 'GSL'", "--backend GSL");
  cli_free(&r);
  /* options that do not go together are a usage error too (export exited 3, the bad-input code) */
  r = cli(e, "export --format ansys --moduli long-term '%s/fits/vhb4910-synthetic.json'",
          DEAP_SOURCE_DIR);
  EXPECT_RC(r, 2, "export --format ansys --moduli long-term");
  EXPECT_SUBSTR(r.err, "deapfit export: --moduli long-term applies to --format abaqus only", "export");
  cli_free(&r);
}

/* Whether text names the option word (not as part of a longer one). */
static int names(const char *text, const char *word) {
  const size_t len = strlen(word);
  for (const char *s = strstr(text, word); s; s = strstr(s + 1, word))
    if (!(isalnum((unsigned char)s[len]) || s[len] == '-') && (s == text || s[-1] != '-')) return 1;
  return 0;
}

/* Every option of a command's table is named in its help (the help is the table). */
static void test_help_names_every_option(void **state) {
  const cli_env *e = *state;
  opt_line o[MAX_OPTS];
  for (size_t c = 0; c < N_COMMANDS; c++) {
    const size_t n = read_options(e, commands[c], o);
    cli_result r = cli(e, "help %s", commands[c]);
    EXPECT_RC(r, 0, commands[c]);
    for (size_t i = 0; i < n; i++)
      if (!names(r.out, o[i].name) && !(strcmp(o[i].alias, "-") && names(r.out, o[i].alias)))
        fail_msg("help %s does not name %s", commands[c], o[i].name);
    cli_free(&r);
  }
}

/* One meaning per option name: the same kind of value, the same choices and unit, in every
 * command that has it. */
static void test_one_meaning_per_name(void **state) {
  const cli_env *e = *state;
  static opt_line all[N_COMMANDS][MAX_OPTS];
  size_t n[N_COMMANDS], shared = 0;
  for (size_t c = 0; c < N_COMMANDS; c++) n[c] = read_options(e, commands[c], all[c]);
  for (size_t c = 0; c < N_COMMANDS; c++)
    for (size_t i = 0; i < n[c]; i++)
      for (size_t d = c + 1; d < N_COMMANDS; d++)
        for (size_t j = 0; j < n[d]; j++) {
          const opt_line *a = &all[c][i], *b = &all[d][j];
          if (strcmp(a->name, b->name)) continue;
          shared++;
          /* a whole number may take an extra word in one command (simulate --cycles steady):
           * its numbers still mean the same */
          const int words_extend = !strcmp(a->kind, "number") && !strcmp(b->kind, "number") &&
                                   (!strcmp(a->choices, "-") || !strcmp(b->choices, "-"));
          if (a->values != b->values || strcmp(a->kind, b->kind) ||
              (strcmp(a->choices, b->choices) && !words_extend) ||
              strcmp(a->unit, b->unit) || strcmp(a->alias, b->alias))
            fail_msg("%s means two things: in %s %d %s value(s) [%s] unit %s alias %s; in %s %d "
                     "%s [%s] unit %s alias %s", a->name, commands[c], a->values, a->kind,
                     a->choices, a->unit, a->alias, commands[d], b->values, b->kind, b->choices,
                     b->unit, b->alias);
        }
  printf("%zu option names shared between two commands, each with one meaning\n", shared);
  assert_true(shared > 20);
}

/* A fit with --slack cut, in a directory holding a file named `cut`: the record keeps the
 * value (the former recorder, not knowing --slack took a value, made `cut` an input file), and
 * refit reproduces the fit. Same for --formulation. */
static void test_refit_slack_cut(void **state) {
  const cli_env *e = *state;
  char *cut = path_in(e, "cut"), *cauchy = path_in(e, "cauchy");
  spit(cut, "stretch,stress [kPa]\n1,0\n2,10\n");
  spit(cauchy, "stretch,stress [kPa]\n1,0\n2,10\n");
  cli_result r = cli(e, "'%s/tensile.csv' --slack cut --formulation cauchy --prony-terms 0 "
                        "--no-simulate --no-prediction-error -o p1.json", SAMPLE_DIR);
  EXPECT_RC(r, 0, "fit with --slack cut");
  cli_free(&r);
  char *p1 = path_in(e, "p1.json");
  json_t *j = load_json_file(p1);
  json_t *args = jget(j, "tool.arguments");
  assert_true(json_is_array(args));
  char *text = json_dumps(args, JSON_COMPACT);
  EXPECT_SUBSTR(text, "\"--slack\",\"cut\"", "recorded --slack cut");
  EXPECT_SUBSTR(text, "\"--formulation\",\"cauchy\"", "recorded --formulation cauchy");
  if (strstr(text, "/cut\"") || strstr(text, "/cauchy\"")) fail_msg("a value recorded as a file: %s", text);
  free(text);
  r = cli(e, "refit p1.json -o p2.json");
  EXPECT_RC(r, 0, "refit of --slack cut");
  EXPECT_SUBSTR(r.err, "the same 1 input file(s)", "refit inputs");
  cli_free(&r);
  /* a fit option given to refit follows the recorded ones (it overrides them); an input file is
   * refused */
  r = cli(e, "refit p1.json --slack film --json");
  EXPECT_RC(r, 0, "refit --slack film");
  json_t *over = json_loads(r.out, 0, NULL);
  assert_non_null(over);
  assert_string_equal(jstr(over, "model.slack"), "film");
  json_decref(over);
  cli_free(&r);
  r = cli(e, "refit p1.json --tensile cut --json");
  EXPECT_RC(r, 2, "refit --tensile");
  EXPECT_SUBSTR(r.err, "the input files are the recorded ones", "refit --tensile");
  cli_free(&r);
  char *p2 = path_in(e, "p2.json");
  json_t *k = load_json_file(p2);
  assert_string_equal(jstr(j, "model.slack"), "cut");
  assert_string_equal(jstr(k, "model.slack"), "cut");
  assert_string_equal(jstr(k, "model.formulation"), jstr(j, "model.formulation"));
  TU_ASSERT_REL(jnum(k, "yeoh.C10.value"), jnum(j, "yeoh.C10.value"), 0, "refit C10");
  json_decref(j);
  json_decref(k);
  free(p1);
  free(p2);
  free(cut);
  free(cauchy);
}

/* refit takes -o, --force, --plot, --json and -v only from its own command line: output options
 * written into a parameter file's record are dropped. */
static void test_refit_ignores_recorded_outputs(void **state) {
  const cli_env *e = *state;
  char *evil = path_in(e, "evil.json"), *plots = path_in(e, "plots"), *p = path_in(e, "p.json");
  spit(evil, "{}");
  json_t *root = load_json_file(DEAP_SOURCE_DIR "/fits/vhb4910-synthetic.json");
  json_t *args = json_array();
  char tensile[2048];
  snprintf(tensile, sizeof tensile, "%s/tensile.csv", SAMPLE_DIR);
  const char *items[] = {"--tensile", tensile, "--prony-terms", "0", "--force", "-o", evil,
                         "--plot", plots, "--output", evil, "--json"};
  for (size_t i = 0; i < sizeof items / sizeof items[0]; i++)
    json_array_append_new(args, json_string(items[i]));
  json_object_set_new(json_object_get(root, "tool"), "arguments", args);
  assert_int_equal(json_dump_file(root, p, JSON_INDENT(2)), 0);
  json_decref(root);
  cli_result r = cli(e, "refit p.json -o again.json");
  EXPECT_RC(r, 0, "refit with output options in the record");
  cli_free(&r);
  char *text = tu_read_file(evil);
  assert_string_equal(text, "{}"); /* not replaced: --force and -o came from the file */
  free(text);
  assert_false(exists(plots));
  char *again = path_in(e, "again.json");
  assert_true(exists(again));
  free(again);
  free(evil);
  free(plots);
  free(p);
}

static const char *input_mode(json_t *j, size_t i) {
  return json_string_value(json_object_get(json_array_get(json_object_get(j, "inputs"), i), "mode"));
}

/* --mode applies to the files given after it, in fit, predict and check: a --mode after the only
 * file changes nothing, before it changes the result; between two files, the second has it. */
static void test_mode_applies_to_files_after_it(void **state) {
  const cli_env *e = *state;
#define TRUTH "'" SAMPLE_DIR "/truth-params.json'"
  static const char *const forms[][3] = {
      /* %s = the tensile file */
      {"predict " TRUTH " --tensile '%s' --json", "predict " TRUTH " --tensile '%s' --mode equibiaxial --json",
       "predict " TRUTH " --mode equibiaxial --tensile '%s' --json"},
      {"check --tensile '%s' --against " TRUTH " --json",
       "check --tensile '%s' --mode equibiaxial --against " TRUTH " --json",
       "check --mode equibiaxial --tensile '%s' --against " TRUTH " --json"},
  };
  char tensile[2048];
  snprintf(tensile, sizeof tensile, "%s/tensile.csv", SAMPLE_DIR);
  for (size_t f = 0; f < sizeof forms / sizeof forms[0]; f++) {
    cli_result r[3];
    for (int k = 0; k < 3; k++) r[k] = cli(e, forms[f][k], tensile);
    for (int k = 0; k < 3; k++)
      if (r[k].rc != 0 && r[k].rc != 8 && r[k].rc != 9)
        fail_msg("%s: exit %d: %.500s", forms[f][k], r[k].rc, r[k].err);
    if (strcmp(r[0].out, r[1].out))
      fail_msg("%s: a --mode after the only file changed the result", forms[f][1]);
    if (!strcmp(r[0].out, r[2].out))
      fail_msg("%s: a --mode before the file did not change the result", forms[f][2]);
    for (int k = 0; k < 3; k++) cli_free(&r[k]);
  }
  cli_result r = cli(e, "fit --tensile '%s' --mode equibiaxial --prony-terms 0 --json", tensile);
  EXPECT_RC(r, 0, "fit, --mode after the file");
  json_t *j = json_loads(r.out, 0, NULL);
  assert_non_null(j);
  assert_string_equal(input_mode(j, 0), "uniaxial");
  json_decref(j);
  cli_free(&r);
  r = cli(e, "fit --mode equibiaxial --tensile '%s' --prony-terms 0 --json", tensile);
  EXPECT_RC(r, 0, "fit, --mode before the file");
  j = json_loads(r.out, 0, NULL);
  assert_non_null(j);
  assert_string_equal(input_mode(j, 0), "equibiaxial");
  json_decref(j);
  cli_free(&r);
  r = cli(e, "synth " TRUTH " -o other.csv --stretch-max 2 --points 60");
  EXPECT_RC(r, 0, "a second file");
  cli_free(&r);
  r = cli(e, "fit --tensile '%s' --mode equibiaxial --tensile other.csv --prony-terms 0 "
             "--no-prediction-error --json", tensile);
  EXPECT_RC(r, 0, "two files, --mode between them");
  j = json_loads(r.out, 0, NULL);
  assert_non_null(j);
  assert_string_equal(input_mode(j, 0), "uniaxial");
  assert_string_equal(input_mode(j, 1), "equibiaxial");
  json_decref(j);
  cli_free(&r);
#undef TRUTH
}

/* `--` ends the options: a file named like an option is a file. */
static void test_double_dash(void **state) {
  const cli_env *e = *state;
  char cmd[4096], out[256];
  snprintf(cmd, sizeof cmd, "cp '%s/tensile.csv' '%s/--json'", SAMPLE_DIR, e->dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  cli_result r = cli(e, "--no-simulate --prony-terms 0 -- --json");
  EXPECT_RC(r, 0, "-- then a file called --json");
  EXPECT_SUBSTR(r.out, "fit of 1 file", "the report, not JSON");
  cli_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_setup_teardown(test_every_option_both_forms, setup, teardown),
      cmocka_unit_test_setup_teardown(test_one_exit_code_per_error_kind, setup, teardown),
      cmocka_unit_test_setup_teardown(test_help_names_every_option, setup, teardown),
      cmocka_unit_test_setup_teardown(test_one_meaning_per_name, setup, teardown),
      cmocka_unit_test_setup_teardown(test_refit_slack_cut, setup, teardown),
      cmocka_unit_test_setup_teardown(test_refit_ignores_recorded_outputs, setup, teardown),
      cmocka_unit_test_setup_teardown(test_mode_applies_to_files_after_it, setup, teardown),
      cmocka_unit_test_setup_teardown(test_double_dash, setup, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
