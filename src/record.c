/* Reading one tensile or relaxation test file (CSV, through libcsv) into a record in SI units:
 * the entry points and the records. Numbers are parsed in the "C" locale whatever the caller's
 * locale is. */
#define _GNU_SOURCE /* newlocale/strtod_l (POSIX 2008 + glibc), GNU strerror_r */
#include "record_internal.h"

#include <errno.h>
#include <math.h>
#include <openssl/evp.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Relative difference between the data's peak stretch and the one in the file name above
 * which the reader leaves a note. */
#define DEAP_NAME_PEAK_TOL 0.02

void deap__note_add(char *notes, size_t n, const char *fmt, ...) {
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

/* Name of column c (0-based) for messages: header text, else its role, else NULL. */
const char *deap__col_label(const deap__reader *r, long c) {
  if (c < 0 || !r->cols || (size_t)c >= r->ncols) return NULL;
  const deap__column *col = &r->cols[c];
  if (col->name[0]) return col->name;
  return col->role == DEAP_ROLE_NONE || col->role == DEAP_ROLE_SKIP ? NULL
                                                                     : deap__role_name(col->role);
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
                             .allow_nonrelaxing = 0,
                             .max_rows = DEAP_READ_MAX_ROWS};
}

static void sha256_hex(const unsigned char md[32], char hex[65]) {
  static const char digits[] = "0123456789abcdef";
  for (int i = 0; i < 32; ++i) {
    hex[2 * i] = digits[md[i] >> 4];
    hex[2 * i + 1] = digits[md[i] & 15];
  }
  hex[64] = '\0';
}


static int is_digit(char c) { return c >= '0' && c <= '9'; }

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

/* Options valid (geometry finite, >= 0). Returns 0 or DEAP_EINVAL. */
static int check_read_options(const char *label, const deap_read_options *opt, deap_error *err) {
  int rc = deap__check_options(label, opt->kind, opt->mode, err);
  if (rc) return rc;
  if (!(opt->gauge_length_m >= 0) || !isfinite(opt->gauge_length_m))
    return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "gauge length %g m: expected > 0 (or 0 = not given)", opt->gauge_length_m);
  if (!(opt->area_m2 >= 0) || !isfinite(opt->area_m2))
    return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "area %g m^2: expected > 0 (or 0 = not given)", opt->area_m2);
  if (!(opt->shunt_ohm >= 0) || !isfinite(opt->shunt_ohm))
    return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL,
                     "shunt resistance %g ohm: expected > 0 (or 0 = not given)", opt->shunt_ohm);
  return 0;
}

/* A reader with its own "C" locale, libcsv parser and SHA-256 context. */
static int reader_init(deap__reader *r, const char *label, const deap_read_options *opt,
                       deap_error *err) {
  memset(r, 0, sizeof *r);
  r->path = label;
  r->opt = opt;
  r->err = err;
  r->col_time = r->col_def = r->col_load = -1;
  r->state = DEAP_LINE_HEADER;
  r->peak_def = -INFINITY;
  r->c_locale = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
  if (r->c_locale == (locale_t)0) return DEAP_FAIL(err, DEAP_ENOMEM, "newlocale failed");
  if (csv_init(&r->csv, CSV_STRICT | CSV_STRICT_FINI) != 0) {
    freelocale(r->c_locale);
    return DEAP_FAIL(err, DEAP_ENOMEM, "csv_init failed");
  }
  r->sha = EVP_MD_CTX_new();
  if (!r->sha || !EVP_DigestInit_ex(r->sha, EVP_sha256(), NULL)) {
    EVP_MD_CTX_free(r->sha);
    csv_free(&r->csv);
    freelocale(r->c_locale);
    return DEAP_FAIL(err, DEAP_ENOMEM, "SHA-256 context");
  }
  return 0;
}

static void reader_free(deap__reader *r) {
  EVP_MD_CTX_free(r->sha);
  csv_free(&r->csv);
  freelocale(r->c_locale);
  free(r->row.text);
  free(r->row.off);
  free(r->row.flen);
  free(r->cols);
  free(r->time);
  free(r->stretch);
  free(r->stress);
  free(r->line);
}

/* The note of a peak (tensile) or hold (relaxation) stretch level away from the one the file
 * name states (e.g. "2d5" for 2.5); both readers add it. */
static void name_note(char *notes, size_t n, const char *label, deap_test_kind kind, double level) {
  const double named = stretch_from_name(label, kind);
  if (named > 0 && isfinite(level) && fabs(level - named) > DEAP_NAME_PEAK_TOL * named)
    deap__note_add(notes, n, "%s stretch %.4g (file name suggests %.4g)",
                   kind == DEAP_TEST_RELAXATION ? "hold" : "peak", level, named);
}

/* After the last byte: the record from the rows read, checked, with its digest and notes. */
static int make_record(deap__reader *r, const deap_read_options *opt, deap_record **out) {
  const char *label = r->path;
  deap_error *err = r->err;
  int rc = deap__finish(r);
  deap_record *rec = NULL;
  if (!rc) {
    rec = calloc(1, sizeof *rec);
    if (!rec || !(rec->path = strdup(label))) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  if (!rc) {
    rec->kind = opt->kind;
    rec->mode = opt->mode;
    rec->n = r->n;
    rec->line = r->line, r->line = NULL;
    rec->stress = r->stress, r->stress = NULL;
    if (r->col_time >= 0) rec->time = r->time, r->time = NULL;
    if (r->col_def >= 0) rec->stretch = r->stretch, r->stretch = NULL;
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned mdlen = 0;
    if (!EVP_DigestFinal_ex(r->sha, md, &mdlen) || mdlen != 32)
      rc = DEAP_FAIL(err, DEAP_ENOMEM, "SHA-256 failed");
    else
      sha256_hex(md, rec->sha256);
  }
  if (!rc) {
    deap__check_ctx c;
    deap__reader_ctx(r, &c);
    c.rows_checked = 1;
    rc = deap__check_record(rec, &c, opt->allow_compression, opt->allow_nonrelaxing, err);
  }
  if (!rc) {
    name_note(r->notes, sizeof r->notes, label, opt->kind,
              opt->kind == DEAP_TEST_RELAXATION && rec->stretch ? rec->stretch[rec->n - 1]
                                                                : rec->peak_stretch);
    memcpy(rec->notes, r->notes, sizeof rec->notes);
  }
  if (rc) {
    deap_record_free(rec);
    rec = NULL;
  }
  *out = rec;
  return rc;
}

int deap__record_parse_buffer(const char *label, const unsigned char *buf, size_t len,
                              const deap_read_options *opt_in, deap_record **out,
                              deap_error *err) {
  if (err) deap_error_clear(err);
  if (!out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_record_read: out is NULL");
  *out = NULL;
  if (!label) label = "";
  if (!buf && len) return deap__fail(err, DEAP_EINVAL, label, 0, 0, NULL, "buffer is NULL");
  deap_read_options opt = opt_in ? *opt_in : deap_read_default_options();
  int rc = check_read_options(label, &opt, err);
  if (rc) return rc;
  deap__reader r;
  rc = reader_init(&r, label, &opt, err);
  if (rc) return rc;
  size_t used = 0;
  if (len && !EVP_DigestUpdate(r.sha, buf, len)) rc = DEAP_FAIL(err, DEAP_ENOMEM, "SHA-256");
  if (!rc) rc = deap__feed(&r, buf, len, 1, &used);
  if (!rc) rc = make_record(&r, &opt, out);
  reader_free(&r);
  return rc;
}

static int io_error(deap_error *err, const char *path, const char *what, int errnum) {
  char buf[128];
  const char *msg = strerror_r(errnum, buf, sizeof buf); /* GNU: returns the text */
  return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "%s: %s", what, msg);
}

/* A chunk at least this long is hashed by a second thread while this one parses it. */
#define DEAP_HASH_THREAD_MIN (256u << 10)

/* One chunk's SHA-256 update. */
typedef struct hash_job {
  struct evp_md_ctx_st *sha;
  const unsigned char *bytes;
  size_t n;
  int ok;
} hash_job;

static void *hash_chunk(void *arg) {
  hash_job *job = arg;
  job->ok = EVP_DigestUpdate(job->sha, job->bytes, job->n) == 1;
  return NULL;
}

/* The file in chunks through one buffer: memory is the buffer plus the rows kept. A chunk's
 * incomplete last line moves to the front of the buffer and the next read appends to it. The
 * digest of a large chunk is computed on a second thread while the chunk is parsed (both only
 * read it; the thread is joined before the buffer changes): SHA-256 costs about a third of the
 * parse, and this way it costs no wall time on a machine with a second core. */
static int stream_file(deap__reader *r, FILE *f) {
  const size_t cap = 2 * DEAP_MAX_LINE_BYTES + 2;
  unsigned char *buf = malloc(cap);
  if (!buf) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory reading %s", r->path);
  size_t have = 0;
  int rc = 0, eof = 0;
  while (!rc && !eof) {
    size_t got = fread(buf + have, 1, cap - have, f);
    if (got < cap - have) {
      if (ferror(f)) {
        rc = io_error(r->err, r->path, "read error", errno);
        break;
      }
      eof = 1;
    }
    hash_job job = {.sha = r->sha, .bytes = buf + have, .n = got, .ok = 1};
    pthread_t hasher;
    const int threaded =
        got >= DEAP_HASH_THREAD_MIN && pthread_create(&hasher, NULL, hash_chunk, &job) == 0;
    if (!threaded && got) hash_chunk(&job);
    have += got;
    size_t used = 0;
    rc = deap__feed(r, buf, have, eof, &used);
    if (threaded) pthread_join(hasher, NULL);
    if (!rc && !job.ok) rc = DEAP_FAIL(r->err, DEAP_ENOMEM, "SHA-256 failed");
    memmove(buf, buf + used, have - used);
    have -= used;
  }
  free(buf);
  return rc;
}

int deap_record_read(const char *path, const deap_read_options *opt_in, deap_record **out,
                     deap_error *err) {
  if (err) deap_error_clear(err);
  if (out) *out = NULL;
  if (!path || !out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_record_read: NULL argument");
  deap_read_options opt = opt_in ? *opt_in : deap_read_default_options();
  int rc = check_read_options(path, &opt, err);
  if (rc) return rc;
  FILE *f = fopen(path, "rb");
  if (!f) return io_error(err, path, "cannot open for reading", errno);
  deap__reader r;
  rc = reader_init(&r, path, &opt, err);
  if (!rc) {
    rc = stream_file(&r, f);
    if (!rc) rc = make_record(&r, &opt, out);
    reader_free(&r);
  }
  fclose(f);
  return rc;
}

int deap_record_stream(const char *path, const deap_read_options *opt_in, deap_row_fn fn,
                       void *user, deap_stream_summary *summary, deap_error *err) {
  if (err) deap_error_clear(err);
  if (summary) memset(summary, 0, sizeof *summary);
  if (!path || !fn) return DEAP_FAIL(err, DEAP_EINVAL, "deap_record_stream: NULL argument");
  deap_read_options opt = opt_in ? *opt_in : deap_read_default_options();
  int rc = check_read_options(path, &opt, err);
  if (rc) return rc;
  if (opt.kind != DEAP_TEST_TENSILE)
    return deap__fail(err, DEAP_EINVAL, path, 0, 0, NULL,
                     "deap_record_stream reads tensile tests only (the hold checks of a "
                     "relaxation test need the whole record: deap_record_read)");
  FILE *f = fopen(path, "rb");
  if (!f) return io_error(err, path, "cannot open for reading", errno);
  deap__reader r;
  rc = reader_init(&r, path, &opt, err);
  if (rc) {
    fclose(f);
    return rc;
  }
  r.row_fn = fn;
  r.row_user = user;
  rc = stream_file(&r, f);
  fclose(f);
  if (!rc) rc = deap__finish(&r);
  deap__check_ctx c;
  deap__reader_ctx(&r, &c);
  if (!rc) rc = deap__check_count(&c, r.n, r.prev_line, err);
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned mdlen = 0;
  if (!rc && (!EVP_DigestFinal_ex(r.sha, md, &mdlen) || mdlen != 32))
    rc = DEAP_FAIL(err, DEAP_ENOMEM, "SHA-256 failed");
  if (!rc && summary) {
    sha256_hex(md, summary->sha256);
    summary->n = r.n;
    summary->peak_stretch = r.peak_def;
    summary->peak_index = r.peak_index;
    summary->peak_line = r.peak_line;
    summary->has_time = r.col_time >= 0;
    name_note(r.notes, sizeof r.notes, path, opt.kind, r.peak_def);
    memcpy(summary->notes, r.notes, sizeof summary->notes);
  }
  reader_free(&r);
  return rc;
}

int deap_record_from_arrays(const char *path, deap_test_kind kind, deap_mode mode, size_t n,
                            const double *time, const double *stretch, const double *stress,
                            deap_record **out, deap_error *err) {
  if (err) deap_error_clear(err);
  if (!out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_record_from_arrays: out is NULL");
  *out = NULL;
  if (!path) path = "";
  int rc = deap__check_options(path, kind, mode, err);
  if (rc) return rc;
  if (!stress)
    return deap__fail(err, DEAP_EINVAL, path, 0, 0, NULL, "no stress array");
  if (kind == DEAP_TEST_TENSILE && !stretch)
    return deap__fail(err, DEAP_EINVAL, path, 0, 0, NULL, "a tensile test needs a stretch array");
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
  deap__check_ctx c = {.path = path,
                 .unit_word = "row",
                 .header_line = 0,
                 .col_time = 0,
                 .col_def = 0,
                 .col_load = 0,
                 .name_time = "time",
                 .name_def = "stretch",
                 .name_load = "stress"};
  rc = deap__check_record(rec, &c, 0, 0, err);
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
  if (!ok) return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "SHA-256 failed");
  sha256_hex(md, hex);
  return 0;
}
