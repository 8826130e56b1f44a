/* Decimal numbers of test files: a correctly rounded fast path and strtod_l for the rest. */
#define _GNU_SOURCE /* newlocale/strtod_l (POSIX 2008 + glibc), GNU strerror_r */
#include "record_internal.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <stdint.h>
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

#if defined(__x86_64__) && LDBL_MANT_DIG == 64
#define DEAP_HAVE_X87_PATH 1
/* Exact powers of ten in the x87 80-bit format: 10^q = 2^q 5^q and 5^27 < 2^64. */
static const long double pow10_x87[28] = {
    1e0L,  1e1L,  1e2L,  1e3L,  1e4L,  1e5L,  1e6L,  1e7L,  1e8L,  1e9L,
    1e10L, 1e11L, 1e12L, 1e13L, 1e14L, 1e15L, 1e16L, 1e17L, 1e18L, 1e19L,
    1e20L, 1e21L, 1e22L, 1e23L, 1e24L, 1e25L, 1e26L, 1e27L};

/* m * 10^e10 (|e10| <= 27, m < 10^19) correctly rounded to double, or 0 when this path cannot
 * tell. m and 10^|e10| are exact in the 64-bit significand, so one x87 multiplication or
 * division gives x = the exact value q rounded to 64 bits, |x - q| <= 1/2 ulp64. Rounding x to
 * 53 bits then rounds q correctly unless x lies exactly on a midpoint M of two doubles (low 11
 * bits of the significand 0x400): any other x is >= 1 ulp64 from M, so q is on the same side
 * of M as x. Those ties go to strtod. Needs x87 precision control at 64 bits (the x86-64 Linux
 * default). */
static int x87_path(unsigned long long m, long e10, double *out) {
  long double x = (long double)m;
  x = e10 < 0 ? x / pow10_x87[-e10] : x * pow10_x87[e10];
  unsigned long long significand;
  memcpy(&significand, &x, sizeof significand); /* bytes 0-7 of the 80-bit format */
  if ((significand & 0x7FF) == 0x400) return 0;
  *out = (double)x;
  return 1;
}
#endif

/* The digits of a decimal number: the first 19 significant ones in mant (< 10^19), the value
 * mant * 10^dexp; truncated when there were more. */
typedef struct decimal {
  unsigned long long mant;
  long dexp;
  size_t digits; /* all digits, leading zeros included */
  int negative, truncated;
} decimal;

/* 1 if the 8 bytes at s are all ASCII digits (SWAR: no byte below '0' or above '9'; the
 * digit-block tricks of D. Lemire's fast_float, little-endian byte order). */
static int eight_digits(const char *s) {
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  uint64_t v;
  memcpy(&v, s, 8);
  uint64_t high = v & 0xF0F0F0F0F0F0F0F0ULL;
  uint64_t over = ((v + 0x0606060606060606ULL) & 0xF0F0F0F0F0F0F0F0ULL) >> 4;
  return (high | over) == 0x3333333333333333ULL;
#else
  (void)s;
  return 0; /* the digit loop below does it */
#endif
}

/* The value of 8 ASCII digits (first byte most significant), by three multiply-shifts. */
static uint64_t eight_digit_value(const char *s) {
  uint64_t v;
  memcpy(&v, s, 8);
  v -= 0x3030303030303030ULL;
  v = (v * 10) + (v >> 8); /* little endian: pairs */
  v = (((v & 0x000000FF000000FFULL) * 0x000F424000000064ULL) +
       (((v >> 16) & 0x000000FF000000FFULL) * 0x0000271000000001ULL)) >>
      32;
  return v;
}

/* Digits at s[*p..len) into d: at most 19 significant ones kept, the rest marks it truncated.
 * fraction: each kept digit (and each leading zero) moves the decimal exponent down by one;
 * in the integer part each dropped digit moves it up. */
static void scan_digits(const char *s, size_t len, size_t *p, int fraction, decimal *d,
                        int *nsig) {
  size_t i = *p, start = i;
  if (d->mant == 0) { /* leading zeros: only their place counts */
    while (i < len && s[i] == '0') ++i;
    if (fraction) d->dexp -= (long)(i - start);
  }
  size_t kept = (size_t)*nsig;
  while (kept + 8 <= 19 && i + 8 <= len && eight_digits(s + i)) {
    d->mant = d->mant * 100000000ULL + eight_digit_value(s + i);
    i += 8, kept += 8;
    if (fraction) d->dexp -= 8;
  }
  for (; i < len && is_digit(s[i]); ++i) {
    if (kept < 19) {
      d->mant = 10 * d->mant + (unsigned)(s[i] - '0');
      ++kept;
      if (fraction) --d->dexp;
    } else {
      d->truncated = 1;
      if (!fraction) ++d->dexp;
    }
  }
  *nsig = (int)kept;
  d->digits += i - start;
  *p = i;
}

/* Scan the longest prefix of s[0..len) of the form [sign] digits [. digits] [e [sign] digits]
 * into d; *end = its length. DEAP_NUM_TEXT when it has no digit or an exponent without digits
 * (d->digits == 0 tells the first). */
static int scan_decimal(const char *s, size_t len, int decimal_comma, decimal *d, size_t *end) {
  size_t p = 0;
  int nsig = 0;
  memset(d, 0, sizeof *d);
  if (p < len && (s[p] == '+' || s[p] == '-')) d->negative = s[p++] == '-';
  scan_digits(s, len, &p, 0, d, &nsig);
  if (p < len && (s[p] == '.' || (decimal_comma && s[p] == ','))) {
    ++p;
    scan_digits(s, len, &p, 1, d, &nsig);
  }
  if (d->digits == 0) return DEAP_NUM_TEXT;
  if (p < len && (s[p] == 'e' || s[p] == 'E')) {
    size_t q = p + 1, exp_digits = 0;
    int eneg = 0;
    long e = 0;
    if (q < len && (s[q] == '+' || s[q] == '-')) eneg = s[q++] == '-';
    for (; q < len && is_digit(s[q]); ++q, ++exp_digits)
      if (e < 100000) e = 10 * e + (s[q] - '0');
    if (exp_digits == 0) return DEAP_NUM_TEXT;
    d->dexp += eneg ? -e : e;
    p = q;
  }
  *end = p;
  return DEAP_NUM_OK;
}

/* Speed: a machine export has 10^5-10^7 numbers. Exact shortcuts, each giving the correctly
 * rounded value strtod gives: zero; mant <= 2^53 with |dexp| <= 22, where mant and 10^|dexp| are
 * exact doubles and one IEEE multiplication or division rounds correctly (Clinger's fast path,
 * W. D. Clinger, PLDI 1990); on x86-64, up to 19 digits with |dexp| <= 27 (x87_path). Anything
 * else goes to strtod_l. tests/test_record_number.c compares the result bit for bit with strtod
 * on millions of random decimal strings and on exact midpoints. */
static int decimal_value(const decimal *d, const char *s, size_t len, locale_t c_locale,
                         double *out) {
  if (!d->truncated) {
    if (d->mant == 0) {
      *out = d->negative ? -0.0 : 0.0;
      return DEAP_NUM_OK;
    }
    if (d->mant <= (1ULL << 53) && d->dexp >= -22 && d->dexp <= 22) {
      double v = (double)d->mant;
      v = d->dexp < 0 ? v / pow10_exact[-d->dexp] : v * pow10_exact[d->dexp];
      *out = d->negative ? -v : v;
      return DEAP_NUM_OK;
    }
#ifdef DEAP_HAVE_X87_PATH
    double v;
    if (d->dexp >= -27 && d->dexp <= 27 && x87_path(d->mant, d->dexp, &v)) {
      *out = d->negative ? -v : v;
      return DEAP_NUM_OK;
    }
#endif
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

int deap__parse_number(const char *s, size_t len, int decimal_comma, locale_t c_locale,
                       double *out) {
  while (len > 0 && (*s == ' ' || *s == '\t')) ++s, --len;
  while (len > 0 && (s[len - 1] == ' ' || s[len - 1] == '\t')) --len;
  if (len == 0) return DEAP_NUM_EMPTY;
  decimal d;
  size_t end = 0;
  if (scan_decimal(s, len, decimal_comma, &d, &end) != DEAP_NUM_OK || end != len) {
    size_t q = (s[0] == '+' || s[0] == '-') ? 1 : 0;
    if (d.digits == 0 && (ascii_ieq(s + q, len - q, "nan") || ascii_ieq(s + q, len - q, "inf") ||
                          ascii_ieq(s + q, len - q, "infinity")))
      return DEAP_NUM_NONFINITE;
    return DEAP_NUM_TEXT;
  }
  return decimal_value(&d, s, len, c_locale, out);
}

int deap__parse_number_prefix(const char *s, size_t avail, int decimal_comma, locale_t c_locale,
                              double *out, size_t *used) {
  decimal d;
  int st = scan_decimal(s, avail, decimal_comma, &d, used);
  return st == DEAP_NUM_OK ? decimal_value(&d, s, *used, c_locale, out) : st;
}
