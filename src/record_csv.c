/* The CSV pass of the test-file reader: the file is split into physical lines here (so every
 * row keeps its line number and '#' comments and blank lines can be skipped); each line's
 * fields are then parsed by libcsv in strict mode, which handles quoting. */
#define _GNU_SOURCE /* newlocale/strtod_l (POSIX 2008 + glibc), GNU strerror_r */
#include "record_internal.h"

#include <iconv.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <stdint.h>
#include <string.h>
#include <sys/mman.h>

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

/* ---------------------------------------------------------------- one line's fields (libcsv) */

static void rb_field(void *s, size_t len, void *data) {
  deap__rowbuf *rb = data;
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

/* libcsv trims spaces around unquoted fields; tab too unless it is the delimiter. */
static int space_or_tab(unsigned char c) { return c == ' ' || c == '\t'; }
static int space_only(unsigned char c) { return c == ' '; }

/* Split one physical line into r->row with libcsv. */
static int split_line(deap__reader *r, const char *line, size_t len, long lineno) {
  r->row.n = 0;
  r->row.len = 0;
  size_t used = csv_parse(&r->csv, line, len, rb_field, rb_row, &r->row);
  int fini = used == len ? csv_fini(&r->csv, rb_field, rb_row, &r->row) : 0;
  if (r->row.oom || csv_error(&r->csv) == CSV_ENOMEM)
    return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory splitting line %ld", lineno);
  if (used < len)
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, (long)r->row.n + 1,
                     deap__col_label(r, (long)r->row.n),
                     "misplaced quote: a field must be either entirely quoted (\"1.5\") or "
                     "contain no quote");
  if (fini != 0)
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, (long)r->row.n + 1,
                     deap__col_label(r, (long)r->row.n),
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

/* Prefault the pages of a freshly grown row array in one call (Linux >= 5.14): the rows are
 * written once, in order, and one page fault per 4 KiB otherwise costs about as much as parsing
 * the numbers in them (measured on a VM: 30 % of a 1e6-row read). A hint; errors ignored. */
static void prefault(void *p, size_t from, size_t to) {
#if defined(__linux__) && defined(MADV_POPULATE_WRITE)
  const uintptr_t page = 4096;
  if (to - from < ((size_t)1 << 20)) return;
  uintptr_t start = ((uintptr_t)p + from + page - 1) & ~(page - 1);
  uintptr_t end = ((uintptr_t)p + to) & ~(page - 1);
  if (end > start) (void)madvise((void *)start, end - start, MADV_POPULATE_WRITE);
#else
  (void)p, (void)from, (void)to;
#endif
}

/* Grow the row arrays to nc rows. */
static int reserve_rows(deap__reader *r, size_t nc) {
  if (nc <= r->cap) return 0;
  if (nc > ((size_t)-1) / sizeof(double))
    return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
  double **arrays[3] = {&r->time, &r->stretch, &r->stress};
  for (int k = 0; k < 3; ++k) {
    double *a = realloc(*arrays[k], nc * sizeof *a);
    if (!a) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
    *arrays[k] = a;
    prefault(a, r->cap * sizeof *a, nc * sizeof *a);
  }
  long *l = realloc(r->line, nc * sizeof *l);
  if (!l) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
  r->line = l;
  prefault(l, r->cap * sizeof *l, nc * sizeof *l);
  r->cap = nc;
  return 0;
}

void deap__reader_ctx(const deap__reader *r, deap__check_ctx *c) {
  *c = (deap__check_ctx){.path = r->path,
                         .unit_word = "line",
                         .header_line = r->units_line > 0 ? r->units_line : r->header_line,
                         .col_time = r->col_time + 1,
                         .col_def = r->col_def + 1,
                         .col_load = r->col_load + 1,
                         .name_time = deap__col_label(r, r->col_time),
                         .name_def = deap__col_label(r, r->col_def),
                         .name_load = deap__col_label(r, r->col_load)};
}

/* The per-row checks of deap__check_record on a row as it arrives (then in cache). */
static int check_row(deap__reader *r, const double v[3], long lineno) {
  if (!r->have_ctx) deap__reader_ctx(r, &r->ctx), r->have_ctx = 1; /* columns known by now */
  int rc = deap__check_row(&r->ctx, v, r->col_time >= 0, r->col_def >= 0, r->prev_time, lineno,
                           r->prev_line, r->opt->allow_compression, r->opt->kind, r->err);
  r->prev_time = v[0];
  r->prev_line = lineno;
  return rc;
}

/* deap_record_stream: hand a checked row to the caller. */
static int stream_row(deap__reader *r, const double v[3], long lineno) {
  deap_row row = {.index = r->n, .line = lineno, .time = v[0], .stretch = v[1], .stress = v[2]};
  if (r->row_fn(&row, r->row_user))
    return deap__fail(r->err, DEAP_ECANCELED, r->path, lineno, 0, NULL,
                     "reading stopped by the row callback");
  r->n++;
  return 0;
}

/* Append a row (SI units), growing the arrays by doubling, or hand it to the row callback;
 * refuses rows beyond opt->max_rows. */
static int push_row(deap__reader *r, double t, double s, double p, long lineno) {
  size_t max = r->opt->max_rows;
  if (max > 0 && r->n >= max)
    return deap__fail(r->err, DEAP_EDATA, r->path, lineno, 0, NULL,
                     "more than %zu data rows (the reader's cap, option max_rows); raise "
                     "max_rows (0 = no cap) or split the file",
                     max);
  if (s > r->peak_def) r->peak_def = s, r->peak_line = lineno, r->peak_index = r->n;
  const double v[3] = {t, s, p};
  int rc = check_row(r, v, lineno);
  if (rc) return rc;
  if (r->row_fn) return stream_row(r, v, lineno);
  if (r->n == r->cap) {
    size_t nc = r->cap ? 2 * r->cap : 1024;
    if (max > 0 && nc > max) nc = max;
    rc = reserve_rows(r, nc);
    if (rc) return rc;
  }
  r->time[r->n] = t;
  r->stretch[r->n] = s;
  r->stress[r->n] = p;
  r->line[r->n] = lineno;
  r->n++;
  return 0;
}

static int number_error(deap__reader *r, int status, long lineno, long c, const char *f) {
  const deap__column *col = &r->cols[c];
  char shown[48];
  deap__strlcpy(shown, f, sizeof shown);
  char what[64];
  if (col->unit && col->unit->dim == DEAP_DIM_RATIO)
    snprintf(what, sizeof what, "%s, %s", deap__role_name(col->role),
             col->unit->div != 1 ? "in %" : "dimensionless");
  else
    snprintf(what, sizeof what, "%s in %s", deap__role_name(col->role),
             col->unit ? col->unit->name : "?");
  switch (status) {
  case DEAP_NUM_EMPTY:
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, c + 1, deap__col_label(r, c),
                     "empty field; expected a number (%s)", what);
  case DEAP_NUM_NONFINITE:
    return deap__fail(r->err, DEAP_EDATA, r->path, lineno, c + 1, deap__col_label(r, c),
                     "non-finite value '%s'; expected a finite number", shown);
  case DEAP_NUM_RANGE:
    return deap__fail(r->err, DEAP_EDATA, r->path, lineno, c + 1, deap__col_label(r, c),
                     "value '%s' overflows a double; expected a finite number", shown);
  default:
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, c + 1, deap__col_label(r, c),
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

/* Convert a row's values v (time, deformation, load in the columns' units) to SI and keep it. */
static int store_row(deap__reader *r, double v[3], long lineno) {
  const long cols[3] = {r->col_time, r->col_def, r->col_load};
  for (int k = 0; k < 3; ++k)
    if (cols[k] >= 0) v[k] = to_si(v[k], r->cols[cols[k]].unit);
  if (r->col_def >= 0) {
    deap_role role = r->cols[r->col_def].role;
    if (role == DEAP_ROLE_STRAIN) v[1] = 1.0 + v[1];
    else if (role == DEAP_ROLE_DISPLACEMENT) v[1] = 1.0 + v[1] / r->opt->gauge_length_m;
  }
  deap_role load = r->cols[r->col_load].role;
  if (load == DEAP_ROLE_FORCE) v[2] /= r->opt->area_m2;
  else if (load == DEAP_ROLE_SHUNT) v[2] /= r->opt->shunt_ohm;
  else if (load == DEAP_ROLE_TRUE_STRESS && v[1] > 0) /* stretch <= 0 is refused later */
    v[2] /= v[1]; /* current area A = A0 / stretch (incompressible) */
  return push_row(r, v[0], v[1], v[2], lineno);
}

static int data_row(deap__reader *r, long lineno) {
  int all_empty = 1;
  for (size_t i = 0; i < r->row.n && all_empty; ++i) {
    const char *f = deap__rb_get(&r->row, i);
    for (size_t k = 0; k < r->row.flen[i]; ++k)
      if (f[k] != ' ' && f[k] != '\t') { all_empty = 0; break; }
  }
  if (all_empty) {
    r->empty_rows++;
    return 0;
  }
  if (r->row.n != r->ncols)
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno,
                     (long)(r->row.n < r->ncols ? r->row.n : r->ncols) + 1, NULL,
                     "ragged row: %zu fields, expected %zu as on line %ld", r->row.n, r->ncols,
                     r->header_line > 0 ? r->header_line : r->first_line);
  double v[3] = {NAN, NAN, NAN};
  const long cols[3] = {r->col_time, r->col_def, r->col_load};
  for (int k = 0; k < 3; ++k) {
    long c = cols[k];
    if (c < 0) continue;
    const char *f = deap__rb_get(&r->row, (size_t)c);
    int st = deap__parse_number(f, r->row.flen[c], r->decimal_comma, r->c_locale, &v[k]);
    if (st != DEAP_NUM_OK) return number_error(r, st, lineno, c, f);
  }
  return store_row(r, v, lineno);
}

/* A control byte on a line: the file is binary, not CSV text. */
static int control_byte_error(deap__reader *r, long lineno, unsigned char ch, size_t at) {
  if (ch == 0)
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                     "binary data: NUL byte at byte %zu of the line; expected CSV text", at);
  return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                   "binary data: control byte 0x%02X at byte %zu of the line; expected CSV text",
                   ch, at);
}

/* Length of the line starting at s (up to '\r', '\n' or avail bytes) into *len; refuses
 * control bytes other than tab; *flags has LINE_HIGH if a byte is >= 0x80, LINE_QUOTE if a
 * '"' occurs. */
enum { LINE_HIGH = 1, LINE_QUOTE = 2 };
static int scan_line(deap__reader *r, const unsigned char *s, size_t avail, long lineno,
                     size_t *len, int *flags) {
  size_t L = 0;
  int f = 0;
  for (; L < avail; ++L) {
    unsigned char ch = s[L];
    if (ch >= 0x20 && ch < 0x7F && ch != '"') continue;
    if (ch == '\n' || ch == '\r') break;
    if ((ch < 0x20 && ch != '\t') || ch == 0x7F) return control_byte_error(r, lineno, ch, L + 1);
    if (ch == '"') f |= LINE_QUOTE;
    else if (ch >= 0x80) f |= LINE_HIGH;
  }
  *len = L;
  *flags = f;
  return 0;
}

/* Text of a line that is not all UTF-8: the header may be GBK (converted into *converted,
 * which the caller frees) or unreadable (*unreadable = 1: names dropped, roles must come from
 * a units row or the override); any later line is refused. */
static int decode_line(deap__reader *r, const unsigned char *s, size_t L, long lineno,
                       const char **text, size_t *tlen, char **converted, int *unreadable) {
  size_t valid = utf8_valid_prefix(s, L);
  if (valid == L) return 0;
  if (r->state != DEAP_LINE_HEADER)
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                     "invalid byte 0x%02X at byte %zu of the line (not UTF-8 text): binary "
                     "data or an unsupported encoding",
                     s[valid], valid + 1);
  *converted = gbk_to_utf8((const char *)s, L, tlen);
  if (*converted) {
    *text = *converted;
    deap__note_add(r->notes, sizeof r->notes, "header in GBK");
  } else {
    *unreadable = 1;
    deap__note_add(r->notes, sizeof r->notes, "header on line %ld not readable (not UTF-8 or GBK)",
                   lineno);
  }
  return 0;
}

/* The delimiter (and with it the decimal mark) from the first content line. */
static void set_delimiter(deap__reader *r, const char *text, size_t tlen) {
  r->delim = detect_delim(text, tlen);
  r->decimal_comma = r->delim == ';';
  csv_set_delim(&r->csv, r->delim);
  csv_set_space_func(&r->csv, r->delim == '\t' ? space_only : space_or_tab);
  if (r->delim != ',')
    deap__note_add(r->notes, sizeof r->notes, "%s-delimited%s",
                   r->delim == ';' ? "semicolon" : "tab",
                   r->decimal_comma ? ", decimal commas accepted" : "");
}

/* The split fields of a content line, by where the pass is. */
static int content_line(deap__reader *r, long lineno) {
  int rc;
  switch (r->state) {
  case DEAP_LINE_HEADER:
    rc = deap__header_row(r, lineno);
    if (rc) return rc;
    if (r->have_header) {
      r->state = DEAP_LINE_UNITS_OR_DATA;
      return 0;
    }
    r->state = DEAP_LINE_DATA; /* a columns override named the columns of a data line */
    rc = deap__finalize_columns(r);
    return rc ? rc : data_row(r, lineno);
  case DEAP_LINE_UNITS_OR_DATA:
    r->state = DEAP_LINE_DATA;
    if (r->row.n == r->ncols && deap__is_units_row(r)) {
      deap__units_row(r, lineno);
      return deap__finalize_columns(r);
    }
    rc = deap__finalize_columns(r);
    return rc ? rc : data_row(r, lineno);
  case DEAP_LINE_DATA: break;
  }
  return data_row(r, lineno);
}

/* The first content line of a JSON file: '{', or '[' alone or before '{', '[' or '"' (a CSV
 * header or unit line never starts so: "[s]" is a unit). */
static int looks_like_json(const unsigned char *s, size_t n) {
  if (n && s[0] == '{') return 1;
  if (!n || s[0] != '[') return 0;
  size_t i = 1;
  while (i < n && (s[i] == ' ' || s[i] == '\t')) ++i;
  return i == n || s[i] == '{' || s[i] == '[' || s[i] == '"';
}

/* One physical line s[0..L) (terminator excluded), number lineno. */
static int one_line(deap__reader *r, const unsigned char *s, size_t L, int flags, long lineno) {
  size_t lead = 0;
  while (lead < L && (s[lead] == ' ' || s[lead] == '\t')) ++lead;
  if (lead == L) return 0; /* blank line */
  if (s[lead] == '#') {
    r->comment_lines++;
    return 0;
  }
  if (r->state == DEAP_LINE_HEADER && looks_like_json(s + lead, L - lead))
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, (long)lead + 1, NULL,
                      "looks like JSON (it starts with '%c'), not a CSV test file: a parameter "
                      "file or scene is given with its own option", s[lead]);
  int rc = 0;
  const char *text = (const char *)s;
  size_t tlen = L;
  char *converted = NULL;
  int unreadable = 0;
  if (flags & LINE_HIGH) {
    rc = decode_line(r, s, L, lineno, &text, &tlen, &converted, &unreadable);
    if (rc) return rc;
  }
  if (r->state == DEAP_LINE_HEADER) set_delimiter(r, text, tlen);
  rc = split_line(r, text, tlen, lineno);
  free(converted);
  if (rc) return rc;
  if (unreadable) /* keep the field count, drop the names */
    for (size_t i = 0; i < r->row.n; ++i) r->row.text[r->row.off[i]] = '\0', r->row.flen[i] = 0;
  return content_line(r, lineno);
}

/* Refuse a UTF-16 file; skip a UTF-8 byte order mark (*pos = bytes to skip). */
static int file_start(deap__reader *r, const unsigned char *buf, size_t len, size_t *pos) {
  *pos = 0;
  if (len >= 2 && ((buf[0] == 0xFF && buf[1] == 0xFE) || (buf[0] == 0xFE && buf[1] == 0xFF)))
    return deap__fail(r->err, DEAP_EPARSE, r->path, 1, 0, NULL,
                     "UTF-16 text; save the file as UTF-8 (or ASCII) CSV");
  if (len >= 3 && buf[0] == 0xEF && buf[1] == 0xBB && buf[2] == 0xBF) {
    *pos = 3;
    deap__note_add(r->notes, sizeof r->notes, "UTF-8 byte order mark skipped");
  }
  return 0;
}

/* ---------------------------------------------------------------- the fast line path */

/* Blanks libcsv trims outside quotes: space, and tab unless it is the delimiter. */
static const unsigned char *skip_outer_blanks(const deap__reader *r, const unsigned char *p,
                                              const unsigned char *end) {
  while (p < end && (*p == ' ' || (*p == '\t' && r->delim != '\t'))) ++p;
  return p;
}

/* Blanks the number parser trims inside quotes. */
static const unsigned char *skip_inner_blanks(const unsigned char *p, const unsigned char *end) {
  while (p < end && (*p == ' ' || *p == '\t')) ++p;
  return p;
}

/* A numeric field at p: a number, blanks around it, optionally the whole of it in quotes, as
 * libcsv and deap__parse_number read it. Returns the byte after the field (the delimiter, the
 * line end or end) with the value in *out, or NULL when the field is anything else. */
static const unsigned char *fast_number(const deap__reader *r, const unsigned char *p,
                                        const unsigned char *end, double *out) {
  p = skip_outer_blanks(r, p, end);
  const int quoted = p < end && *p == '"';
  if (quoted) p = skip_inner_blanks(p + 1, end);
  size_t used = 0;
  if (deap__parse_number_prefix((const char *)p, (size_t)(end - p), r->decimal_comma,
                                r->c_locale, out, &used) != DEAP_NUM_OK)
    return NULL;
  p += used;
  if (quoted) {
    p = skip_inner_blanks(p, end);
    if (p == end || *p != '"') return NULL;
    ++p;
  }
  return skip_outer_blanks(r, p, end);
}

/* A data line at s[0..avail) in one pass, without libcsv or a copy: r->ncols fields split on
 * the delimiter, the time, deformation and load fields numbers (fast_number), the other fields
 * printable ASCII without quotes, then '\r', '\n' or the end of the bytes. Returns 1 with the
 * line's length in *len and its values in v (columns' units; NAN for an absent quantity), or 0
 * when the line needs the full path, which then gives any message: a comment, a blank or ragged
 * line, a field that is not a number, quotes elsewhere, control or non-ASCII bytes. Both paths
 * give the same fields, and deap__parse_number_prefix the same values as deap__parse_number. */
static int fast_line(const deap__reader *r, const unsigned char *s, size_t avail, size_t *len,
                     double v[3]) {
  const unsigned char *p = s, *end = s + avail;
  v[0] = v[1] = v[2] = NAN;
  for (long col = 0; col < (long)r->ncols; ++col) {
    if (col > 0) {
      if (p == end || *p != r->delim) return 0;
      ++p;
    }
    const int k = col == r->col_time ? 0 : col == r->col_def ? 1 : col == r->col_load ? 2 : -1;
    if (k >= 0) {
      p = fast_number(r, p, end, &v[k]);
      if (!p) return 0;
    } else {
      while (p < end && ((*p >= 0x20 && *p < 0x7F && *p != '"') || *p == '\t') && *p != r->delim)
        ++p;
    }
  }
  if (p < end && *p != '\n' && *p != '\r') return 0;
  *len = (size_t)(p - s);
  return 1;
}

int deap__feed(deap__reader *r, const unsigned char *buf, size_t len, int final, size_t *used) {
  size_t pos = 0;
  *used = 0;
  if (r->bytes_seen == 0 && len > 0) {
    if (len < 3 && !final) return 0; /* wait for enough bytes to see a byte order mark */
    int rc = file_start(r, buf, len, &pos);
    if (rc) return rc;
  }
  while (pos < len) {
    const unsigned char *s = buf + pos;
    size_t L = 0;
    int flags = 0, rc = 0;
    double v[3];
    const int fast = r->state == DEAP_LINE_DATA && fast_line(r, s, len - pos, &L, v);
    if (!fast) rc = scan_line(r, s, len - pos, r->lineno + 1, &L, &flags);
    if (rc) return rc;
    size_t next = pos + L;
    if (!final && (next == len || (buf[next] == '\r' && next + 1 == len))) break; /* partial */
    if (next < len && buf[next] == '\r') ++next;
    if (next < len && buf[next] == '\n') ++next;
    ++r->lineno;
    rc = fast ? store_row(r, v, r->lineno) : one_line(r, s, L, flags, r->lineno);
    if (rc) return rc;
    pos = next;
  }
  if (!final && len - pos > DEAP_MAX_LINE_BYTES)
    return deap__fail(r->err, DEAP_EPARSE, r->path, r->lineno + 1, 0, NULL,
                     "line longer than %d bytes; expected CSV text with line breaks",
                     DEAP_MAX_LINE_BYTES);
  r->bytes_seen += pos;
  *used = pos;
  return 0;
}

/* A strain column read as a fraction (no unit, '-', '1', 'mm/mm') whose values only make sense
 * as percent: refused, naming the unit to add. */
static int check_strain_fraction(deap__reader *r) {
  if (r->col_def < 0 || r->n == 0) return 0;
  const deap__column *c = &r->cols[r->col_def];
  if (c->role != DEAP_ROLE_STRAIN || c->unit->div != 1) return 0;
  double strain = r->peak_def - 1.0;
  if (!(strain > DEAP_STRAIN_FRACTION_MAX)) return 0;
  return deap__fail(r->err, DEAP_EUNITS, r->path, r->peak_line, r->col_def + 1,
                   deap__col_label(r, r->col_def),
                   "strain %.6g read as a fraction (no unit) is a stretch of %.6g, beyond any "
                   "elastomer test: values like these are percent; write 'strain [%%]' (or give "
                   "fractions)",
                   strain, r->peak_def);
}

int deap__finish(deap__reader *r) {
  if (r->bytes_seen == 0)
    return deap__fail(r->err, DEAP_EPARSE, r->path, 0, 0, NULL,
                     "empty file; expected a header row and data rows");
  if (r->state == DEAP_LINE_HEADER)
    return deap__fail(r->err, DEAP_EPARSE, r->path, 0, 0, NULL,
                     "no content: only blank or comment lines; expected a header row and data "
                     "rows");
  if (r->state == DEAP_LINE_UNITS_OR_DATA) {
    int rc = deap__finalize_columns(r);
    if (rc) return rc;
  }
  int rc = check_strain_fraction(r);
  if (rc) return rc;
  if (r->comment_lines)
    deap__note_add(r->notes, sizeof r->notes, "%zu comment line%s skipped", r->comment_lines,
                   r->comment_lines == 1 ? "" : "s");
  if (r->empty_rows)
    deap__note_add(r->notes, sizeof r->notes, "%zu row%s of empty fields skipped",
                   r->empty_rows, r->empty_rows == 1 ? "" : "s");
  return 0;
}
