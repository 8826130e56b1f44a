/* Decimal numbers of test files: a correctly rounded fast path and strtod_l for the rest. */
#define _GNU_SOURCE /* newlocale/strtod_l (POSIX 2008 + glibc), GNU strerror_r */
#include "record_internal.h"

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

/* 5^q for q in [-27, 27] as 128-bit significands: for q >= 0 the top 128 bits of 5^q (exact:
 * 5^27 < 2^64), for q < 0 floor(2^b / 5^-q) + 1 with b = 127 + bits(5^-q) (the table of
 * fast_float, D. Lemire, and its generator script, restricted to this range). */
static const uint64_t pow5_128[55][2] = {
    {0x9E74D1B791E07E48ULL, 0x775EA264CF55347EULL}, /* 5^-27 */
    {0xC612062576589DDAULL, 0x95364AFE032A819EULL}, /* 5^-26 */
    {0xF79687AED3EEC551ULL, 0x3A83DDBD83F52205ULL}, /* 5^-25 */
    {0x9ABE14CD44753B52ULL, 0xC4926A9672793543ULL}, /* 5^-24 */
    {0xC16D9A0095928A27ULL, 0x75B7053C0F178294ULL}, /* 5^-23 */
    {0xF1C90080BAF72CB1ULL, 0x5324C68B12DD6339ULL}, /* 5^-22 */
    {0x971DA05074DA7BEEULL, 0xD3F6FC16EBCA5E04ULL}, /* 5^-21 */
    {0xBCE5086492111AEAULL, 0x88F4BB1CA6BCF585ULL}, /* 5^-20 */
    {0xEC1E4A7DB69561A5ULL, 0x2B31E9E3D06C32E6ULL}, /* 5^-19 */
    {0x9392EE8E921D5D07ULL, 0x3AFF322E62439FD0ULL}, /* 5^-18 */
    {0xB877AA3236A4B449ULL, 0x09BEFEB9FAD487C3ULL}, /* 5^-17 */
    {0xE69594BEC44DE15BULL, 0x4C2EBE687989A9B4ULL}, /* 5^-16 */
    {0x901D7CF73AB0ACD9ULL, 0x0F9D37014BF60A11ULL}, /* 5^-15 */
    {0xB424DC35095CD80FULL, 0x538484C19EF38C95ULL}, /* 5^-14 */
    {0xE12E13424BB40E13ULL, 0x2865A5F206B06FBAULL}, /* 5^-13 */
    {0x8CBCCC096F5088CBULL, 0xF93F87B7442E45D4ULL}, /* 5^-12 */
    {0xAFEBFF0BCB24AAFEULL, 0xF78F69A51539D749ULL}, /* 5^-11 */
    {0xDBE6FECEBDEDD5BEULL, 0xB573440E5A884D1CULL}, /* 5^-10 */
    {0x89705F4136B4A597ULL, 0x31680A88F8953031ULL}, /* 5^-9 */
    {0xABCC77118461CEFCULL, 0xFDC20D2B36BA7C3EULL}, /* 5^-8 */
    {0xD6BF94D5E57A42BCULL, 0x3D32907604691B4DULL}, /* 5^-7 */
    {0x8637BD05AF6C69B5ULL, 0xA63F9A49C2C1B110ULL}, /* 5^-6 */
    {0xA7C5AC471B478423ULL, 0x0FCF80DC33721D54ULL}, /* 5^-5 */
    {0xD1B71758E219652BULL, 0xD3C36113404EA4A9ULL}, /* 5^-4 */
    {0x83126E978D4FDF3BULL, 0x645A1CAC083126EAULL}, /* 5^-3 */
    {0xA3D70A3D70A3D70AULL, 0x3D70A3D70A3D70A4ULL}, /* 5^-2 */
    {0xCCCCCCCCCCCCCCCCULL, 0xCCCCCCCCCCCCCCCDULL}, /* 5^-1 */
    {0x8000000000000000ULL, 0x0000000000000000ULL}, /* 5^0 */
    {0xA000000000000000ULL, 0x0000000000000000ULL}, /* 5^1 */
    {0xC800000000000000ULL, 0x0000000000000000ULL}, /* 5^2 */
    {0xFA00000000000000ULL, 0x0000000000000000ULL}, /* 5^3 */
    {0x9C40000000000000ULL, 0x0000000000000000ULL}, /* 5^4 */
    {0xC350000000000000ULL, 0x0000000000000000ULL}, /* 5^5 */
    {0xF424000000000000ULL, 0x0000000000000000ULL}, /* 5^6 */
    {0x9896800000000000ULL, 0x0000000000000000ULL}, /* 5^7 */
    {0xBEBC200000000000ULL, 0x0000000000000000ULL}, /* 5^8 */
    {0xEE6B280000000000ULL, 0x0000000000000000ULL}, /* 5^9 */
    {0x9502F90000000000ULL, 0x0000000000000000ULL}, /* 5^10 */
    {0xBA43B74000000000ULL, 0x0000000000000000ULL}, /* 5^11 */
    {0xE8D4A51000000000ULL, 0x0000000000000000ULL}, /* 5^12 */
    {0x9184E72A00000000ULL, 0x0000000000000000ULL}, /* 5^13 */
    {0xB5E620F480000000ULL, 0x0000000000000000ULL}, /* 5^14 */
    {0xE35FA931A0000000ULL, 0x0000000000000000ULL}, /* 5^15 */
    {0x8E1BC9BF04000000ULL, 0x0000000000000000ULL}, /* 5^16 */
    {0xB1A2BC2EC5000000ULL, 0x0000000000000000ULL}, /* 5^17 */
    {0xDE0B6B3A76400000ULL, 0x0000000000000000ULL}, /* 5^18 */
    {0x8AC7230489E80000ULL, 0x0000000000000000ULL}, /* 5^19 */
    {0xAD78EBC5AC620000ULL, 0x0000000000000000ULL}, /* 5^20 */
    {0xD8D726B7177A8000ULL, 0x0000000000000000ULL}, /* 5^21 */
    {0x878678326EAC9000ULL, 0x0000000000000000ULL}, /* 5^22 */
    {0xA968163F0A57B400ULL, 0x0000000000000000ULL}, /* 5^23 */
    {0xD3C21BCECCEDA100ULL, 0x0000000000000000ULL}, /* 5^24 */
    {0x84595161401484A0ULL, 0x0000000000000000ULL}, /* 5^25 */
    {0xA56FA5B99019A5C8ULL, 0x0000000000000000ULL}, /* 5^26 */
    {0xCECB8F27F4200F3AULL, 0x0000000000000000ULL}, /* 5^27 */
};

/* 64 x 64 -> 128-bit product, high word returned, low word in *lo. */
static uint64_t mul_128(uint64_t a, uint64_t b, uint64_t *lo) {
#ifdef __SIZEOF_INT128__
  __extension__ typedef unsigned __int128 u128;
  const u128 p = (u128)a * b;
  *lo = (uint64_t)p;
  return (uint64_t)(p >> 64);
#else
  const uint64_t a0 = (uint32_t)a, a1 = a >> 32, b0 = (uint32_t)b, b1 = b >> 32;
  const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
  const uint64_t mid = (p00 >> 32) + (uint32_t)p01 + (uint32_t)p10;
  *lo = (mid << 32) | (uint32_t)p00;
  return p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
#endif
}

/* w * 10^q (w > 0 exact, |q| <= 27) correctly rounded to double: the Eisel-Lemire algorithm as
 * fast_float has it (D. Lemire, "Number parsing at a gigabyte per second", Software: Practice
 * and Experience 51(8), 2021; N. Mushtak and D. Lemire, "Fast number parsing without
 * fallback", SPE 53(6), 2023, prove that the 128-bit product always decides). In this range
 * no result is subnormal or infinite: 1e-27 <= value < 1e46. */
static double eisel_lemire(uint64_t w, int q) {
  int lz = 0;
  while (!(w >> 63)) w <<= 1, ++lz;
  const uint64_t *t = pow5_128[q + 27];
  uint64_t lo, hi = mul_128(w, t[0], &lo);
  const uint64_t precision_mask = UINT64_MAX >> 55; /* 52 explicit bits + 3 */
  if ((hi & precision_mask) == precision_mask) {
    uint64_t lo2, hi2 = mul_128(w, t[1], &lo2);
    (void)lo2;
    lo += hi2;
    if (hi2 > lo) ++hi;
  }
  const int upper = (int)(hi >> 63), shift = upper + 9;
  uint64_t mant = hi >> shift;
  uint64_t power2 = (uint64_t)((((152170 + 65536) * q) >> 16) + 63 + upper - lz + 1023);
  /* an exact tie between two doubles (possible only for -4 <= q <= 23) rounds to even */
  if (lo <= 1 && q >= -4 && q <= 23 && (mant & 3) == 1 && (mant << shift) == hi) mant &= ~1ULL;
  mant += mant & 1;
  mant >>= 1;
  if (mant >= (2ULL << 52)) mant = 1ULL << 52, ++power2;
  mant &= ~(1ULL << 52);
  const uint64_t bits = mant | power2 << 52;
  double v;
  memcpy(&v, &bits, sizeof v);
  return v;
}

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
 * W. D. Clinger, PLDI 1990); up to 19 digits with |dexp| <= 27 (eisel_lemire). Anything else
 * goes to strtod_l. tests/test_record_number.c compares the result bit for bit with strtod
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
    if (d->dexp >= -27 && d->dexp <= 27) {
      const double v = eisel_lemire(d->mant, (int)d->dexp);
      *out = d->negative ? -v : v;
      return DEAP_NUM_OK;
    }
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
