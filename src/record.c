/* Reading one tensile or relaxation test file (CSV, through libcsv) into a record in SI units.
 *
 * The file is read into memory and split into physical lines here (so every row keeps its line
 * number and '#' comments and blank lines can be skipped); each line's fields are then parsed
 * by libcsv in strict mode, which handles quoting. Numbers are parsed in the "C" locale
 * whatever the caller's locale is. */
#define _GNU_SOURCE /* newlocale/strtod_l (POSIX 2008 + glibc), GNU strerror_r */
#include "internal.h"
#include "record_internal.h"

#include <csv.h>
#include <errno.h>
#include <iconv.h>
#include <locale.h>
#include <math.h>
#include <openssl/evp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A Yeoh fit has 3 parameters; least squares needs more rows than parameters. */
#define DEAP_MIN_ROWS 4
/* Stretch below 1 - this in a tensile test is compression, not load-cell/crosshead noise
 * (the Zhao files dip to 1 - 3e-5 at the end of unloading). */
#define DEAP_COMPRESSION_TOL 1e-3
/* Relative difference between the data's peak stretch and the one in the file name above
 * which the reader leaves a note. */
#define DEAP_NAME_PEAK_TOL 0.02
/* Hold phase of a relaxation test: stretch within this fraction of the ramp's rise (or
 * DEAP_HOLD_TOL_MIN, whichever is larger) of its final value. The Zhao ramps overshoot the
 * hold stretch by <= 2% of the rise. */
#define DEAP_HOLD_TOL_FRAC 0.05
#define DEAP_HOLD_TOL_MIN 1e-3
#define DEAP_MAX_COLUMNS 256

/* ---------------------------------------------------------------- small helpers */

static void note_add(char *notes, size_t n, const char *fmt, ...) DEAP_PRINTF(3, 4);
static void note_add(char *notes, size_t n, const char *fmt, ...) {
  size_t used = strlen(notes);
  if (used + 3 >= n) return;
  if (used > 0) {
    memcpy(notes + used, "; ", 3);
    used += 2;
  }
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(notes + used, n - used, fmt, ap);
  va_end(ap);
}

/* Length of the valid UTF-8 prefix of s[0..len). */
static size_t utf8_valid_prefix(const unsigned char *s, size_t len) {
  size_t i = 0;
  while (i < len) {
    unsigned char c = s[i];
    size_t k;
    unsigned cp;
    if (c < 0x80) { ++i; continue; }
    if (c >= 0xC2 && c <= 0xDF) { k = 1; cp = c & 0x1F; }
    else if (c >= 0xE0 && c <= 0xEF) { k = 2; cp = c & 0x0F; }
    else if (c >= 0xF0 && c <= 0xF4) { k = 3; cp = c & 0x07; }
    else return i;
    for (size_t j = 1; j <= k; ++j) {
      if (i + j >= len || (s[i + j] & 0xC0) != 0x80) return i;
      cp = (cp << 6) | (s[i + j] & 0x3F);
    }
    if ((k == 2 && cp < 0x800) || (k == 3 && (cp < 0x10000 || cp > 0x10FFFF)) ||
        (cp >= 0xD800 && cp <= 0xDFFF))
      return i;
    i += k + 1;
  }
  return len;
}

/* GBK (the Chinese Windows code page of the Zhao machine exports) to UTF-8 through glibc iconv
 * with a descriptor of our own (thread-safe). Returns a malloc'd NUL-terminated string or NULL
 * if the bytes are not GBK. */
static char *gbk_to_utf8(const char *in, size_t len, size_t *out_len) {
  iconv_t cd = iconv_open("UTF-8", "GBK");
  if (cd == (iconv_t)-1) return NULL;
  size_t cap = 3 * len + 4; /* a GBK character is >= 1 byte and at most 3 bytes in UTF-8 */
  char *buf = malloc(cap);
  if (!buf) {
    iconv_close(cd);
    return NULL;
  }
  char *ip = (char *)in, *op = buf;
  size_t il = len, ol = cap - 1;
  size_t rc = iconv(cd, &ip, &il, &op, &ol);
  iconv_close(cd);
  if (rc == (size_t)-1 || il != 0) {
    free(buf);
    return NULL;
  }
  *op = '\0';
  *out_len = (size_t)(op - buf);
  return buf;
}

enum { NUM_OK = 0, NUM_EMPTY, NUM_TEXT, NUM_NONFINITE, NUM_RANGE };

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
static int parse_number(const char *s, size_t len, int decimal_comma, locale_t c_locale,
                        double *out) {
  while (len > 0 && (*s == ' ' || *s == '\t')) ++s, --len;
  while (len > 0 && (s[len - 1] == ' ' || s[len - 1] == '\t')) --len;
  if (len == 0) return NUM_EMPTY;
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
      return NUM_NONFINITE;
    return NUM_TEXT;
  }
  if (p < len && (s[p] == 'e' || s[p] == 'E')) {
    size_t q = p + 1, exp_digits = 0;
    int eneg = 0;
    long e = 0;
    if (q < len && (s[q] == '+' || s[q] == '-')) eneg = s[q++] == '-';
    for (; q < len && is_digit(s[q]); ++q, ++exp_digits)
      if (e < 100000) e = 10 * e + (s[q] - '0');
    if (exp_digits == 0) return NUM_TEXT;
    dexp += eneg ? -e : e;
    p = q;
  }
  if (p != len) return NUM_TEXT;
  if (exact && dexp >= -22 && dexp <= 22) {
    double v = (double)mant;
    v = dexp < 0 ? v / pow10_exact[-dexp] : v * pow10_exact[dexp];
    *out = negative ? -v : v;
    return NUM_OK;
  }
  char tmp[128];
  if (len >= sizeof tmp) return NUM_TEXT;
  for (size_t i = 0; i < len; ++i) tmp[i] = s[i] == ',' ? '.' : s[i];
  tmp[len] = '\0';
  double v = strtod_l(tmp, NULL, c_locale);
  if (!isfinite(v)) return NUM_RANGE;
  *out = v;
  return NUM_OK;
}

/* ---------------------------------------------------------------- one line's fields (libcsv) */

typedef struct rowbuf {
  char *text; /* fields, each NUL-terminated */
  size_t len, cap;
  size_t *off, *flen;
  size_t n, cap_f;
  int oom;
} rowbuf;

static void rb_field(void *s, size_t len, void *data) {
  rowbuf *rb = data;
  if (rb->oom) return;
  if (rb->n == rb->cap_f) {
    size_t nc = rb->cap_f ? 2 * rb->cap_f : 16;
    size_t *o = realloc(rb->off, nc * sizeof *o);
    if (!o) { rb->oom = 1; return; }
    rb->off = o;
    size_t *l = realloc(rb->flen, nc * sizeof *l);
    if (!l) { rb->oom = 1; return; }
    rb->flen = l;
    rb->cap_f = nc;
  }
  if (rb->len + len + 1 > rb->cap) {
    size_t nc = rb->cap ? rb->cap : 256;
    while (nc < rb->len + len + 1) nc *= 2;
    char *t = realloc(rb->text, nc);
    if (!t) { rb->oom = 1; return; }
    rb->text = t;
    rb->cap = nc;
  }
  if (len) memcpy(rb->text + rb->len, s, len);
  rb->text[rb->len + len] = '\0';
  rb->off[rb->n] = rb->len;
  rb->flen[rb->n] = len;
  rb->n++;
  rb->len += len + 1;
}

static void rb_row(int c, void *data) {
  (void)c;
  (void)data;
}

static const char *rb_get(const rowbuf *rb, size_t i) { return rb->text + rb->off[i]; }

/* libcsv trims spaces around unquoted fields; tab too unless it is the delimiter. */
static int space_or_tab(unsigned char c) { return c == ' ' || c == '\t'; }
static int space_only(unsigned char c) { return c == ' '; }

/* ---------------------------------------------------------------- the reader */

typedef struct column {
  deap_role role;
  const deap_unit *unit;
  char name[64];     /* header text as UTF-8 ("" when there is no readable header) */
  char hdr_unit[32]; /* unit in brackets in the header name */
  char row_unit[32]; /* unit from the units row */
  char ovr_unit[32]; /* unit from the columns override */
  int has_hdr_unit, has_row_unit, has_ovr_unit;
} column;

typedef struct reader {
  const char *path;
  const deap_read_options *opt;
  deap_error *err;
  struct csv_parser csv;
  int csv_ready;
  rowbuf row;
  locale_t c_locale;
  unsigned char delim;
  int decimal_comma;
  size_t ncols;
  column *cols;
  long col_time, col_def, col_load; /* 0-based column of each quantity, -1 if absent */
  long header_line, units_line;
  long first_line; /* first content line: where override errors point */
  int have_header;
  size_t n, cap;
  double *time, *stretch, *stress;
  long *line;
  size_t comment_lines, empty_rows;
  char notes[sizeof((deap_record *)0)->notes];
} reader;

/* Name of column c (0-based) for messages: header text, else its role, else NULL. */
static const char *col_label(const reader *r, long c) {
  if (c < 0 || !r->cols || (size_t)c >= r->ncols) return NULL;
  const column *col = &r->cols[c];
  if (col->name[0]) return col->name;
  return col->role == DEAP_ROLE_NONE || col->role == DEAP_ROLE_SKIP ? NULL
                                                                     : deap_role_name(col->role);
}

/* Split one physical line into r->row with libcsv. */
static int split_line(reader *r, const char *line, size_t len, long lineno) {
  r->row.n = 0;
  r->row.len = 0;
  size_t used = csv_parse(&r->csv, line, len, rb_field, rb_row, &r->row);
  int fini = used == len ? csv_fini(&r->csv, rb_field, rb_row, &r->row) : 0;
  if (r->row.oom || csv_error(&r->csv) == CSV_ENOMEM)
    return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory splitting line %ld", lineno);
  if (used < len)
    return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, (long)r->row.n + 1,
                     col_label(r, (long)r->row.n),
                     "misplaced quote: a field must be either entirely quoted (\"1.5\") or "
                     "contain no quote");
  if (fini != 0)
    return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, (long)r->row.n + 1,
                     col_label(r, (long)r->row.n),
                     "unterminated quoted field: expected a closing '\"' before the end of "
                     "the line");
  return 0;
}

/* Delimiter of the file from its first content line: ';' or tab if present outside quotes,
 * otherwise ','. */
static unsigned char detect_delim(const char *line, size_t len) {
  size_t semi = 0, tab = 0;
  int quoted = 0;
  for (size_t i = 0; i < len; ++i) {
    if (line[i] == '"') quoted = !quoted;
    else if (!quoted && line[i] == ';') ++semi;
    else if (!quoted && line[i] == '\t') ++tab;
  }
  if (semi > 0 && semi >= tab) return ';';
  if (tab > 0) return '\t';
  return ',';
}

static int reserve_rows(reader *r, size_t nc) {
  if (nc <= r->cap) return 0;
  if (nc > ((size_t)-1) / sizeof(double))
    return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
  double *a = realloc(r->time, nc * sizeof *a);
  if (!a) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
  r->time = a;
  a = realloc(r->stretch, nc * sizeof *a);
  if (!a) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
  r->stretch = a;
  a = realloc(r->stress, nc * sizeof *a);
  if (!a) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
  r->stress = a;
  long *l = realloc(r->line, nc * sizeof *l);
  if (!l) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
  r->line = l;
  r->cap = nc;
  return 0;
}

/* Lone '\r' line ends can make more rows than '\n's: grow then. */
static int push_row(reader *r, double t, double s, double p, long lineno) {
  if (r->n == r->cap) {
    int rc = reserve_rows(r, r->cap ? 2 * r->cap : 1024);
    if (rc) return rc;
  }
  r->time[r->n] = t;
  r->stretch[r->n] = s;
  r->stress[r->n] = p;
  r->line[r->n] = lineno;
  r->n++;
  return 0;
}

/* Parse "role[unit],role[unit],..." into r->cols (ncols entries expected). */
static int parse_override(reader *r, long lineno) {
  const char *spec = r->opt->columns;
  size_t count = 1;
  for (const char *p = spec; *p; ++p) count += *p == ',';
  if (count != r->ncols)
    return deap_fail(r->err, DEAP_EINVAL, r->path, lineno, 0, NULL,
                     "columns override \"%s\" names %zu columns but the file has %zu on this "
                     "line",
                     spec, count, r->ncols);
  const char *p = spec;
  for (size_t i = 0; i < count; ++i) {
    const char *end = strchr(p, ',');
    size_t len = end ? (size_t)(end - p) : strlen(p);
    char entry[96], role_word[64];
    if (len >= sizeof entry) len = sizeof entry - 1;
    memcpy(entry, p, len);
    entry[len] = '\0';
    column *c = &r->cols[i];
    c->has_ovr_unit = deap_split_name_unit(entry, role_word, sizeof role_word, c->ovr_unit,
                                           sizeof c->ovr_unit);
    int role = deap_role_from_keyword(role_word);
    if (role < 0)
      return deap_fail(r->err, DEAP_EINVAL, r->path, lineno, (long)i + 1, NULL,
                       "columns override entry %zu \"%s\": unknown role '%s' (expected time, "
                       "stretch, strain, displacement, stress, force or skip, with an optional "
                       "[unit])",
                       i + 1, entry, role_word);
    c->role = (deap_role)role;
    p = end ? end + 1 : p + len;
  }
  return 0;
}

/* Is the current row a units row: every field empty, "(unit)", "[unit]" or a known unit, at
 * least one of them not a bare "1" (so a data row "1,," is not taken for units). */
static int is_units_row(const reader *r) {
  int nonempty = 0;
  for (size_t i = 0; i < r->row.n; ++i) {
    const char *f = rb_get(&r->row, i);
    size_t len = r->row.flen[i];
    double v;
    int num = parse_number(f, len, r->decimal_comma, r->c_locale, &v);
    if (num == NUM_EMPTY) continue;
    if (num == NUM_OK) {
      if (strcmp(f, "1") != 0) return 0;
      continue;
    }
    char name[32], unit[32];
    int bracketed = deap_split_name_unit(f, name, sizeof name, unit, sizeof unit);
    if (bracketed && name[0] == '\0') { nonempty = 1; continue; }
    if (!bracketed && deap_unit_find(f)) { nonempty = 1; continue; }
    return 0;
  }
  return nonempty;
}

static int header_row(reader *r, long lineno) {
  r->ncols = r->row.n;
  r->first_line = lineno;
  if (r->ncols > DEAP_MAX_COLUMNS)
    return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                     "%zu columns; at most %d are supported", r->ncols, DEAP_MAX_COLUMNS);
  r->cols = calloc(r->ncols, sizeof *r->cols);
  if (!r->cols) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory");
  int all_numeric = 1;
  for (size_t i = 0; i < r->ncols; ++i) {
    double v;
    if (parse_number(rb_get(&r->row, i), r->row.flen[i], r->decimal_comma, r->c_locale, &v) !=
        NUM_OK)
      all_numeric = 0;
  }
  r->have_header = !all_numeric;
  if (r->opt->columns) {
    int rc = parse_override(r, lineno);
    if (rc) return rc;
  } else if (all_numeric) {
    return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, 1, NULL,
                     "expected a header row naming the columns (e.g. \"time [s],stretch,"
                     "stress [kPa]\"), found numbers; add a header or give a columns override");
  }
  if (r->have_header) {
    r->header_line = lineno;
    for (size_t i = 0; i < r->ncols; ++i) {
      column *c = &r->cols[i];
      c->has_hdr_unit = deap_split_name_unit(rb_get(&r->row, i), c->name, sizeof c->name,
                                             c->hdr_unit, sizeof c->hdr_unit);
      if (!r->opt->columns) c->role = deap_role_from_name(c->name);
      /* the name as the user wrote it, unit included, for messages */
      deap_strlcpy(c->name, rb_get(&r->row, i), sizeof c->name);
    }
  }
  return 0;
}

static void units_row(reader *r, long lineno) {
  r->units_line = lineno;
  for (size_t i = 0; i < r->ncols; ++i) {
    column *c = &r->cols[i];
    const char *f = rb_get(&r->row, i);
    char name[32];
    if (!deap_split_name_unit(f, name, sizeof name, c->row_unit, sizeof c->row_unit))
      deap_strlcpy(c->row_unit, f, sizeof c->row_unit);
    c->has_row_unit = r->row.flen[i] > 0;
  }
}

static int same_unit(const deap_unit *a, const deap_unit *b) {
  return a && b && a->dim == b->dim && a->mul == b->mul && a->div == b->div;
}

/* Decide roles and units once the header (and a units row, if any) have been seen. */
static int finalize_columns(reader *r) {
  const deap_read_options *opt = r->opt;
  long units_used = 0;
  r->col_time = r->col_def = r->col_load = -1;
  for (size_t i = 0; i < r->ncols; ++i) {
    column *c = &r->cols[i];
    long col = (long)i + 1;
    const char *label = c->name[0] ? c->name : NULL;
    if (c->role == DEAP_ROLE_SKIP) continue;
    const char *text = NULL;
    long where = r->header_line;
    if (c->has_ovr_unit) { text = c->ovr_unit; where = r->first_line; }
    else if (c->has_hdr_unit) text = c->hdr_unit;
    else if (c->has_row_unit) { text = c->row_unit; where = r->units_line; }
    if (!c->has_ovr_unit && c->has_hdr_unit && c->has_row_unit) {
      const deap_unit *a = deap_unit_find(c->hdr_unit), *b = deap_unit_find(c->row_unit);
      if (a && b && !same_unit(a, b))
        return deap_fail(r->err, DEAP_EUNITS, r->path, r->units_line, col, label,
                         "inconsistent units: '%s' in the header on line %ld but '%s' in the "
                         "units row",
                         c->hdr_unit, r->header_line, c->row_unit);
    }
    const deap_unit *u = text ? deap_unit_find(text) : NULL;
    if (c->role == DEAP_ROLE_NONE) {
      deap_role guess = deap_role_from_unit(u);
      if (guess == DEAP_ROLE_NONE) {
        note_add(r->notes, sizeof r->notes, "column %ld '%s' ignored", col,
                 c->name[0] ? c->name : "?");
        continue;
      }
      c->role = guess;
      note_add(r->notes, sizeof r->notes, "column %ld taken as %s from its unit '%s'", col,
               deap_role_name(guess), text);
    }
    if (text && !u)
      return deap_fail(r->err, DEAP_EUNITS, r->path, where, col, label,
                       "unknown unit '%s' for %s; expected one of %s", text,
                       deap_role_name(c->role), deap_role_units_hint(c->role));
    if (!u || u->name[0] == '\0') {
      if (c->role == DEAP_ROLE_TIME) {
        u = deap_unit_find("s");
        note_add(r->notes, sizeof r->notes, "no unit for time, seconds assumed");
      } else if (c->role == DEAP_ROLE_STRETCH || c->role == DEAP_ROLE_STRAIN) {
        u = deap_unit_find("");
      } else {
        return deap_fail(r->err, DEAP_EUNITS, r->path, r->header_line, col, label,
                         "no unit for %s; expected one of %s in brackets (e.g. '%s [%s]') or "
                         "a units row below the header",
                         deap_role_name(c->role), deap_role_units_hint(c->role),
                         deap_role_name(c->role),
                         c->role == DEAP_ROLE_DISPLACEMENT ? "mm"
                         : c->role == DEAP_ROLE_FORCE      ? "N"
                                                           : "kPa");
      }
    }
    if (u->dim != deap_role_dim(c->role))
      return deap_fail(r->err, DEAP_EUNITS, r->path, where, col, label,
                       "unit '%s' is not a unit of %s; expected one of %s", text,
                       deap_role_name(c->role), deap_role_units_hint(c->role));
    if (c->role == DEAP_ROLE_STRETCH && u->div != 1)
      return deap_fail(r->err, DEAP_EUNITS, r->path, where, col, label,
                       "stretch is a dimensionless ratio, not a percentage; name a column in "
                       "%% 'strain [%%]'");
    c->unit = u;
    if (where == r->units_line && where > 0) units_used = r->units_line;
    long *slot = c->role == DEAP_ROLE_TIME                             ? &r->col_time
                 : (c->role == DEAP_ROLE_STRESS || c->role == DEAP_ROLE_FORCE) ? &r->col_load
                                                                               : &r->col_def;
    if (*slot >= 0) {
      const char *what = slot == &r->col_time ? "time"
                         : slot == &r->col_load ? "stress/force"
                                                : "stretch/strain/displacement";
      return deap_fail(r->err, DEAP_EPARSE, r->path, r->header_line, col, label,
                       "two %s columns: %ld '%s' and %ld '%s'; keep one, e.g. with a columns "
                       "override using role 'skip'",
                       what, *slot + 1, col_label(r, *slot), col, col_label(r, (long)i));
    }
    *slot = (long)i;
  }
  if (units_used) note_add(r->notes, sizeof r->notes, "units row used (line %ld)", units_used);
  if (r->col_load < 0)
    return deap_fail(r->err, DEAP_EPARSE, r->path, r->header_line, 0, NULL,
                     "no stress or force column; expected a column named e.g. 'stress [kPa]' "
                     "or 'force [N]' (or a columns override)");
  if (r->col_def < 0 && opt->kind == DEAP_TEST_TENSILE)
    return deap_fail(r->err, DEAP_EPARSE, r->path, r->header_line, 0, NULL,
                     "no stretch, strain or displacement column in a tensile test; expected a "
                     "column named e.g. 'stretch', 'strain [%%]' or 'displacement [mm]' (or a "
                     "columns override)");
  if (r->col_time < 0 && opt->kind == DEAP_TEST_RELAXATION)
    return deap_fail(r->err, DEAP_EDATA, r->path, r->header_line, 0, NULL,
                     "a relaxation test needs a time column; expected a column named e.g. "
                     "'time [s]' (or a columns override)");
  int need_gauge = r->col_def >= 0 && r->cols[r->col_def].role == DEAP_ROLE_DISPLACEMENT &&
                   !(opt->gauge_length_m > 0);
  int need_area = r->cols[r->col_load].role == DEAP_ROLE_FORCE && !(opt->area_m2 > 0);
  if (need_gauge || need_area) {
    long col = need_gauge ? r->col_def : r->col_load;
    char msg[400];
    snprintf(msg, sizeof msg, "%s%s%s",
             need_gauge ? "displacement data need the gauge length to give stretch = 1 + d/L0 "
                          "(option gauge_length_m)"
                        : "",
             need_gauge && need_area ? "; " : "",
             need_area ? "force data need the cross-section area to give nominal stress = "
                         "F/A0 (option area_m2)"
                       : "");
    return deap_fail(r->err, DEAP_EINVAL, r->path, r->header_line, col + 1, col_label(r, col),
                     "%s", msg);
  }
  return 0;
}

static int number_error(reader *r, int status, long lineno, long c, const char *f) {
  const column *col = &r->cols[c];
  char shown[48];
  deap_strlcpy(shown, f, sizeof shown);
  char what[64];
  if (col->unit && col->unit->dim == DEAP_DIM_RATIO)
    snprintf(what, sizeof what, "%s, %s", deap_role_name(col->role),
             col->unit->div != 1 ? "in %" : "dimensionless");
  else
    snprintf(what, sizeof what, "%s in %s", deap_role_name(col->role),
             col->unit ? col->unit->name : "?");
  switch (status) {
  case NUM_EMPTY:
    return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, c + 1, col_label(r, c),
                     "empty field; expected a number (%s)", what);
  case NUM_NONFINITE:
    return deap_fail(r->err, DEAP_EDATA, r->path, lineno, c + 1, col_label(r, c),
                     "non-finite value '%s'; expected a finite number", shown);
  case NUM_RANGE:
    return deap_fail(r->err, DEAP_EDATA, r->path, lineno, c + 1, col_label(r, c),
                     "value '%s' overflows a double; expected a finite number", shown);
  default:
    return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, c + 1, col_label(r, c),
                     "expected a number (%s), found '%s'%s", what, shown,
                     strchr(f, ',') && r->delim != ';'
                         ? " (decimal commas are read only in ';'-delimited files)"
                         : "");
  }
}

static double to_si(double v, const deap_unit *u) {
  if (u->mul != 1) v *= u->mul;
  if (u->div != 1) v /= u->div;
  return v;
}

static int data_row(reader *r, long lineno) {
  int all_empty = 1;
  for (size_t i = 0; i < r->row.n && all_empty; ++i) {
    const char *f = rb_get(&r->row, i);
    for (size_t k = 0; k < r->row.flen[i]; ++k)
      if (f[k] != ' ' && f[k] != '\t') { all_empty = 0; break; }
  }
  if (all_empty) {
    r->empty_rows++;
    return 0;
  }
  if (r->row.n != r->ncols)
    return deap_fail(r->err, DEAP_EPARSE, r->path, lineno,
                     (long)(r->row.n < r->ncols ? r->row.n : r->ncols) + 1, NULL,
                     "ragged row: %zu fields, expected %zu as on line %ld", r->row.n, r->ncols,
                     r->header_line > 0 ? r->header_line : r->line[0]);
  double v[3] = {NAN, NAN, NAN};
  const long cols[3] = {r->col_time, r->col_def, r->col_load};
  for (int k = 0; k < 3; ++k) {
    long c = cols[k];
    if (c < 0) continue;
    const char *f = rb_get(&r->row, (size_t)c);
    int st = parse_number(f, r->row.flen[c], r->decimal_comma, r->c_locale, &v[k]);
    if (st != NUM_OK) return number_error(r, st, lineno, c, f);
    v[k] = to_si(v[k], r->cols[c].unit);
  }
  if (r->col_def >= 0) {
    deap_role role = r->cols[r->col_def].role;
    if (role == DEAP_ROLE_STRAIN) v[1] = 1.0 + v[1];
    else if (role == DEAP_ROLE_DISPLACEMENT) v[1] = 1.0 + v[1] / r->opt->gauge_length_m;
  }
  if (r->cols[r->col_load].role == DEAP_ROLE_FORCE) v[2] /= r->opt->area_m2;
  return push_row(r, v[0], v[1], v[2], lineno);
}

/* ---------------------------------------------------------------- checks shared with arrays */

typedef struct check_ctx {
  const char *path;
  const char *unit_word; /* "line" (file) or "row" (arrays) */
  long header_line;
  long col_time, col_def, col_load; /* 1-based, 0 = n/a */
  const char *name_time, *name_def, *name_load;
} check_ctx;

static double mean(const double *x, size_t from, size_t to) {
  double s = 0;
  for (size_t i = from; i < to; ++i) s += x[i];
  return s / (double)(to - from);
}

static int check_relaxation(const deap_record *rec, const check_ctx *c, int allow_nonrelaxing,
                            deap_error *err) {
  size_t n = rec->n;
  const long *line = rec->line;
  const char *w = c->unit_word;
  size_t hold_start;
  if (rec->stretch) {
    double s0 = rec->stretch[0], peak = rec->peak_stretch, s_end = rec->stretch[n - 1];
    double rise = peak - s0;
    double tol = fmax(DEAP_HOLD_TOL_FRAC * rise, DEAP_HOLD_TOL_MIN);
    if (!(rise > DEAP_HOLD_TOL_MIN))
      return deap_fail(err, DEAP_EDATA, c->path, line[0], c->col_def, c->name_def,
                       "no ramp: stretch never rises above its initial %.6g; a relaxation "
                       "test ramps to a stretch and holds it",
                       s0);
    if (rec->peak_index + 2 >= n)
      return deap_fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_def, c->name_def,
                       "no hold phase: stretch rises until the end of the test (peak %.6g on "
                       "%s %ld); a relaxation test ramps to a stretch and holds it",
                       peak, w, line[rec->peak_index]);
    if (fabs(peak - s_end) > tol)
      return deap_fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_def, c->name_def,
                       "no hold phase: stretch ends at %.6g, not held near its peak %.6g (%s "
                       "%ld); a relaxation test ramps to a stretch and holds it",
                       s_end, peak, w, line[rec->peak_index]);
    hold_start = 0;
    while (rec->stretch[hold_start] < s_end - tol) ++hold_start;
    for (size_t i = hold_start; i < n; ++i)
      if (fabs(rec->stretch[i] - s_end) > tol)
        return deap_fail(err, DEAP_EDATA, c->path, line[i], c->col_def, c->name_def,
                         "no steady hold: stretch %.6g leaves the hold level %.6g +- %.2g "
                         "reached on %s %ld",
                         rec->stretch[i], s_end, tol, w, line[hold_start]);
  } else {
    hold_start = rec->peak_index; /* without a stretch column: the stress peak ends the ramp */
    if (hold_start + 2 >= n)
      return deap_fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_load, c->name_load,
                       "no hold phase: stress peaks at the end of the test (%s %ld); a "
                       "relaxation test holds the stretch after the ramp",
                       w, line[hold_start]);
  }
  double ramp = rec->time[hold_start] - rec->time[0];
  double hold = rec->time[n - 1] - rec->time[hold_start];
  if (hold < ramp)
    return deap_fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_time, c->name_time,
                     "hold of %.6g s (%ss %ld-%ld) is shorter than the ramp of %.6g s (%ss "
                     "%ld-%ld); a relaxation test holds for longer than it ramps",
                     hold, w, line[hold_start], line[n - 1], ramp, w, line[0],
                     line[hold_start]);
  size_t nhold = n - hold_start;
  size_t k = nhold / 20;
  if (k < 1) k = 1;
  if (k > 50) k = 50;
  double first = mean(rec->stress, hold_start, hold_start + k);
  double last = mean(rec->stress, n - k, n);
  if (!(last < first) && !allow_nonrelaxing)
    return deap_fail(err, DEAP_EDATA, c->path, line[n - 1], c->col_load, c->name_load,
                     "stress does not decrease during the hold: %.6g Pa near %s %ld, %.6g Pa "
                     "at the end; not a relaxation test (option allow_nonrelaxing accepts it)",
                     first, w, line[hold_start], last);
  return 0;
}

static int check_record(deap_record *rec, const check_ctx *c, int allow_compression,
                        int allow_nonrelaxing, deap_error *err) {
  size_t n = rec->n;
  const long *line = rec->line;
  const char *w = c->unit_word;
  if (n == 0) {
    if (c->header_line > 0)
      return deap_fail(err, DEAP_EDATA, c->path, c->header_line, 0, NULL,
                       "no data rows after the header on line %ld", c->header_line);
    return deap_fail(err, DEAP_EDATA, c->path, 0, 0, NULL, "no data rows");
  }
  if (n < DEAP_MIN_ROWS)
    return deap_fail(err, DEAP_EDATA, c->path, line[n - 1], 0, NULL,
                     "only %zu data rows; at least %d are needed (a fit needs more rows than "
                     "its 3 Yeoh parameters)",
                     n, DEAP_MIN_ROWS);
  const struct {
    const double *x;
    long col;
    const char *name, *what;
  } arrays[3] = {{rec->time, c->col_time, c->name_time, "time"},
                 {rec->stretch, c->col_def, c->name_def, "stretch"},
                 {rec->stress, c->col_load, c->name_load, "stress"}};
  for (int a = 0; a < 3; ++a) {
    if (!arrays[a].x) continue;
    for (size_t i = 0; i < n; ++i)
      if (!isfinite(arrays[a].x[i]))
        return deap_fail(err, DEAP_EDATA, c->path, line[i], arrays[a].col, arrays[a].name,
                         "non-finite %s %g; expected a finite number", arrays[a].what,
                         arrays[a].x[i]);
  }
  if (rec->time) {
    for (size_t i = 1; i < n; ++i) {
      if (!(rec->time[i] > rec->time[i - 1]))
        return deap_fail(err, DEAP_EDATA, c->path, line[i], c->col_time, c->name_time,
                         "time %.10g s %s %.10g s on %s %ld%s; time must be strictly increasing",
                         rec->time[i], rec->time[i] == rec->time[i - 1] ? "equals" : "is less than",
                         rec->time[i - 1], w, line[i - 1],
                         rec->time[i] == rec->time[i - 1] ? " (duplicate time stamp)" : "");
    }
  }
  if (rec->stretch) {
    size_t peak = 0;
    for (size_t i = 0; i < n; ++i) {
      double s = rec->stretch[i];
      if (!(s > 0))
        return deap_fail(err, DEAP_EDATA, c->path, line[i], c->col_def, c->name_def,
                         "stretch %.6g is not positive; expected stretch > 0 (1 = undeformed)",
                         s);
      if (s < 1.0 - DEAP_COMPRESSION_TOL && !allow_compression)
        return deap_fail(err, DEAP_EDATA, c->path, line[i], c->col_def, c->name_def,
                         "stretch %.6g < 1: compression in a %s test (option allow_compression "
                         "accepts it)",
                         s, rec->kind == DEAP_TEST_RELAXATION ? "tensile relaxation" : "tensile");
      if (s > rec->stretch[peak]) peak = i;
    }
    rec->peak_index = peak;
    rec->peak_stretch = rec->stretch[peak];
  } else {
    size_t peak = 0;
    for (size_t i = 1; i < n; ++i)
      if (rec->stress[i] > rec->stress[peak]) peak = i;
    rec->peak_index = peak;
    rec->peak_stretch = NAN;
  }
  if (rec->kind == DEAP_TEST_RELAXATION) {
    if (!rec->time)
      return deap_fail(err, DEAP_EDATA, c->path, c->header_line, 0, NULL,
                       "a relaxation test needs a time column");
    return check_relaxation(rec, c, allow_nonrelaxing, err);
  }
  return 0;
}

/* ---------------------------------------------------------------- records */

void deap_record_free(deap_record *rec) {
  if (!rec) return;
  free(rec->path);
  free(rec->time);
  free(rec->stretch);
  free(rec->stress);
  free(rec->line);
  free(rec);
}

deap_read_options deap_read_default_options(void) {
  return (deap_read_options){.kind = DEAP_TEST_TENSILE,
                             .mode = DEAP_MODE_UNIAXIAL,
                             .gauge_length_m = 0,
                             .area_m2 = 0,
                             .columns = NULL,
                             .allow_compression = 0,
                             .allow_nonrelaxing = 0};
}

static void sha256_hex(const unsigned char md[32], char hex[65]) {
  static const char digits[] = "0123456789abcdef";
  for (int i = 0; i < 32; ++i) {
    hex[2 * i] = digits[md[i] >> 4];
    hex[2 * i + 1] = digits[md[i] & 15];
  }
  hex[64] = '\0';
}

static int check_options(const char *path, deap_test_kind kind, deap_mode mode,
                         deap_error *err) {
  if (kind != DEAP_TEST_TENSILE && kind != DEAP_TEST_RELAXATION)
    return deap_fail(err, DEAP_EINVAL, path, 0, 0, NULL, "invalid test kind %d", (int)kind);
  if (!deap_mode_get(mode))
    return deap_fail(err, DEAP_EINVAL, path, 0, 0, NULL, "invalid deformation mode %d",
                     (int)mode);
  return 0;
}

/* A token "12d5" (digits, 'd' as the decimal point, digits) as a number, or -1. */
static double d_number(const char *p, size_t len) {
  size_t i = 0, intd = 0, frac = 0;
  double v = 0, scale = 1;
  while (i < len && is_digit(p[i])) v = 10 * v + (p[i++] - '0'), ++intd;
  if (intd == 0 || i >= len || p[i] != 'd') return -1;
  ++i;
  while (i < len && is_digit(p[i])) scale /= 10, v += (p[i++] - '0') * scale, ++frac;
  return frac > 0 && i == len ? v : -1;
}

static int all_digits(const char *p, size_t len) {
  for (size_t i = 0; i < len; ++i)
    if (!is_digit(p[i])) return 0;
  return len > 0;
}

/* The stretch a Zhao-style file name claims: RATE_STRETCH[_REPEAT].csv for a tensile test,
 * STRETCH.csv for a relaxation test, 'd' as the decimal point ("0d05_2d5_2.csv"); 0 if the
 * name has another form. */
static double stretch_from_name(const char *path, deap_test_kind kind) {
  const char *base = strrchr(path, '/');
  base = base ? base + 1 : path;
  size_t len = strlen(base);
  if (len < 5 || strcmp(base + len - 4, ".csv") != 0) return 0;
  len -= 4;
  const char *tok[4];
  size_t tlen[4], ntok = 0;
  const char *p = base, *end = base + len;
  while (p <= end && ntok < 4) {
    const char *q = memchr(p, '_', (size_t)(end - p));
    if (!q) q = end;
    tok[ntok] = p;
    tlen[ntok++] = (size_t)(q - p);
    p = q + 1;
  }
  if (p <= end) return 0; /* more than 4 tokens */
  if (kind == DEAP_TEST_TENSILE && (ntok == 2 || (ntok == 3 && all_digits(tok[2], tlen[2])))) {
    double rate = d_number(tok[0], tlen[0]), stretch = d_number(tok[1], tlen[1]);
    return rate > 0 && stretch > 0 ? stretch : 0;
  }
  if (kind == DEAP_TEST_RELAXATION && ntok == 1) {
    double stretch = d_number(tok[0], tlen[0]);
    return stretch > 0 ? stretch : 0;
  }
  return 0;
}

static int parse_lines(reader *r, const unsigned char *buf, size_t len) {
  size_t pos = 0;
  if (len == 0)
    return deap_fail(r->err, DEAP_EPARSE, r->path, 0, 0, NULL,
                     "empty file; expected a header row and data rows");
  if (len >= 2 && ((buf[0] == 0xFF && buf[1] == 0xFE) || (buf[0] == 0xFE && buf[1] == 0xFF)))
    return deap_fail(r->err, DEAP_EPARSE, r->path, 1, 0, NULL,
                     "UTF-16 text; save the file as UTF-8 (or ASCII) CSV");
  if (len >= 3 && buf[0] == 0xEF && buf[1] == 0xBB && buf[2] == 0xBF) {
    pos = 3;
    note_add(r->notes, sizeof r->notes, "UTF-8 byte order mark skipped");
  }
  /* Size the arrays once from the number of line breaks (an upper bound on the rows). */
  size_t breaks = 1;
  for (const unsigned char *q = buf + pos; (q = memchr(q, '\n', len - (size_t)(q - buf)));
       ++q)
    ++breaks;
  int rc0 = reserve_rows(r, breaks);
  if (rc0) return rc0;
  int state = 0; /* 0: expecting the header, 1: the units row or data, 2: data */
  long lineno = 0;
  while (pos < len) {
    ++lineno;
    const unsigned char *s = buf + pos;
    size_t L = 0;
    int high = 0;
    for (; pos + L < len; ++L) {
      unsigned char ch = s[L];
      if (ch == '\n' || ch == '\r') break;
      if (ch < 0x20 && ch != '\t') {
        if (ch == 0)
          return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                           "binary data: NUL byte at byte %zu of the line; expected CSV text",
                           L + 1);
        return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                         "binary data: control byte 0x%02X at byte %zu of the line; expected "
                         "CSV text",
                         ch, L + 1);
      }
      if (ch == 0x7F)
        return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                         "binary data: control byte 0x7F at byte %zu of the line; expected "
                         "CSV text",
                         L + 1);
      high |= ch >= 0x80;
    }
    pos += L;
    if (pos < len && buf[pos] == '\r') ++pos;
    if (pos < len && buf[pos] == '\n') ++pos;

    size_t lead = 0;
    while (lead < L && (s[lead] == ' ' || s[lead] == '\t')) ++lead;
    if (lead == L) continue; /* blank line */
    if (s[lead] == '#') {
      r->comment_lines++;
      continue;
    }
    const char *text = (const char *)s;
    char *converted = NULL;
    size_t tlen = L;
    if (high && utf8_valid_prefix(s, L) != L) {
      if (state == 0) {
        converted = gbk_to_utf8(text, L, &tlen);
        if (converted) {
          text = converted;
          note_add(r->notes, sizeof r->notes, "header in GBK");
        } else {
          /* unreadable names: roles must come from a units row or the override */
          note_add(r->notes, sizeof r->notes, "header on line %ld not readable (not UTF-8 or GBK)",
                   lineno);
        }
      } else {
        size_t bad = utf8_valid_prefix(s, L);
        return deap_fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                         "invalid byte 0x%02X at byte %zu of the line (not UTF-8 text): binary "
                         "data or an unsupported encoding",
                         s[bad], bad + 1);
      }
    }
    if (state == 0) {
      r->delim = detect_delim(text, tlen);
      r->decimal_comma = r->delim == ';';
      csv_set_delim(&r->csv, r->delim);
      csv_set_space_func(&r->csv, r->delim == '\t' ? space_only : space_or_tab);
      if (r->delim != ',')
        note_add(r->notes, sizeof r->notes, "%s-delimited%s",
                 r->delim == ';' ? "semicolon" : "tab",
                 r->decimal_comma ? ", decimal commas accepted" : "");
    }
    int rc = split_line(r, text, tlen, lineno);
    if (!rc && converted == NULL && state == 0 && high && utf8_valid_prefix(s, L) != L) {
      /* unreadable header: keep the field count, drop the names */
      for (size_t i = 0; i < r->row.n; ++i) r->row.text[r->row.off[i]] = '\0', r->row.flen[i] = 0;
    }
    free(converted);
    if (rc) return rc;
    if (state == 0) {
      rc = header_row(r, lineno);
      if (rc) return rc;
      if (!r->have_header) {
        rc = finalize_columns(r);
        if (!rc) rc = data_row(r, lineno);
        if (rc) return rc;
        state = 2;
      } else {
        state = 1;
      }
      continue;
    }
    if (state == 1) {
      state = 2;
      if (r->row.n == r->ncols && is_units_row(r)) {
        units_row(r, lineno);
        rc = finalize_columns(r);
        if (rc) return rc;
        continue;
      }
      rc = finalize_columns(r);
      if (rc) return rc;
    }
    rc = data_row(r, lineno);
    if (rc) return rc;
  }
  if (state == 0)
    return deap_fail(r->err, DEAP_EPARSE, r->path, 0, 0, NULL,
                     "no content: only blank or comment lines; expected a header row and data "
                     "rows");
  if (state == 1) {
    int rc = finalize_columns(r);
    if (rc) return rc;
  }
  if (r->comment_lines)
    note_add(r->notes, sizeof r->notes, "%zu comment line%s skipped", r->comment_lines,
             r->comment_lines == 1 ? "" : "s");
  if (r->empty_rows)
    note_add(r->notes, sizeof r->notes, "%zu row%s of empty fields skipped", r->empty_rows,
             r->empty_rows == 1 ? "" : "s");
  return 0;
}

int deap_record_parse_buffer(const char *label, const unsigned char *buf, size_t len,
                             const deap_read_options *opt_in, deap_record **out,
                             deap_error *err) {
  if (err) deap_error_clear(err);
  if (!out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_record_read: out is NULL");
  *out = NULL;
  if (!label) label = "";
  if (!buf && len) return deap_fail(err, DEAP_EINVAL, label, 0, 0, NULL, "buffer is NULL");
  deap_read_options opt = opt_in ? *opt_in : deap_read_default_options();
  int rc = check_options(label, opt.kind, opt.mode, err);
  if (rc) return rc;
  if (!(opt.gauge_length_m >= 0) || !isfinite(opt.gauge_length_m))
    return deap_fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "gauge length %g m: expected > 0 (or 0 = not given)", opt.gauge_length_m);
  if (!(opt.area_m2 >= 0) || !isfinite(opt.area_m2))
    return deap_fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "area %g m^2: expected > 0 (or 0 = not given)", opt.area_m2);

  reader r;
  memset(&r, 0, sizeof r);
  r.path = label;
  r.opt = &opt;
  r.err = err;
  r.col_time = r.col_def = r.col_load = -1;
  r.c_locale = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
  if (r.c_locale == (locale_t)0) return DEAP_FAIL(err, DEAP_ENOMEM, "newlocale failed");
  if (csv_init(&r.csv, CSV_STRICT | CSV_STRICT_FINI) != 0) {
    freelocale(r.c_locale);
    return DEAP_FAIL(err, DEAP_ENOMEM, "csv_init failed");
  }
  rc = parse_lines(&r, buf, len);

  deap_record *rec = NULL;
  if (!rc) {
    rec = calloc(1, sizeof *rec);
    if (!rec || !(rec->path = strdup(label))) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  if (!rc) {
    rec->kind = opt.kind;
    rec->mode = opt.mode;
    rec->n = r.n;
    rec->line = r.line, r.line = NULL;
    rec->stress = r.stress, r.stress = NULL;
    if (r.col_time >= 0) rec->time = r.time, r.time = NULL;
    if (r.col_def >= 0) rec->stretch = r.stretch, r.stretch = NULL;
    unsigned char md[32];
    unsigned mdlen = 0;
    if (!EVP_Digest(buf, len, md, &mdlen, EVP_sha256(), NULL) || mdlen != 32)
      rc = DEAP_FAIL(err, DEAP_ENOMEM, "SHA-256 failed");
    else
      sha256_hex(md, rec->sha256);
  }
  if (!rc) {
    check_ctx c = {.path = label,
                   .unit_word = "line",
                   .header_line = r.units_line > 0 ? r.units_line : r.header_line,
                   .col_time = r.col_time + 1,
                   .col_def = r.col_def + 1,
                   .col_load = r.col_load + 1,
                   .name_time = col_label(&r, r.col_time),
                   .name_def = col_label(&r, r.col_def),
                   .name_load = col_label(&r, r.col_load)};
    rc = check_record(rec, &c, opt.allow_compression, opt.allow_nonrelaxing, err);
  }
  if (!rc) {
    double named = stretch_from_name(label, opt.kind);
    double level = opt.kind == DEAP_TEST_RELAXATION && rec->stretch ? rec->stretch[rec->n - 1]
                                                                    : rec->peak_stretch;
    if (named > 0 && isfinite(level) && fabs(level - named) > DEAP_NAME_PEAK_TOL * named)
      note_add(r.notes, sizeof r.notes, "%s stretch %.4g (file name suggests %.4g)",
               opt.kind == DEAP_TEST_RELAXATION ? "hold" : "peak", level, named);
    memcpy(rec->notes, r.notes, sizeof rec->notes);
  }
  if (rc) {
    deap_record_free(rec);
    rec = NULL;
  }
  csv_free(&r.csv);
  freelocale(r.c_locale);
  free(r.row.text);
  free(r.row.off);
  free(r.row.flen);
  free(r.cols);
  free(r.time);
  free(r.stretch);
  free(r.stress);
  free(r.line);
  *out = rec;
  return rc;
}

static int io_error(deap_error *err, const char *path, const char *what, int errnum) {
  char buf[128];
  const char *msg = strerror_r(errnum, buf, sizeof buf); /* GNU: returns the text */
  return deap_fail(err, DEAP_EIO, path, 0, 0, NULL, "%s: %s", what, msg);
}

int deap_record_read(const char *path, const deap_read_options *opt, deap_record **out,
                     deap_error *err) {
  if (out) *out = NULL;
  if (!path || !out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_record_read: NULL argument");
  FILE *f = fopen(path, "rb");
  if (!f) return io_error(err, path, "cannot open for reading", errno);
  size_t cap = 1 << 16, len = 0;
  unsigned char *buf = malloc(cap);
  if (!buf) {
    fclose(f);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory reading %s", path);
  }
  for (;;) {
    if (len == cap) {
      unsigned char *nb = cap > ((size_t)-1) / 2 ? NULL : realloc(buf, cap * 2);
      if (!nb) {
        free(buf);
        fclose(f);
        return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory reading %s", path);
      }
      buf = nb;
      cap *= 2;
    }
    size_t got = fread(buf + len, 1, cap - len, f);
    len += got;
    if (got == 0) break;
  }
  if (ferror(f)) {
    int e = errno;
    free(buf);
    fclose(f);
    return io_error(err, path, "read error", e);
  }
  fclose(f);
  int rc = deap_record_parse_buffer(path, buf, len, opt, out, err);
  free(buf);
  return rc;
}

int deap_record_from_arrays(const char *path, deap_test_kind kind, deap_mode mode, size_t n,
                            const double *time, const double *stretch, const double *stress,
                            deap_record **out, deap_error *err) {
  if (err) deap_error_clear(err);
  if (!out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_record_from_arrays: out is NULL");
  *out = NULL;
  if (!path) path = "";
  int rc = check_options(path, kind, mode, err);
  if (rc) return rc;
  if (!stress)
    return deap_fail(err, DEAP_EINVAL, path, 0, 0, NULL, "no stress array");
  if (kind == DEAP_TEST_TENSILE && !stretch)
    return deap_fail(err, DEAP_EINVAL, path, 0, 0, NULL, "a tensile test needs a stretch array");
  if (n > 0 && (n > ((size_t)-1) / (2 * sizeof(double))))
    return DEAP_FAIL(err, DEAP_ENOMEM, "too many rows");
  deap_record *rec = calloc(1, sizeof *rec);
  if (!rec) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  size_t bytes = (n ? n : 1) * sizeof(double);
  rec->path = strdup(path);
  rec->kind = kind;
  rec->mode = mode;
  rec->n = n;
  rec->stress = malloc(bytes);
  rec->line = malloc((n ? n : 1) * sizeof(long));
  if (time) rec->time = malloc(bytes);
  if (stretch) rec->stretch = malloc(bytes);
  if (!rec->path || !rec->stress || !rec->line || (time && !rec->time) ||
      (stretch && !rec->stretch)) {
    deap_record_free(rec);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  if (n) {
    memcpy(rec->stress, stress, n * sizeof(double));
    if (time) memcpy(rec->time, time, n * sizeof(double));
    if (stretch) memcpy(rec->stretch, stretch, n * sizeof(double));
  }
  for (size_t i = 0; i < n; ++i) rec->line[i] = (long)i + 1;
  check_ctx c = {.path = path,
                 .unit_word = "row",
                 .header_line = 0,
                 .col_time = 0,
                 .col_def = 0,
                 .col_load = 0,
                 .name_time = "time",
                 .name_def = "stretch",
                 .name_load = "stress"};
  rc = check_record(rec, &c, 0, 0, err);
  if (rc) {
    deap_record_free(rec);
    return rc;
  }
  *out = rec;
  return 0;
}

int deap_sha256_file(const char *path, char hex[65], deap_error *err) {
  if (!path || !hex) return DEAP_FAIL(err, DEAP_EINVAL, "deap_sha256_file: NULL argument");
  FILE *f = fopen(path, "rb");
  if (!f) return io_error(err, path, "cannot open for reading", errno);
  EVP_MD_CTX *ctx = EVP_MD_CTX_new();
  if (!ctx || !EVP_DigestInit_ex(ctx, EVP_sha256(), NULL)) {
    EVP_MD_CTX_free(ctx);
    fclose(f);
    return DEAP_FAIL(err, DEAP_ENOMEM, "SHA-256 context");
  }
  unsigned char chunk[1 << 15];
  size_t got;
  int ok = 1;
  while ((got = fread(chunk, 1, sizeof chunk, f)) > 0)
    if (!EVP_DigestUpdate(ctx, chunk, got)) ok = 0;
  int read_err = ferror(f) ? errno : 0;
  fclose(f);
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned mdlen = 0;
  if (ok && !read_err) ok = EVP_DigestFinal_ex(ctx, md, &mdlen) && mdlen == 32;
  EVP_MD_CTX_free(ctx);
  if (read_err) return io_error(err, path, "read error", read_err);
  if (!ok) return deap_fail(err, DEAP_EIO, path, 0, 0, NULL, "SHA-256 failed");
  sha256_hex(md, hex);
  return 0;
}
