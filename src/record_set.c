/* Reading a file that holds several test curves keyed by an `id` column, and curves with a
 * `rate` column (stretch rate, 1/s) instead of time, as published digitised data come: one
 * record per id, time built from the rate. The numbers are read by deap_record_read (the
 * file's other columns are ignored there); this pass reads the id and rate fields of the rows
 * it kept and splits them. */
#define _GNU_SOURCE /* newlocale, getline */
#include "record_internal.h"

#include <errno.h>
#include <openssl/evp.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Longest id kept (longer ids are compared on their first DEAP_ID_MAX - 1 bytes). */
#define DEAP_ID_MAX 32
/* Relative difference of two rates of one curve above which they are not the same rate. */
#define DEAP_RATE_REL_TOL 1e-9
/* Smallest time step built from the rate (a repeated stretch value still advances time). */
#define DEAP_RATE_MIN_DT_S 1e-9

/* Where the id and rate fields are: 0-based columns, -1 if absent. */
typedef struct set_layout {
  char delim;
  long col_id, col_rate;
  long header_line;
  size_t ncols;
  char name_rate[64];
} set_layout;

/* The fields of line s split on delim: field i starts at f[i] with length fl[i], blanks and
 * one pair of quotes around it removed. Returns the field count (at most cap). */
static size_t split_fields(char *s, char delim, char **f, size_t *fl, size_t cap) {
  size_t n = 0;
  char *p = s;
  for (;;) {
    char *q = strchr(p, delim);
    char *end = q ? q : p + strlen(p);
    char *a = p, *b = end;
    while (a < b && (*a == ' ' || *a == '\t' || *a == '\r' || *a == '\n')) ++a;
    while (b > a && (b[-1] == ' ' || b[-1] == '\t' || b[-1] == '\r' || b[-1] == '\n')) --b;
    if (b - a >= 2 && *a == '"' && b[-1] == '"') ++a, --b;
    if (n < cap) f[n] = a, fl[n] = (size_t)(b - a);
    ++n;
    if (!q) break;
    p = q + 1;
  }
  return n < cap ? n : cap;
}

/* Header name (unit removed) is one of the words of list ("|"-separated), ignoring case. */
static int name_is(const char *field, size_t len, const char *list) {
  char buf[128], name[96], unit[32];
  if (len >= sizeof buf) return 0;
  memcpy(buf, field, len);
  buf[len] = '\0';
  deap__split_name_unit(buf, name, sizeof name, unit, sizeof unit);
  for (const char *w = list; *w;) {
    const char *bar = strchr(w, '|');
    size_t wl = bar ? (size_t)(bar - w) : strlen(w);
    if (strlen(name) == wl && strncasecmp(name, w, wl) == 0) return 1;
    if (!bar) break;
    w = bar + 1;
  }
  return 0;
}

static int io_fail(deap_error *err, const char *path, const char *what) {
  return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "%s: %s", what, strerror(errno));
}

/* The first content line of the file: the delimiter and the id and rate columns. */
static int scan_header(const char *path, FILE *f, set_layout *L, deap_error *err) {
  memset(L, 0, sizeof *L);
  L->col_id = L->col_rate = -1;
  char *line = NULL;
  size_t cap = 0;
  ssize_t got;
  long lineno = 0;
  while ((got = getline(&line, &cap, f)) >= 0) {
    ++lineno;
    char *s = line;
    if (lineno == 1 && got >= 3 && (unsigned char)s[0] == 0xEF && (unsigned char)s[1] == 0xBB &&
        (unsigned char)s[2] == 0xBF)
      s += 3;
    while (*s == ' ' || *s == '\t') ++s;
    if (*s == '\0' || *s == '\n' || *s == '\r' || *s == '#') continue;
    L->delim = strchr(s, ',') ? ',' : strchr(s, ';') ? ';' : strchr(s, '\t') ? '\t' : ',';
    char *fld[256];
    size_t fl[256];
    L->ncols = split_fields(s, L->delim, fld, fl, 256);
    L->header_line = lineno;
    for (size_t i = 0; i < L->ncols; ++i) {
      if (name_is(fld[i], fl[i], "id|curve|curve id|curve_id")) {
        if (L->col_id >= 0) {
          free(line);
          return deap__fail(err, DEAP_EPARSE, path, lineno, (long)i + 1, "id",
                           "a second id column (the first is column %ld); expected one",
                           L->col_id + 1);
        }
        L->col_id = (long)i;
      } else if (name_is(fld[i], fl[i], "rate|stretch rate|stretch_rate|strain rate|strain_rate")) {
        L->col_rate = (long)i;
        const size_t n = fl[i] < sizeof L->name_rate ? fl[i] : sizeof L->name_rate - 1;
        memcpy(L->name_rate, fld[i], n);
        L->name_rate[n] = '\0';
      }
    }
    break;
  }
  free(line);
  if (ferror(f)) return io_fail(err, path, "read error");
  return 0;
}

/* The id (text) and rate of each kept row, from the lines rec->line names. */
static int read_keys(const char *path, FILE *f, const set_layout *L, const deap_record *rec,
                     char (*id)[DEAP_ID_MAX], double *rate, deap_error *err) {
  locale_t c_locale = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
  if (c_locale == (locale_t)0) return DEAP_FAIL(err, DEAP_ENOMEM, "newlocale failed");
  char *line = NULL;
  size_t cap = 0, j = 0;
  long lineno = 0;
  int rc = 0;
  rewind(f);
  while (!rc && j < rec->n && getline(&line, &cap, f) >= 0) {
    if (++lineno != rec->line[j]) continue;
    char *fld[256];
    size_t fl[256];
    const size_t nf = split_fields(line, L->delim, fld, fl, 256);
    if (L->col_id >= 0) {
      if ((size_t)L->col_id >= nf || fl[L->col_id] == 0) {
        rc = deap__fail(err, DEAP_EPARSE, path, lineno, L->col_id + 1, "id",
                        "empty id; expected the id of the curve this row belongs to");
        break;
      }
      const size_t n = fl[L->col_id] < DEAP_ID_MAX ? fl[L->col_id] : DEAP_ID_MAX - 1;
      memcpy(id[j], fld[L->col_id], n);
      id[j][n] = '\0';
    } else {
      id[j][0] = '\0';
    }
    if (L->col_rate >= 0) {
      double v = NAN;
      const int st = (size_t)L->col_rate < nf
                         ? deap__parse_number(fld[L->col_rate], fl[L->col_rate], L->delim == ';',
                                              c_locale, &v)
                         : DEAP_NUM_EMPTY;
      if (st != DEAP_NUM_OK || !(v > 0) || !isfinite(v)) {
        char shown[40];
        const size_t n = (size_t)L->col_rate < nf && fl[L->col_rate] < sizeof shown
                             ? fl[L->col_rate]
                             : 0;
        if (n) memcpy(shown, fld[L->col_rate], n);
        shown[n] = '\0';
        rc = deap__fail(err, DEAP_EDATA, path, lineno, L->col_rate + 1, L->name_rate,
                        "stretch rate '%s': expected a number > 0 (1/s)", shown);
        break;
      }
      rate[j] = v;
    }
    ++j;
  }
  free(line);
  freelocale(c_locale);
  if (!rc && ferror(f)) rc = io_fail(err, path, "read error");
  if (!rc && j < rec->n)
    rc = deap__fail(err, DEAP_EIO, path, lineno, 0, NULL,
                    "file changed while being read (line %ld not found)", rec->line[j]);
  return rc;
}

void deap_record_set_free(deap_record **recs, size_t n) {
  if (!recs) return;
  for (size_t i = 0; i < n; ++i) deap_record_free(recs[i]);
  free(recs);
}

/* The record of rows idx[0..m) of all, time from rate when all has none; label names it. */
static int make_curve(const deap_record *all, const size_t *idx, size_t m, const double *rate,
                      const char *label, const deap_read_options *opt, const set_layout *L,
                      const char *path, deap_record **out, deap_error *err) {
  deap_record *rec = calloc(1, sizeof *rec);
  if (!rec) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  const size_t bytes = (m ? m : 1) * sizeof(double);
  const int build_time = !all->time && L->col_rate >= 0 && all->stretch;
  rec->path = strdup(label);
  rec->kind = opt->kind;
  rec->mode = opt->mode;
  rec->n = m;
  rec->stress = malloc(bytes);
  rec->line = malloc((m ? m : 1) * sizeof(long));
  if (all->time || build_time) rec->time = malloc(bytes);
  if (all->stretch) rec->stretch = malloc(bytes);
  if (!rec->path || !rec->stress || !rec->line || ((all->time || build_time) && !rec->time) ||
      (all->stretch && !rec->stretch)) {
    deap_record_free(rec);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  for (size_t i = 0; i < m; ++i) {
    const size_t k = idx[i];
    rec->stress[i] = all->stress[k];
    rec->line[i] = all->line[k];
    if (rec->stretch) rec->stretch[i] = all->stretch[k];
    if (all->time) rec->time[i] = all->time[k];
  }
  if (build_time) { /* constant stretch rate, loading and unloading alike */
    rec->time[0] = 0;
    for (size_t i = 1; i < m; ++i)
      rec->time[i] = rec->time[i - 1] +
                     fmax(fabs(rec->stretch[i] - rec->stretch[i - 1]) / rate[idx[i]],
                          DEAP_RATE_MIN_DT_S);
  }
  memcpy(rec->sha256, all->sha256, sizeof rec->sha256);
  if (strcmp(label, path) != 0) { /* one curve of several: a digest of its own */
    char text[65 + 4096];
    snprintf(text, sizeof text, "%s%s", all->sha256, label + strlen(path));
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned mdlen = 0;
    if (!EVP_Digest(text, strlen(text), md, &mdlen, EVP_sha256(), NULL) || mdlen != 32) {
      deap_record_free(rec);
      return DEAP_FAIL(err, DEAP_ENOMEM, "SHA-256 failed");
    }
    static const char digits[] = "0123456789abcdef";
    for (int i = 0; i < 32; ++i) {
      rec->sha256[2 * i] = digits[md[i] >> 4];
      rec->sha256[2 * i + 1] = digits[md[i] & 15];
    }
    rec->sha256[64] = '\0';
  }
  deap__check_ctx c = {.path = path,
                       .unit_word = "line",
                       .header_line = L->header_line,
                       .name_time = build_time ? L->name_rate : "time",
                       .name_def = "stretch",
                       .name_load = "stress"};
  const int rc = deap__check_record(rec, &c, opt->allow_compression, opt->allow_nonrelaxing, err);
  if (rc) {
    deap_record_free(rec);
    return rc;
  }
  memcpy(rec->notes, all->notes, sizeof rec->notes);
  if (build_time)
    deap__note_add(rec->notes, sizeof rec->notes,
                   "time from the %s column, %g 1/s (no time column)", L->name_rate,
                   rate[idx[0]]);
  *out = rec;
  return 0;
}

int deap_record_read_set(const char *path, const deap_read_options *opt_in, deap_record ***out,
                         size_t *n_out, deap_error *err) {
  if (err) deap_error_clear(err);
  if (out) *out = NULL;
  if (n_out) *n_out = 0;
  if (!path || !out || !n_out)
    return DEAP_FAIL(err, DEAP_EINVAL, "deap_record_read_set: NULL argument");
  deap_read_options opt = opt_in ? *opt_in : deap_read_default_options();
  FILE *f = fopen(path, "rb");
  if (!f) return io_fail(err, path, "cannot open for reading");
  set_layout L;
  int rc = scan_header(path, f, &L, err);
  /* the numbers, through the reader; rows of several curves together are a tensile history
   * (the relaxation checks apply to each curve once split) */
  deap_read_options first = opt;
  if (L.col_id >= 0 && first.kind == DEAP_TEST_RELAXATION) first.kind = DEAP_TEST_TENSILE;
  deap_record *all = NULL;
  if (!rc) rc = deap_record_read(path, &first, &all, err);
  if (!rc && L.col_id < 0 && (L.col_rate < 0 || all->time || !all->stretch) &&
      first.kind == opt.kind) {
    fclose(f); /* one curve, nothing to build: the reader's record as it is */
    deap_record **one = malloc(sizeof *one);
    if (!one) {
      deap_record_free(all);
      return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
    }
    one[0] = all;
    *out = one;
    *n_out = 1;
    return 0;
  }
  if (!rc && L.col_id >= 0 && all->time)
    rc = deap__fail(err, DEAP_EPARSE, path, L.header_line, L.col_id + 1, "id",
                    "several curves keyed by id with a time column: not supported; expected "
                    "stretch, stress and a rate column (1/s), or one curve per file");
  char (*id)[DEAP_ID_MAX] = NULL;
  double *rate = NULL;
  size_t *idx = NULL, *first_row = NULL, ncurves = 0;
  deap_record **recs = NULL;
  if (!rc) {
    id = calloc(all->n ? all->n : 1, sizeof *id);
    rate = calloc(all->n ? all->n : 1, sizeof *rate);
    idx = malloc((all->n ? all->n : 1) * sizeof *idx);
    first_row = malloc((all->n ? all->n : 1) * sizeof *first_row);
    if (!id || !rate || !idx || !first_row) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  if (!rc) rc = read_keys(path, f, &L, all, id, rate, err);
  fclose(f);
  /* the curves in order of first appearance */
  for (size_t i = 0; !rc && i < all->n; ++i) {
    size_t c = 0;
    while (c < ncurves && strcmp(id[first_row[c]], id[i]) != 0) ++c;
    if (c == ncurves) first_row[ncurves++] = i;
    else if (L.col_rate >= 0 &&
             fabs(rate[i] - rate[first_row[c]]) > DEAP_RATE_REL_TOL * rate[first_row[c]])
      rc = deap__fail(err, DEAP_EDATA, path, all->line[i], L.col_rate + 1, L.name_rate,
                      "stretch rate %g 1/s differs from the %g 1/s of curve id %s on line %ld; "
                      "expected one rate per curve",
                      rate[i], rate[first_row[c]], id[i], all->line[first_row[c]]);
  }
  if (!rc && !(recs = calloc(ncurves ? ncurves : 1, sizeof *recs)))
    rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  for (size_t c = 0; !rc && c < ncurves; ++c) {
    size_t m = 0;
    for (size_t i = first_row[c]; i < all->n; ++i)
      if (strcmp(id[i], id[first_row[c]]) == 0) idx[m++] = i;
    char label[4096];
    if (L.col_id >= 0)
      snprintf(label, sizeof label, "%s#id=%s", path, id[first_row[c]]);
    else
      snprintf(label, sizeof label, "%s", path);
    rc = make_curve(all, idx, m, rate, label, &opt, &L, path, &recs[c], err);
    if (!rc && L.col_id >= 0)
      deap__note_add(recs[c]->notes, sizeof recs[c]->notes,
                     "curve id %s of %zu in the file (%zu rows from line %ld)", id[first_row[c]],
                     ncurves, m, recs[c]->line[0]);
  }
  free(id);
  free(rate);
  free(idx);
  free(first_row);
  deap_record_free(all);
  if (rc) {
    deap_record_set_free(recs, ncurves);
    return rc;
  }
  *out = recs;
  *n_out = ncurves;
  return 0;
}
