/* The reader's number parser (src/record_number.c) against glibc's strtod_l in the "C" locale:
 * bit for bit on millions of random decimal strings and on the hard cases of correct rounding
 * (exact midpoints between two doubles and their neighbours, long mantissas, extreme
 * exponents). Its fast paths must never differ from strtod. */
#define _GNU_SOURCE
#include "testutil.h"

#include "record_internal.h"

#include <float.h>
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

int main(void) {
  c_locale = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_edge_cases),
      cmocka_unit_test(test_midpoints),
      cmocka_unit_test(test_printed_doubles),
      cmocka_unit_test(test_random_decimals),
  };
  int rc = cmocka_run_group_tests(tests, NULL, NULL);
  freelocale(c_locale);
  return rc;
}
