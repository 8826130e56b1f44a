/* The reader's number parser (src/record_number.c) against glibc's strtod_l in the "C" locale:
 * bit for bit on millions of random decimal strings and on the hard cases of correct rounding
 * (exact midpoints between two doubles and their neighbours, long mantissas, extreme
 * exponents). Its fast paths must never differ from strtod. Then whole files: every value the
 * reader keeps (through its fast line path or libcsv) against strtod_l of the field's text. */
#define _GNU_SOURCE
#include "testutil.h"

#include "record_internal.h"

#include <float.h>
#include <stdarg.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static locale_t c_locale;

static uint64_t splitmix64(uint64_t *state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/* s parses to the same bits as strtod_l; counts a failure with a message (first 10 shown). */
static int check_one(const char *s, size_t *failures) {
  double want = strtod_l(s, NULL, c_locale), got = 0;
  int st = deap__parse_number(s, strlen(s), 0, c_locale, &got);
  if (!isfinite(want)) return st == DEAP_NUM_RANGE ? 0 : (++*failures, 1);
  if (st == DEAP_NUM_OK && memcmp(&want, &got, sizeof want) == 0) return 0;
  if (++*failures <= 10)
    print_message("'%s': strtod %.17g (%a), deap__parse_number %.17g (%a) status %d\n", s, want,
                  want, got, got, st);
  return 1;
}

/* A random decimal: sign, 1-20 digits (leading zeros allowed), a point anywhere or none, an
 * exponent in [-30, 30] half of the time. */
static void random_decimal(uint64_t *rng, char *buf, size_t n) {
  uint64_t r = splitmix64(rng);
  size_t w = 0;
  if (r & 1) buf[w++] = '-';
  else if (r & 2) buf[w++] = '+';
  int digits = 1 + (int)((r >> 2) % 20);
  int point = (int)((r >> 8) % (uint64_t)(digits + 2)) - 1; /* -1: none */
  uint64_t d = splitmix64(rng);
  for (int i = 0; i < digits; ++i) {
    if (i == point) buf[w++] = '.';
    buf[w++] = (char)('0' + (d % 10));
    d /= 10;
    if (d == 0) d = splitmix64(rng);
  }
  if ((r >> 16) & 1) snprintf(buf + w, n - w, "e%d", (int)((r >> 17) % 61) - 30);
  else buf[w] = '\0';
}

static void test_random_decimals(void **state) {
  (void)state;
  uint64_t rng = 20261216;
  size_t failures = 0;
  char buf[64];
  for (long i = 0; i < 2000000; ++i) {
    random_decimal(&rng, buf, sizeof buf);
    check_one(buf, &failures);
  }
  assert_int_equal(failures, 0);
}

/* Random doubles as printf writes them (%.17g round trips, %.15g and %.6g do not): the form
 * of machine exports and of `deapfit synth`. */
static void test_printed_doubles(void **state) {
  (void)state;
  uint64_t rng = 7;
  size_t failures = 0;
  char buf[64];
  static const char *formats[] = {"%.17g", "%.16g", "%.15g", "%.6g", "%.3f", "%.12e"};
  for (long i = 0; i < 500000; ++i) {
    uint64_t r = splitmix64(&rng);
    double mant = (double)(r >> 11) / 9007199254740992.0;        /* [0, 1) */
    double v = ldexp(mant, (int)(splitmix64(&rng) % 140) - 70); /* ~1e-21 .. 1e21 */
    snprintf(buf, sizeof buf, formats[i % 6], v);
    check_one(buf, &failures);
  }
  assert_int_equal(failures, 0);
}

/* Exact midpoints between two doubles: m odd in [2^53, 2^54) is the midpoint of two
 * neighbouring doubles, and so is m / 2^j = m 5^j / 10^j, written with j decimals; plus the
 * decimal neighbours one unit in the last digit away and a digit appended. */
static void test_midpoints(void **state) {
  (void)state;
  uint64_t rng = 99;
  size_t failures = 0;
  char buf[96];
  for (long i = 0; i < 200000; ++i) {
    uint64_t m = (1ULL << 53) | (splitmix64(&rng) & ((1ULL << 53) - 1)) | 1;
    int j = (int)(i % 4);
    uint64_t scaled = m;
    for (int k = 0; k < j; ++k) scaled *= 5; /* < 2^54 * 125 < 10^19 */
    for (int delta = -1; delta <= 1; ++delta) {
      char digits[32];
      snprintf(digits, sizeof digits, "%llu", (unsigned long long)(scaled + (uint64_t)delta));
      size_t len = strlen(digits);
      if (j == 0) snprintf(buf, sizeof buf, "%s", digits);
      else snprintf(buf, sizeof buf, "%.*s.%s", (int)(len - (size_t)j), digits, digits + len - j);
      check_one(buf, &failures);
    }
    snprintf(buf, sizeof buf, "%llu1e-1", (unsigned long long)m); /* just above the tie */
    check_one(buf, &failures);
    snprintf(buf, sizeof buf, "%llue-%d", (unsigned long long)m, (int)(i % 28)); /* tie / 10^k */
    check_one(buf, &failures);
  }
  assert_int_equal(failures, 0);
}

static void test_edge_cases(void **state) {
  (void)state;
  static const char *cases[] = {
      "0", "-0", "+0", "0.0", "-0.000", "0e999", "1", "-1", "1.", ".5", "-.5", "1e22", "1e23",
      "1e27", "1e28", "9007199254740992", "9007199254740993", "9007199254740995",
      "18014398509481985", "9999999999999999999", "10000000000000000000", "12345678901234567890",
      "0.1", "0.2", "0.3", "2.2250738585072014e-308", "2.2250738585072011e-308",
      "4.9406564584124654e-324", "2.4703282292062327e-324", "1.7976931348623157e308",
      "1.7976931348623158e308", "8.589973e9", "0.00012000012000012001",
      "4.000004000004e-05", "123456789012345678901234567890e-20", "7.038531e-26",
      "3.0000000000000004", "0.30000000000000004", "1.00000000000000011102230246251565404",
      "5e-324", "1e-400", "00000000000000000000000001.5", "0.000000000000000000000000000001",
  };
  size_t failures = 0;
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) check_one(cases[i], &failures);
  assert_int_equal(failures, 0);
  double v = 1;
  assert_int_equal(deap__parse_number("1e400", 5, 0, c_locale, &v), DEAP_NUM_RANGE);
  assert_int_equal(deap__parse_number(" 2,5 ", 5, 1, c_locale, &v), DEAP_NUM_OK);
  assert_true(v == 2.5);
  assert_int_equal(deap__parse_number("2,5", 3, 0, c_locale, &v), DEAP_NUM_TEXT);
  assert_int_equal(deap__parse_number("inf", 3, 0, c_locale, &v), DEAP_NUM_NONFINITE);
  assert_int_equal(deap__parse_number("0x1A", 4, 0, c_locale, &v), DEAP_NUM_TEXT);
  assert_int_equal(deap__parse_number("1e", 2, 0, c_locale, &v), DEAP_NUM_TEXT);
  assert_int_equal(deap__parse_number("  ", 2, 0, c_locale, &v), DEAP_NUM_EMPTY);
}

/* ---------------------------------------------------------------- through the reader */

/* The expected rows of a generated file: values (strtod_l of the written text) and lines. */
typedef struct expected {
  double *time, *stretch, *stress;
  long *line;
  size_t n;
} expected;

/* Append printf text to the growing buffer *buf (length *len, capacity *cap). */
static void put(char **buf, size_t *len, size_t *cap, const char *fmt, ...) {
  va_list ap;
  char tmp[256];
  va_start(ap, fmt);
  int k = vsnprintf(tmp, sizeof tmp, fmt, ap);
  va_end(ap);
  assert_true(k >= 0 && (size_t)k < sizeof tmp);
  if (*len + (size_t)k + 1 > *cap) {
    *cap = 2 * (*len + (size_t)k + 1);
    *buf = realloc(*buf, *cap);
    assert_non_null(*buf);
  }
  memcpy(*buf + *len, tmp, (size_t)k + 1);
  *len += (size_t)k;
}

/* A number field around text x in one of six forms: plain, quoted, blanks outside, blanks
 * inside quotes, blanks outside quotes, a leading tab (not with a tab delimiter). With
 * decimal commas, the point may be written as a comma. */
static void number_field(char *out, size_t n, const char *x, uint64_t r, char delim) {
  char t[96];
  snprintf(t, sizeof t, "%s", x);
  if (delim == ';' && (r & 64))
    for (char *c = t; *c; ++c) *c = *c == '.' ? ',' : *c;
  static const char *forms[] = {"%s", "\"%s\"", "  %s ", "\" %s\t\"", " \"%s\"  ", "\t%s"};
  int form = (int)(r % (delim == '\t' ? 5 : 6));
  snprintf(out, n, forms[form], t);
}

static const char *edge_numbers[] = {
    "0", "-0", "+0.0", "00000000000000000000000001.5", "9007199254740993", "18014398509481985",
    "12345678901234567890", "1.00000000000000011102230246251565404", "0.30000000000000004",
    "2.2250738585072011e-308", "4.9406564584124654e-324", "5e-324", "1e-400", "1.7976931348623157e308",
    "-7.038531e-26", "4.000004000004E-05", "1e+22", "1e23", "-.5", "1.", "123456789012345678901234567890e-20",
};

/* A generated test file: header "time [s] stretch [-] stress [Pa] note" split by delim, then
 * rows whose time is the row number (in seven spellings), stretch a positive and stress a
 * signed random or edge-case decimal in number_field forms, the note empty, text, quoted with
 * the delimiter inside or non-ASCII (the last two take libcsv), endings \n, \r\n or \r, and
 * now and then a comment or a blank line. */
static char *make_file(char delim, size_t rows, uint64_t seed, size_t *len, expected *e) {
  uint64_t rng = seed;
  size_t cap = 0;
  char *buf = NULL;
  *len = 0;
  put(&buf, len, &cap, "time [s]%cstretch [-]%cstress [Pa]%cnote\n", delim, delim, delim);
  long line = 1;
  e->n = 0;
  e->time = malloc(rows * sizeof(double));
  e->stretch = malloc(rows * sizeof(double));
  e->stress = malloc(rows * sizeof(double));
  e->line = malloc(rows * sizeof(long));
  static const char *endings[] = {"\n", "\r\n", "\r"};
  static const char *time_forms[] = {"%zu", "%zu.0", "%zue0", "0%zu", "+%zu", "%zu00e-2",
                                     "%zu.000000000000000000001"};
  const char *notes[] = {"", "abc", "x y", delim == ',' ? "\"q,x\"" : "\"q;x\"", "\xC3\xA9"};
  for (size_t i = 0; i < rows; ++i) {
    uint64_t r = splitmix64(&rng);
    if (r % 97 == 0) put(&buf, len, &cap, "# comment%s", endings[(r >> 8) % 3]), ++line;
    if (r % 89 == 0) put(&buf, len, &cap, "   %s", endings[(r >> 8) % 3]), ++line;
    char t[64], x[64], y[64], ft[96], fx[96], fy[96];
    snprintf(t, sizeof t, time_forms[(r >> 12) % 7], i + 1);
    if ((r >> 16) % 8 == 0) snprintf(x, sizeof x, "%s", edge_numbers[(r >> 20) % 21]);
    else random_decimal(&rng, x, sizeof x);
    const char *sx = x[0] == '-' || x[0] == '+' ? x + 1 : x;
    double stretch = strtod_l(sx, NULL, c_locale);
    if (!(stretch > 0) || !isfinite(stretch)) sx = "1", stretch = 1;
    if ((r >> 24) % 8 == 0) snprintf(y, sizeof y, "%s", edge_numbers[(r >> 28) % 21]);
    else random_decimal(&rng, y, sizeof y);
    double stress = strtod_l(y, NULL, c_locale);
    if (!isfinite(stress)) snprintf(y, sizeof y, "-1"), stress = -1;
    number_field(ft, sizeof ft, t, r >> 32, delim);
    number_field(fx, sizeof fx, sx, r >> 36, delim);
    number_field(fy, sizeof fy, y, r >> 40, delim);
    put(&buf, len, &cap, "%s%c%s%c%s%c%s%s", ft, delim, fx, delim, fy, delim, notes[(r >> 44) % 5],
        endings[(r >> 48) % 3]);
    ++line;
    e->time[e->n] = (double)(i + 1);
    e->stretch[e->n] = stretch;
    e->stress[e->n] = stress;
    e->line[e->n++] = line;
  }
  return buf;
}

/* Bit for bit: the record's rows are the expected ones. */
static void check_rows(const deap_record *rec, const expected *e) {
  assert_int_equal(rec->n, e->n);
  size_t bad = 0;
  for (size_t i = 0; i < e->n; ++i) {
    const int same = !memcmp(&rec->time[i], &e->time[i], sizeof(double)) &&
                     !memcmp(&rec->stretch[i], &e->stretch[i], sizeof(double)) &&
                     !memcmp(&rec->stress[i], &e->stress[i], sizeof(double)) &&
                     rec->line[i] == e->line[i];
    if (!same && ++bad <= 5)
      print_message("row %zu (line %ld, expected %ld): read %a %a %a, strtod %a %a %a\n", i,
                    rec->line[i], e->line[i], rec->time[i], rec->stretch[i], rec->stress[i],
                    e->time[i], e->stretch[i], e->stress[i]);
  }
  assert_int_equal(bad, 0);
}

static void free_expected(expected *e) {
  free(e->time);
  free(e->stretch);
  free(e->stress);
  free(e->line);
}

/* Each delimiter, the file in memory. */
static void test_files_against_strtod(void **state) {
  (void)state;
  const char delims[] = {',', ';', '\t'};
  for (int k = 0; k < 3; ++k) {
    expected e;
    size_t len = 0;
    char *buf = make_file(delims[k], 20000, 11 + (uint64_t)k, &len, &e);
    deap_read_options opt = deap_read_default_options();
    opt.allow_compression = 1;
    deap_record *rec = NULL;
    deap_error err;
    int rc = deap__record_parse_buffer("gen.csv", (const unsigned char *)buf, len, &opt, &rec, &err);
    if (rc) print_message("%s\n", err.message);
    assert_int_equal(rc, 0);
    check_rows(rec, &e);
    deap_record_free(rec);
    free_expected(&e);
    free(buf);
  }
}

static int count_rows(const deap_row *row, void *user) {
  (void)row;
  ++*(size_t *)user;
  return 0;
}

/* A file larger than the reader's 2 MiB buffer, read in chunks: lines cut at every kind of
 * place (inside a number, a quote, between '\r' and '\n') by the chunk ends. */
static void test_chunked_file_against_strtod(void **state) {
  (void)state;
  expected e;
  size_t len = 0;
  char *buf = make_file(',', 70000, 5, &len, &e);
  assert_true(len > (2u << 20) + 100000);
  char path[] = "/tmp/deap_test_chunks_XXXXXX";
  int fd = mkstemp(path);
  assert_true(fd >= 0);
  FILE *f = fdopen(fd, "wb");
  assert_int_equal(fwrite(buf, 1, len, f), len);
  fclose(f);
  deap_read_options opt = deap_read_default_options();
  opt.allow_compression = 1;
  deap_record *rec = NULL;
  deap_error err;
  int rc = deap_record_read(path, &opt, &rec, &err);
  if (rc) print_message("%s\n", err.message);
  assert_int_equal(rc, 0);
  check_rows(rec, &e);
  /* the digest, computed beside the parse for chunks this large, is the file's */
  char hex[65];
  assert_int_equal(deap_sha256_file(path, hex, &err), 0);
  assert_string_equal(rec->sha256, hex);
  deap_stream_summary sum;
  size_t rows = 0;
  assert_int_equal(deap_record_stream(path, &opt, count_rows, &rows, &sum, &err), 0);
  remove(path);
  assert_string_equal(sum.sha256, hex);
  assert_int_equal(rows, e.n);
  deap_record_free(rec);
  free_expected(&e);
  free(buf);
}

/* Lines the fast path must leave to libcsv, with libcsv's verdict: a trailing delimiter is one
 * more (empty) field, also when the delimiter is a tab, which is otherwise a blank. */
static void test_fast_path_leaves_ragged_rows(void **state) {
  (void)state;
  static const char *files[] = {
      "time [s]\tstretch [-]\tstress [Pa]\n1\t1.0\t2\n2\t1.1\t3\t\n3\t1.2\t4\n",
      "time [s],stretch [-],stress [Pa]\n1,1.0,2\n2,1.1,3,\n3,1.2,4\n",
      "time [s];stretch [-];stress [Pa]\n1;1,0;2\n2;1,1;3 ;\n3;1,2;4\n",
  };
  for (size_t k = 0; k < sizeof files / sizeof files[0]; ++k) {
    deap_read_options opt = deap_read_default_options();
    deap_record *rec = NULL;
    deap_error err;
    int rc = deap__record_parse_buffer("r.csv", (const unsigned char *)files[k], strlen(files[k]),
                                       &opt, &rec, &err);
    assert_int_equal(rc, DEAP_EPARSE);
    assert_int_equal(err.line, 3);
    assert_non_null(strstr(err.message, "ragged row: 4 fields, expected 3"));
    assert_null(rec);
  }
}

int main(void) {
  c_locale = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_edge_cases),
      cmocka_unit_test(test_midpoints),
      cmocka_unit_test(test_printed_doubles),
      cmocka_unit_test(test_random_decimals),
      cmocka_unit_test(test_files_against_strtod),
      cmocka_unit_test(test_chunked_file_against_strtod),
      cmocka_unit_test(test_fast_path_leaves_ragged_rows),
  };
  int rc = cmocka_run_group_tests(tests, NULL, NULL);
  freelocale(c_locale);
  return rc;
}
