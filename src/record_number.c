/* Decimal numbers of test files: a correctly rounded fast path and strtod_l for the rest. */
#define _GNU_SOURCE /* newlocale/strtod_l (POSIX 2008 + glibc), GNU strerror_r */
#include "record_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static int is_digit(char c) { return c >= '0' && c <= '9'; }

static int ascii_ieq(const char *s, size_t len, const char *word) {
  size_t wl = strlen(word);
  if (wl != len) return 0;
  for (size_t i = 0; i < len; ++i) {
    char c = s[i];
    if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
    if (c != word[i]) return 0;
  }
  return 1;
}

/* Exact powers of ten (10^22 is the largest one a double holds exactly). */
static const double pow10_exact[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                       1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                       1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* A decimal number with optional sign, fraction and exponent, surrounded by optional spaces;
 * ',' is the decimal mark when decimal_comma. Hex, "inf", "nan" and thousands separators are
 * not numbers here (strtod alone would take the first three).
 * Speed: a machine export has ~10^5 numbers of a few digits. When the digits form an integer
 * m <= 2^53 and the decimal exponent p has |p| <= 22, m and 10^|p| are exact doubles and one
 * IEEE multiplication or division gives the correctly rounded value, the same as strtod
 * (Clinger's fast path, W. D. Clinger, PLDI 1990); anything else goes to strtod_l. */
int deap__parse_number(const char *s, size_t len, int decimal_comma, locale_t c_locale,
                        double *out) {
  while (len > 0 && (*s == ' ' || *s == '\t')) ++s, --len;
  while (len > 0 && (s[len - 1] == ' ' || s[len - 1] == '\t')) --len;
  if (len == 0) return DEAP_NUM_EMPTY;
  size_t p = 0, digits = 0;
  int negative = 0, exact = 1;
  unsigned long long mant = 0;
  long dexp = 0;
  const unsigned long long mant_max = 1ULL << 53;
  if (s[p] == '+' || s[p] == '-') negative = s[p++] == '-';
  for (; p < len && is_digit(s[p]); ++p, ++digits) {
    mant = 10 * mant + (unsigned)(s[p] - '0');
    if (mant > mant_max) exact = 0;
    if (!exact) break;
  }
  while (p < len && is_digit(s[p])) ++p, ++digits;
  if (p < len && (s[p] == '.' || (decimal_comma && s[p] == ','))) {
    ++p;
    for (; p < len && is_digit(s[p]); ++p, ++digits) {
      if (exact) {
        mant = 10 * mant + (unsigned)(s[p] - '0');
        --dexp;
        if (mant > mant_max) exact = 0;
      }
    }
  }
  if (digits == 0) {
    size_t q = (s[0] == '+' || s[0] == '-') ? 1 : 0;
    if (ascii_ieq(s + q, len - q, "nan") || ascii_ieq(s + q, len - q, "inf") ||
        ascii_ieq(s + q, len - q, "infinity"))
      return DEAP_NUM_NONFINITE;
    return DEAP_NUM_TEXT;
  }
  if (p < len && (s[p] == 'e' || s[p] == 'E')) {
    size_t q = p + 1, exp_digits = 0;
    int eneg = 0;
    long e = 0;
    if (q < len && (s[q] == '+' || s[q] == '-')) eneg = s[q++] == '-';
    for (; q < len && is_digit(s[q]); ++q, ++exp_digits)
      if (e < 100000) e = 10 * e + (s[q] - '0');
    if (exp_digits == 0) return DEAP_NUM_TEXT;
    dexp += eneg ? -e : e;
    p = q;
  }
  if (p != len) return DEAP_NUM_TEXT;
  if (exact && dexp >= -22 && dexp <= 22) {
    double v = (double)mant;
    v = dexp < 0 ? v / pow10_exact[-dexp] : v * pow10_exact[dexp];
    *out = negative ? -v : v;
    return DEAP_NUM_OK;
  }
  char tmp[128];
  if (len >= sizeof tmp) return DEAP_NUM_TEXT;
  for (size_t i = 0; i < len; ++i) tmp[i] = s[i] == ',' ? '.' : s[i];
  tmp[len] = '\0';
  double v = strtod_l(tmp, NULL, c_locale);
  if (!isfinite(v)) return DEAP_NUM_RANGE;
  *out = v;
  return DEAP_NUM_OK;
}
