/* FE export (deapfit/fe_export.h): every number of the written Abaqus and Ansys cards parsed
 * back and compared with the material converted by hand (1 MPa = 1e6 Pa, D1 = 2 / (R * 2 C10),
 * long-term = g_inf * instantaneous), the declared conventions on the cards, what CalculiX
 * ignores and the factor it is off by, the constants flagged not identifiable, the Ansys material
 * number, the refusals, no internal reference in anything a user reads, and `deapfit export`
 * (stdout, -o, never overwriting without --force, the nominal-QLV warning, --material-id, the
 * flags read from the parameter file). */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/deapfit.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#define SAMPLE_PARAMS DEAP_SOURCE_DIR "/datasets/vhb4910-synthetic/truth-params.json"

static deap_material sample_material(void) {
  deap_material m = {.C10 = 35000,
                     .C20 = -250,
                     .C30 = 6,
                     .n_prony = 3,
                     .g = {0.45, 0.2, 0.12},
                     .tau = {4, 40, 400}};
  return m;
}

static char *export_text(const deap_material *m, const deap_fe_options *o) {
  char *text = NULL;
  deap_error err;
  deap_error_clear(&err);
  const int rc = deap_fe_export(m, o, &text, &err);
  if (rc) fail_msg("deap_fe_export: %s", err.message);
  assert_non_null(text);
  return text;
}

/* The line after the first line that starts with key (case-insensitive) and is not a comment,
 * skipping comment lines ("**" or "!"); NULL if absent. *keyline receives the keyword line. */
static const char *data_after(const char *text, const char *key, const char **keyline) {
  for (const char *s = text; s && *s; s = strchr(s, '\n') ? strchr(s, '\n') + 1 : NULL) {
    if (strncasecmp(s, key, strlen(key))) continue;
    if (keyline) *keyline = s;
    const char *d = strchr(s, '\n');
    while (d && (d[1] == '!' || (d[1] == '*' && d[2] == '*'))) d = strchr(d + 1, '\n');
    return d ? d + 1 : NULL;
  }
  return NULL;
}

/* Comma-separated numbers of one line (after skip leading fields) into v; returns the count. */
static int parse_line(const char *line, int skip, double *v, int max) {
  int n = 0, field = 0;
  const char *s = line;
  while (*s && *s != '\n') {
    if (field >= skip) {
      char *end;
      const double x = strtod(s, &end);
      if (end == s) fail_msg("not a number at '%.40s'", s);
      if (n < max) v[n] = x;
      n++;
      s = end;
    }
    while (*s && *s != ',' && *s != '\n') s++;
    if (*s == ',') s++;
    field++;
  }
  return n;
}

static int line_has(const char *line, const char *what) {
  const char *e = strchr(line, '\n');
  const size_t n = e ? (size_t)(e - line) : strlen(line);
  char buf[512];
  snprintf(buf, sizeof buf, "%.*s", (int)n, line);
  return strstr(buf, what) != NULL;
}

/* The Abaqus card against the material: Yeoh line, moduli keyword, D1, every Prony line. */
static void check_abaqus(const deap_material *m, const deap_fe_options *o, double stress_scale) {
  char *text = export_text(m, o);
  const char *kw = NULL, *d = data_after(text, "*HYPERELASTIC", &kw);
  assert_non_null(d);
  assert_true(line_has(kw, "YEOH"));
  const int long_term = o->moduli == DEAP_FE_MODULI_LONG_TERM;
  const double g_inf = 1 - m->g[0] - m->g[1] - m->g[2] - m->g[3];
  if (m->n_prony > 0)
    assert_true(line_has(kw, long_term ? "MODULI=LONG TERM" : "MODULI=INSTANTANEOUS"));
  else assert_false(line_has(kw, "MODULI"));
  double v[8];
  assert_int_equal(parse_line(d, 0, v, 8), 6);
  const double s = stress_scale * (long_term && m->n_prony ? g_inf : 1.0);
  TU_ASSERT_REL(v[0], m->C10 * s, 1e-11, "C10 on the card");
  TU_ASSERT_REL(v[1], m->C20 * s, 1e-11, "C20 on the card");
  TU_ASSERT_REL(v[2], m->C30 * s, 1e-11, "C30 on the card");
  /* K0 = 2/D1 and mu0 = 2 C10 (instantaneous), so K0/mu0 = 1 / (D1 C10) = bulk_ratio */
  const double k_relax = long_term && o->bulk == DEAP_FE_BULK_AS_SHEAR ? g_inf : 1.0;
  TU_ASSERT_REL(1 / (v[3] * k_relax * m->C10 * stress_scale), o->bulk_ratio, 1e-11, "K0/mu0");
  assert_true(v[4] == 0 && v[5] == 0);
  const char *p = data_after(text, "*VISCOELASTIC", &kw);
  if (m->n_prony == 0) {
    assert_null(p);
  } else {
    assert_true(line_has(kw, "TIME=PRONY"));
    for (int k = 0; k < m->n_prony; k++) {
      assert_int_equal(parse_line(p, 0, v, 8), 3);
      TU_ASSERT_REL(v[0], m->g[k], 1e-11, "g_i");
      assert_true(v[1] == (o->bulk == DEAP_FE_BULK_AS_SHEAR ? m->g[k] : 0.0));
      TU_ASSERT_REL(v[2], m->tau[k], 1e-11, "tau_i");
      p = strchr(p, '\n') + 1;
    }
    assert_true(*p == '\0' || *p == '*'); /* no extra Prony line */
  }
  free(text);
}

static void test_abaqus_round_trip(void **state) {
  (void)state;
  deap_material m = sample_material();
  deap_fe_options o = deap_fe_default_options();
  check_abaqus(&m, &o, 1.0);
  o.units = DEAP_FE_UNITS_MM_N_S;
  check_abaqus(&m, &o, 1e-6);
  o.units = DEAP_FE_UNITS_MM_TONNE_S;
  o.bulk = DEAP_FE_BULK_AS_SHEAR;
  o.bulk_ratio = 5000;
  check_abaqus(&m, &o, 1e-6);
  o.moduli = DEAP_FE_MODULI_LONG_TERM;
  check_abaqus(&m, &o, 1e-6);
  o.bulk = DEAP_FE_BULK_ELASTIC;
  check_abaqus(&m, &o, 1e-6);
  m.n_prony = 0;
  m.g[0] = m.g[1] = m.g[2] = 0;
  check_abaqus(&m, &o, 1e-6);
}

static void test_abaqus_comments_and_density(void **state) {
  (void)state;
  deap_material m = sample_material();
  deap_fe_options o = deap_fe_default_options();
  o.units = DEAP_FE_UNITS_MM_N_S;
  o.density_kg_m3 = 960;
  o.material_name = "VHB_4910";
  char *text = export_text(&m, &o);
  assert_non_null(strstr(text, "*MATERIAL, NAME=VHB_4910\n"));
  double v[2];
  const char *d = data_after(text, "*DENSITY", NULL);
  assert_non_null(d);
  assert_int_equal(parse_line(d, 0, v, 2), 1);
  TU_ASSERT_REL(v[0], 960e-12, 1e-12, "density in tonne/mm^3");
  assert_non_null(strstr(text, "units: mm-N-s (stress MPa"));
  assert_non_null(strstr(text, "INSTANTANEOUS Yeoh constants"));
  assert_non_null(strstr(text, "fitted with QLV on the NOMINAL stress. WARNING"));
  assert_non_null(deap_fe_formulation_warning(&m));
  /* every comment line is a comment to Abaqus; no other line may start with '*' unless a keyword */
  for (const char *s = text; *s; s = strchr(s, '\n') + 1)
    if (s[0] != '*') assert_true(s[0] == '-' || (s[0] >= '0' && s[0] <= '9'));
  free(text);
  m.formulation = DEAP_FORM_QLV_CAUCHY;
  text = export_text(&m, &o);
  assert_null(strstr(text, "NOMINAL"));
  assert_non_null(strstr(text, "fitted with QLV on the Cauchy stress"));
  assert_null(deap_fe_formulation_warning(&m));
  free(text);
  m.formulation = DEAP_FORM_QLV_NOMINAL;
  m.n_prony = 0; /* a purely hyperelastic set has no formulation to warn about */
  assert_null(deap_fe_formulation_warning(&m));
}

/* The Ansys card: TBDATA of TB,HYPER and TB,PRONY (six values per TBDATA, start index first). */
static void check_ansys(const deap_material *m, const deap_fe_options *o, double stress_scale) {
  char *text = export_text(m, o);
  const char *kw = NULL, *d = data_after(text, "TB,HYPER", &kw);
  assert_non_null(d);
  char want[64];
  snprintf(want, sizeof want, "TB,HYPER,%d,1,3,YEOH", o->material_id);
  assert_true(line_has(kw, want));
  snprintf(want, sizeof want, "= MAT %d.", o->material_id);
  assert_non_null(strstr(text, want));
  double v[16];
  assert_true(!strncmp(d, "TBDATA,1,", 9));
  assert_int_equal(parse_line(d, 2, v, 16), 6);
  TU_ASSERT_REL(v[0], m->C10 * stress_scale, 1e-11, "C10 (TBDATA)");
  TU_ASSERT_REL(v[1], m->C20 * stress_scale, 1e-11, "C20 (TBDATA)");
  TU_ASSERT_REL(v[2], m->C30 * stress_scale, 1e-11, "C30 (TBDATA)");
  TU_ASSERT_REL(1 / (v[3] * m->C10 * stress_scale), o->bulk_ratio, 1e-11, "K0/mu0 (TBDATA)");
  const char *p = data_after(text, "TB,PRONY", &kw);
  snprintf(want, sizeof want, "TB,PRONY,%d,1,%d,SHEAR", o->material_id, m->n_prony);
  assert_true(line_has(kw, want));
  int got = 0;
  while (p && !strncmp(p, "TBDATA,", 7)) {
    int start = atoi(p + 7);
    assert_int_equal(start, got + 1);
    const int n = parse_line(p, 2, v + got, 16 - got);
    assert_true(n <= 6);
    got += n;
    p = strchr(p, '\n') + 1;
  }
  assert_int_equal(got, 2 * m->n_prony);
  for (int k = 0; k < m->n_prony; k++) {
    TU_ASSERT_REL(v[2 * k], m->g[k], 1e-11, "alpha_i");
    TU_ASSERT_REL(v[2 * k + 1], m->tau[k], 1e-11, "tau_i (TBDATA)");
  }
  snprintf(want, sizeof want, "TB,PRONY,%d,1,%d,BULK", o->material_id, m->n_prony);
  assert_true((strstr(text, want) != NULL) == (o->bulk == DEAP_FE_BULK_AS_SHEAR));
  assert_true((strstr(text, ",BULK") != NULL) == (o->bulk == DEAP_FE_BULK_AS_SHEAR));
  /* every TB and MP command names the material number, no other */
  for (const char *q = text; *q; q = strchr(q, '\n') + 1) {
    if (strncmp(q, "TB,", 3) && strncmp(q, "MP,DENS,", 8)) continue;
    const char *num = strchr(q + 3, ',') + 1;
    if (atoi(num) != o->material_id) fail_msg("'%.40s' is not material %d", q, o->material_id);
  }
  free(text);
}

static void test_ansys_round_trip(void **state) {
  (void)state;
  deap_material m = sample_material();
  deap_fe_options o = deap_fe_default_options();
  o.format = DEAP_FE_ANSYS;
  check_ansys(&m, &o, 1.0);
  o.units = DEAP_FE_UNITS_MM_N_S;
  o.bulk = DEAP_FE_BULK_AS_SHEAR;
  check_ansys(&m, &o, 1e-6);
  /* four terms: eight values over two TBDATA lines */
  m.n_prony = 4;
  m.g[3] = 0.05;
  m.tau[3] = 4000;
  check_ansys(&m, &o, 1e-6);
  o.material_id = 17;
  o.density_kg_m3 = 960;
  check_ansys(&m, &o, 1e-6);
}

/* text contains word, ignoring case. */
static int contains_ci(const char *text, const char *word) {
  for (const char *s = text; *s; s++)
    if (!strncasecmp(s, word, strlen(word))) return 1;
  return 0;
}

/* The number after the first occurrence of key in text; NAN when absent. */
static double number_after(const char *text, const char *key) {
  const size_t n = strlen(key);
  for (size_t i = 0; text[i]; i++)
    if (!strncmp(text + i, key, n)) return atof(text + i + n);
  return NAN;
}

/* The Abaqus card says what CalculiX ignores and what that does: elastic with the constants
 * written, too stiff at long times by 1/g_inf (instantaneous moduli) or too soft at t = 0 by
 * g_inf (long-term), the factor of the material at hand. Nothing to say without Prony terms,
 * nor on the Ansys card. */
static void test_calculix_note(void **state) {
  (void)state;
  deap_material m = sample_material();
  const double g_inf = 1 - 0.45 - 0.2 - 0.12;
  deap_fe_options o = deap_fe_default_options();
  char *text = export_text(&m, &o);
  assert_non_null(strstr(text, "CalculiX (2.20) reads this deck only in part: it ignores "
                               "MODULI=INSTANTANEOUS"));
  assert_non_null(strstr(text, "*VISCOELASTIC, TIME=PRONY (\"Card image cannot be interpreted\""));
  assert_non_null(strstr(text, "exits 0 with a\n**   PURELY ELASTIC material"));
  TU_ASSERT_REL(number_after(text, "too stiff at long times (t >> 400 s) by 1/g_inf = "),
                1 / g_inf, 1e-3, "the factor on the card");
  assert_null(strstr(text, "also read by CalculiX"));
  free(text);
  o.moduli = DEAP_FE_MODULI_LONG_TERM;
  text = export_text(&m, &o);
  assert_non_null(strstr(text, "it ignores MODULI=LONG TERM"));
  TU_ASSERT_REL(number_after(text, "too soft at t = 0 by g_inf = "), g_inf, 1e-3, "g_inf");
  free(text);
  o = deap_fe_default_options();
  m.n_prony = 0;
  text = export_text(&m, &o);
  assert_null(strstr(text, "reads this deck only in part"));
  free(text);
  m = sample_material();
  o.format = DEAP_FE_ANSYS;
  text = export_text(&m, &o);
  assert_null(strstr(text, "CalculiX (2.20)"));
  free(text);
}

/* The constants the fit flagged are named on both cards; none flagged, no such line. */
static void test_not_identifiable(void **state) {
  (void)state;
  deap_material m = sample_material();
  deap_fe_options o = deap_fe_default_options();
  for (int f = 0; f < 2; f++) {
    o.format = f ? DEAP_FE_ANSYS : DEAP_FE_ABAQUS;
    const char *cm = f ? "!" : "**";
    o.not_identifiable = 0;
    char *text = export_text(&m, &o);
    assert_null(strstr(text, "NOT IDENTIFIABLE"));
    free(text);
    o.not_identifiable = 1ul << 1 | 1ul << 2 | 1ul << 4 | 1ul << 7; /* C20, C30, tau_1, g_3 */
    text = export_text(&m, &o);
    char want[160];
    snprintf(want, sizeof want, "%s NOT IDENTIFIABLE (flagged by the fit", cm);
    assert_non_null(strstr(text, want));
    snprintf(want, sizeof want, "%s   C20, C30, tau_1, g_3.\n", cm);
    if (!strstr(text, want)) fail_msg("card lacks '%s':\n%s", want, text);
    free(text);
  }
}

/* Nothing a user reads cites an issue number: the cards, the warning, and (a grep over the
 * sources) no string literal anywhere in the library or the CLI. */
static void test_no_internal_references(void **state) {
  (void)state;
  deap_material m = sample_material();
  deap_fe_options o = deap_fe_default_options();
  for (int f = 0; f < 2; f++) {
    o.format = f ? DEAP_FE_ANSYS : DEAP_FE_ABAQUS;
    char *text = export_text(&m, &o);
    if (contains_ci(text, "issue")) fail_msg("card cites an issue:\n%s", text);
    free(text);
  }
  assert_false(contains_ci(deap_fe_formulation_warning(&m), "issue"));
  char cmd[1024], out[8192];
  snprintf(cmd, sizeof cmd, "grep -rnE '\"[^\"]*[Ii]ssues? ?#?[0-9]' '%s/src' '%s/include'",
           DEAP_SOURCE_DIR, DEAP_SOURCE_DIR);
  if (tu_run(cmd, out, sizeof out) != 1) fail_msg("a string literal cites an issue:\n%s", out);
}

static void expect_refused(const deap_material *m, const deap_fe_options *o, const char *what) {
  char *text = (char *)1;
  deap_error err;
  deap_error_clear(&err);
  assert_int_equal(deap_fe_export(m, o, &text, &err), DEAP_EINVAL);
  assert_null(text);
  if (!strstr(err.message, what)) fail_msg("message '%s' lacks '%s'", err.message, what);
}

static void test_refusals(void **state) {
  (void)state;
  deap_material m = sample_material();
  deap_fe_options o = deap_fe_default_options();
  m.C10 = 0;
  expect_refused(&m, &o, "C10 must be finite and > 0");
  m = sample_material();
  m.C30 = NAN;
  expect_refused(&m, &o, "Yeoh constants");
  m = sample_material();
  m.g[2] = 0.5;
  expect_refused(&m, &o, "sum to");
  m.g[2] = 0.35; /* g_inf = 0 */
  o.moduli = DEAP_FE_MODULI_LONG_TERM;
  expect_refused(&m, &o, "no long-term moduli");
  m = sample_material();
  o.format = DEAP_FE_ANSYS;
  expect_refused(&m, &o, "Abaqus format only");
  o = deap_fe_default_options();
  o.bulk_ratio = 1;
  expect_refused(&m, &o, "bulk_ratio");
  o = deap_fe_default_options();
  o.material_name = "1bad name";
  expect_refused(&m, &o, "material_name");
  o = deap_fe_default_options();
  o.format = DEAP_FE_ANSYS;
  o.material_id = 0;
  expect_refused(&m, &o, "material_id");
  m.tau[1] = 0;
  o = deap_fe_default_options();
  expect_refused(&m, &o, "Prony term 2");
  deap_fe_format f;
  deap_fe_units u;
  assert_int_equal(deap_fe_format_parse("ABAQUS", &f), 0);
  assert_int_equal(f, DEAP_FE_ABAQUS);
  assert_int_equal(deap_fe_format_parse("nastran", &f), DEAP_EINVAL);
  assert_int_equal(deap_fe_units_parse("MM-n-S", &u), 0);
  assert_int_equal(u, DEAP_FE_UNITS_MM_N_S);
  assert_int_equal(deap_fe_units_parse("cgs", &u), DEAP_EINVAL);
}

/* `deapfit export`: stdout, -o, no overwrite without --force, the warning on stderr. */
static void test_cli_export(void **state) {
  (void)state;
  char *dir = tu_tempdir();
  assert_non_null(dir);
  char cmd[2048], out[16384], path[1024];
  snprintf(path, sizeof path, "%s/vhb.inp", dir);
  snprintf(cmd, sizeof cmd, "'%s' export --format abaqus '%s' --units mm-N-s -o '%s'", DEAP_CLI,
           SAMPLE_PARAMS, path);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_non_null(strstr(out, "warning: this parameter set was fitted with QLV on the nominal"));
  char *first = tu_read_file(path);
  assert_non_null(first);
  deap_material m = sample_material();
  deap_fe_options o = deap_fe_default_options();
  o.units = DEAP_FE_UNITS_MM_N_S;
  o.source = SAMPLE_PARAMS;
  char *lib = export_text(&m, &o);
  assert_string_equal(first, lib); /* the command writes what the library makes of the file */
  free(lib);
  /* a second run refuses to replace the file, and leaves it as it was */
  snprintf(cmd, sizeof cmd, "'%s' export --format ansys '%s' -o '%s'", DEAP_CLI, SAMPLE_PARAMS,
           path);
  assert_int_equal(tu_run(cmd, out, sizeof out), 5);
  assert_non_null(strstr(out, "exists"));
  char *again = tu_read_file(path);
  assert_string_equal(first, again);
  free(again);
  snprintf(cmd, sizeof cmd, "'%s' export --format ansys '%s' -o '%s' --force", DEAP_CLI,
           SAMPLE_PARAMS, path);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  again = tu_read_file(path);
  assert_non_null(strstr(again, "TB,HYPER,1,1,3,YEOH"));
  free(again);
  free(first);
  /* --material-id: the Ansys material number; refused for Abaqus and below 1 */
  snprintf(cmd, sizeof cmd, "'%s' export --format ansys --material-id 12 '%s'", DEAP_CLI,
           SAMPLE_PARAMS);
  assert_int_equal(tu_run(cmd, out, sizeof out), 0);
  assert_non_null(strstr(out, "TB,HYPER,12,1,3,YEOH"));
  assert_non_null(strstr(out, "TB,PRONY,12,1,3,SHEAR"));
  assert_null(strstr(out, "TB,HYPER,1,"));
  /* the flags of the parameter file: a copy with C20 and tau_1 marked not identifiable */
  char *json = tu_read_file(DEAP_SOURCE_DIR "/fits/vhb4910-synthetic.json");
  assert_non_null(json);
  const char *keys[2] = {"\"C20\": {", "\"tau\": {"};
  for (int k = 0; k < 2; k++) { /* the first "identifiable": true after each key -> false */
    const char *at = strstr(json, keys[k]);
    assert_non_null(at);
    const char *flag = strstr(at, "\"identifiable\": true");
    assert_non_null(flag);
    const size_t head = (size_t)(flag - json), n = strlen(json) + 2;
    char *copy = malloc(n);
    assert_non_null(copy);
    snprintf(copy, n, "%.*s\"identifiable\": false%s", (int)head, json,
             flag + strlen("\"identifiable\": true"));
    free(json);
    json = copy;
  }
  snprintf(path, sizeof path, "%s/flagged.json", dir);
  FILE *fj = fopen(path, "w");
  assert_non_null(fj);
  fputs(json, fj);
  assert_int_equal(fclose(fj), 0);
  free(json);
  snprintf(cmd, sizeof cmd, "'%s' export --format abaqus '%s'", DEAP_CLI, path);
  if (tu_run(cmd, out, sizeof out) != 0) fail_msg("export of the flagged copy failed: %s", out);
  if (!strstr(out, "**   C20, tau_1.\n")) fail_msg("flags not on the card:\n%s", out);
  /* usage errors */
  const char *bad[] = {"export '" SAMPLE_PARAMS "'", "export --format nastran '" SAMPLE_PARAMS "'",
                       "export --format abaqus --units cgs '" SAMPLE_PARAMS "'",
                       "export --format abaqus --bulk-ratio 0.5 '" SAMPLE_PARAMS "'",
                       "export --format abaqus --material-id 2 '" SAMPLE_PARAMS "'",
                       "export --format ansys --material-id 0 '" SAMPLE_PARAMS "'",
                       "export --format ansys --material-id x '" SAMPLE_PARAMS "'"};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    snprintf(cmd, sizeof cmd, "'%s' %s", DEAP_CLI, bad[i]);
    if (tu_run(cmd, out, sizeof out) != 2) fail_msg("'%s' did not exit 2: %s", bad[i], out);
  }
  snprintf(cmd, sizeof cmd, "'%s' export --format abaqus '%s/missing.json'", DEAP_CLI, dir);
  assert_int_equal(tu_run(cmd, out, sizeof out), 3);
  tu_rmtree(dir);
  free(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_abaqus_round_trip), cmocka_unit_test(test_abaqus_comments_and_density),
      cmocka_unit_test(test_ansys_round_trip),  cmocka_unit_test(test_refusals),
      cmocka_unit_test(test_cli_export),
      cmocka_unit_test(test_calculix_note),
      cmocka_unit_test(test_not_identifiable),
      cmocka_unit_test(test_no_internal_references),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
