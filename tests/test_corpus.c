/* The reader's corpus: every tests/corpus/{bad,good}/NAME.csv against NAME.expect
 * (format in tests/corpus/README.md). */
#define _DEFAULT_SOURCE
#include "testutil.h"

#include "deapfit/record.h"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct expect {
  char status[32];
  long line, column;
  char message[512];
  long rows;
  char first[128], last[128];
  char columns[256];
  deap_read_options opt;
} expect;

static const struct {
  const char *name;
  int code;
} status_names[] = {
    {"DEAP_OK", DEAP_OK},         {"DEAP_ENOMEM", DEAP_ENOMEM}, {"DEAP_EIO", DEAP_EIO},
    {"DEAP_EPARSE", DEAP_EPARSE}, {"DEAP_EUNITS", DEAP_EUNITS}, {"DEAP_EDATA", DEAP_EDATA},
    {"DEAP_EINVAL", DEAP_EINVAL},
};

static int status_code(const char *name) {
  for (size_t i = 0; i < sizeof status_names / sizeof status_names[0]; ++i)
    if (strcmp(status_names[i].name, name) == 0) return status_names[i].code;
  fail_msg("unknown status name '%s' in an .expect file", name);
  return -1;
}

static void read_expect(const char *path, expect *e) {
  memset(e, 0, sizeof *e);
  e->line = e->column = e->rows = -1;
  e->opt = deap_read_default_options();
  FILE *f = fopen(path, "r");
  if (!f) fail_msg("missing %s", path);
  char buf[1024];
  while (fgets(buf, sizeof buf, f)) {
    buf[strcspn(buf, "\r\n")] = '\0';
    if (buf[0] == '#' || buf[0] == '\0') continue;
    char *sp = strchr(buf, ' ');
    if (!sp) fail_msg("%s: line '%s' is not 'key value'", path, buf);
    *sp = '\0';
    const char *key = buf, *val = sp + 1;
    if (strcmp(key, "status") == 0) snprintf(e->status, sizeof e->status, "%s", val);
    else if (strcmp(key, "line") == 0) e->line = atol(val);
    else if (strcmp(key, "column") == 0) e->column = atol(val);
    else if (strcmp(key, "message") == 0) snprintf(e->message, sizeof e->message, "%s", val);
    else if (strcmp(key, "rows") == 0) e->rows = atol(val);
    else if (strcmp(key, "first") == 0) snprintf(e->first, sizeof e->first, "%s", val);
    else if (strcmp(key, "last") == 0) snprintf(e->last, sizeof e->last, "%s", val);
    else if (strcmp(key, "kind") == 0)
      e->opt.kind = strcmp(val, "relaxation") == 0 ? DEAP_TEST_RELAXATION : DEAP_TEST_TENSILE;
    else if (strcmp(key, "gauge_mm") == 0) e->opt.gauge_length_m = atof(val) / 1000.0;
    else if (strcmp(key, "area_mm2") == 0) e->opt.area_m2 = atof(val) / 1e6;
    else if (strcmp(key, "columns") == 0) {
      snprintf(e->columns, sizeof e->columns, "%s", val);
      e->opt.columns = e->columns;
    } else if (strcmp(key, "allow_compression") == 0) e->opt.allow_compression = atoi(val);
    else if (strcmp(key, "allow_nonrelaxing") == 0) e->opt.allow_nonrelaxing = atoi(val);
    else fail_msg("%s: unknown key '%s'", path, key);
  }
  fclose(f);
  if (!e->status[0]) fail_msg("%s: no status", path);
}

/* "time stretch stress" with 'none' for an absent array. */
static void check_row(const char *what, const char *spec, const deap_record *rec, size_t i,
                      const char *file) {
  char copy[128];
  snprintf(copy, sizeof copy, "%s", spec);
  const double *arrays[3] = {rec->time, rec->stretch, rec->stress};
  const char *names[3] = {"time", "stretch", "stress"};
  char *save = NULL;
  char *tok = strtok_r(copy, " ", &save);
  for (int k = 0; k < 3; ++k, tok = strtok_r(NULL, " ", &save)) {
    if (!tok) fail_msg("%s: '%s' needs 3 values", file, spec);
    char label[256];
    snprintf(label, sizeof label, "%s: %s row %s", file, what, names[k]);
    if (strcmp(tok, "none") == 0) {
      if (arrays[k]) fail_msg("%s: expected no %s array", file, names[k]);
      continue;
    }
    if (!arrays[k]) fail_msg("%s: %s array is NULL", file, names[k]);
    double want = strtod(tok, NULL);
    if (want == 0) {
      if (arrays[k][i] != 0) fail_msg("%s: got %.17g, expected 0", label, arrays[k][i]);
    } else {
      TU_ASSERT_REL(arrays[k][i], want, 1e-14, label);
    }
  }
}

static int has_suffix(const char *s, const char *suf) {
  size_t a = strlen(s), b = strlen(suf);
  return a >= b && strcmp(s + a - b, suf) == 0;
}

/* Files in dir ending in suffix. */
static int count_suffix(const char *dir, const char *suffix) {
  DIR *d = opendir(dir);
  if (!d) fail_msg("cannot open %s", dir);
  int n = 0;
  struct dirent *ent;
  while ((ent = readdir(d))) n += has_suffix(ent->d_name, suffix);
  closedir(d);
  return n;
}

/* Runs every case in dir (each NAME.csv with its NAME.expect, and no .expect without its .csv);
 * returns the number of cases. */
static int run_dir(const char *sub, int expect_ok) {
  char dir[1024];
  snprintf(dir, sizeof dir, "%s/tests/corpus/%s", DEAP_SOURCE_DIR, sub);
  DIR *d = opendir(dir);
  if (!d) fail_msg("cannot open %s", dir);
  int count = 0;
  struct dirent *ent;
  while ((ent = readdir(d))) {
    if (!has_suffix(ent->d_name, ".csv")) continue;
    char csv[2048], exp_path[2048];
    snprintf(csv, sizeof csv, "%s/%s", dir, ent->d_name);
    snprintf(exp_path, sizeof exp_path, "%s", csv);
    strcpy(exp_path + strlen(exp_path) - 4, ".expect");
    expect e;
    read_expect(exp_path, &e);
    int want = status_code(e.status);
    deap_record *rec = (deap_record *)1;
    deap_error err;
    int rc = deap_record_read(csv, &e.opt, &rec, &err);
    char shown[2048];
    deap_error_format(&err, shown, sizeof shown);
    if (rc != want)
      fail_msg("%s: status %d (%s), expected %s; message: %s", ent->d_name, rc,
               deap_strerror(rc), e.status, rc ? shown : "-");
    if (expect_ok != (want == DEAP_OK)) fail_msg("%s: wrong directory for %s", ent->d_name, e.status);
    if (rc == DEAP_OK) {
      if (!rec) fail_msg("%s: no record", ent->d_name);
      if (e.rows >= 0 && rec->n != (size_t)e.rows)
        fail_msg("%s: %zu rows, expected %ld", ent->d_name, rec->n, e.rows);
      if (e.first[0]) check_row("first", e.first, rec, 0, ent->d_name);
      if (e.last[0]) check_row("last", e.last, rec, rec->n - 1, ent->d_name);
      deap_record_free(rec);
    } else {
      if (rec != NULL) fail_msg("%s: failed but *out is not NULL", ent->d_name);
      if (err.code != rc) fail_msg("%s: err.code %d != status %d", ent->d_name, err.code, rc);
      if (strcmp(err.file, csv) != 0 && e.line != 0)
        fail_msg("%s: err.file '%s', expected the path", ent->d_name, err.file);
      if (e.line >= 0 && err.line != e.line)
        fail_msg("%s: line %ld, expected %ld; message: %s", ent->d_name, err.line, e.line, shown);
      if (e.column >= 0 && err.column != e.column)
        fail_msg("%s: column %ld, expected %ld; message: %s", ent->d_name, err.column,
                 e.column, shown);
      if (!e.message[0]) fail_msg("%s: a bad case's .expect must name its message", ent->d_name);
      if (!strstr(err.message, e.message))
        fail_msg("%s: message '%s' lacks '%s'", ent->d_name, err.message, e.message);
    }
    ++count;
  }
  closedir(d);
  if (count_suffix(dir, ".expect") != count)
    fail_msg("%s: %d .expect files for %d .csv cases", dir, count_suffix(dir, ".expect"), count);
  return count;
}

/* The corpus's size: a case removed (or added without updating these) fails the test, so a
 * reader check cannot lose its case silently. */
enum { BAD_CASES = 49, GOOD_CASES = 5 };

static void test_bad_corpus(void **state) {
  (void)state;
  int n = run_dir("bad", 0);
  if (n != BAD_CASES) fail_msg("%d bad cases, expected %d (update BAD_CASES with the corpus)", n, BAD_CASES);
  printf("%d bad corpus files, each refused with its status, location and message\n", n);
}

static void test_good_corpus(void **state) {
  (void)state;
  int n = run_dir("good", 1);
  if (n != GOOD_CASES) fail_msg("%d good cases, expected %d (update GOOD_CASES with the corpus)", n, GOOD_CASES);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_bad_corpus),
      cmocka_unit_test(test_good_corpus),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
