/* Reading a DMA frequency-sweep file: the CSV conventions of the test-file reader (BOM, CRLF,
 * quotes, '#' comments, delimiters, a units row, its number parser and pressure units) with the
 * DMA columns (frequency, storage, loss or tan delta, temperature, set). */
#define _GNU_SOURCE /* newlocale (POSIX 2008) */
#include "deapfit/dma.h"
#include "deapfit/record.h"
#include "record_internal.h"
#include "dma_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* A DMA file is small (a sweep is hundreds of rows): read whole, at most this many bytes. */
#define DMA_MAX_BYTES  ((size_t)64 << 20)
#define DMA_MAX_FIELDS 32

typedef enum dma_role {
  DMA_NONE = 0,
  DMA_FREQ,
  DMA_STORAGE,
  DMA_LOSS,
  DMA_TAN,
  DMA_TEMP,
  DMA_SET,
  DMA_NROLES
} dma_role;

static const char *const role_label[DMA_NROLES] = {
    "", "frequency", "storage modulus", "loss modulus", "tan delta", "temperature", "set"};

/* Header names (compared case-insensitively, spaces and '_' equal); shear names set *shear. */
static const struct {
  const char *name;
  dma_role role;
  int shear;
} names[] = {
    {"f", DMA_FREQ, 0},
    {"freq", DMA_FREQ, 0},
    {"frequency", DMA_FREQ, 0},
    {"omega", DMA_FREQ, 0},
    {"angular frequency", DMA_FREQ, 0},
    {"e stor", DMA_STORAGE, 0},
    {"e'", DMA_STORAGE, 0},
    {"storage modulus", DMA_STORAGE, 0},
    {"e storage", DMA_STORAGE, 0},
    {"storage", DMA_STORAGE, 0},
    {"g stor", DMA_STORAGE, 1},
    {"g'", DMA_STORAGE, 1},
    {"g storage", DMA_STORAGE, 1},
    {"shear storage modulus", DMA_STORAGE, 1},
    {"e loss", DMA_LOSS, 0},
    {"e''", DMA_LOSS, 0},
    {"loss modulus", DMA_LOSS, 0},
    {"loss", DMA_LOSS, 0},
    {"g loss", DMA_LOSS, 1},
    {"g''", DMA_LOSS, 1},
    {"shear loss modulus", DMA_LOSS, 1},
    {"tan delta", DMA_TAN, 0},
    {"tan del", DMA_TAN, 0},
    {"tand", DMA_TAN, 0},
    {"tan(delta)", DMA_TAN, 0},
    {"loss factor", DMA_TAN, 0},
    {"tan \xce\xb4", DMA_TAN, 0},
    {"t", DMA_TEMP, 0},
    {"temp", DMA_TEMP, 0},
    {"temperature", DMA_TEMP, 0},
    {"set", DMA_SET, 0},
    {"set no", DMA_SET, 0},
    {"id", DMA_SET, 0},
};

typedef struct dma_col {
  dma_role role;
  char name[64];
  char unit[32];
  int has_unit;
  double mul, add; /* SI = value * mul + add (frequency: Hz; temperature: degC) */
} dma_col;

typedef struct dma_reader {
  const char *path;
  deap_error *err;
  locale_t loc;
  char delim;
  int decimal_comma;
  size_t ncols;
  dma_col cols[DMA_MAX_FIELDS];
  long col[DMA_NROLES]; /* 0-based column per role, -1 if absent */
  const char *field[DMA_MAX_FIELDS];
  size_t flen[DMA_MAX_FIELDS];
  size_t nf;
  deap_dma_sweep *s;
  size_t cap;
  double *set_value;
} dma_reader;

static void lower_name(const char *in, char *out, size_t n) {
  size_t w = 0;
  int space = 0;
  for (; *in && w + 1 < n; ++in) {
    unsigned char c = (unsigned char)*in;
    if (c == ' ' || c == '_' || c == '\t') {
      space = w > 0;
      continue;
    }
    if (space && w + 2 < n) out[w++] = ' ';
    space = 0;
    out[w++] = (char)(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  }
  out[w] = '\0';
}

static dma_role role_of(const char *name, int *shear) {
  char low[64];
  lower_name(name, low, sizeof low);
  for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i)
    if (!strcmp(low, names[i].name)) {
      *shear = names[i].shear;
      return names[i].role;
    }
  return DMA_NONE;
}

/* Split line[0..len) at the delimiter; quoted fields lose their quotes; fields are trimmed. */
static int split(dma_reader *r, char *line, size_t len, long lineno) {
  r->nf = 0;
  size_t i = 0;
  for (;;) {
    while (i < len && (line[i] == ' ' || (line[i] == '\t' && r->delim != '\t'))) ++i;
    size_t start = i, end;
    if (i < len && line[i] == '"') {
      start = ++i;
      while (i < len && line[i] != '"') ++i;
      if (i == len)
        return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, (long)r->nf + 1, NULL,
                          "unterminated quoted field: expected a closing '\"'");
      end = i++;
      while (i < len && line[i] != r->delim) {
        if (line[i] != ' ' && line[i] != '\t')
          return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, (long)r->nf + 1, NULL,
                            "misplaced quote: a field must be either entirely quoted or "
                            "contain no quote");
        ++i;
      }
    } else {
      while (i < len && line[i] != r->delim) ++i;
      end = i;
      while (end > start && (line[end - 1] == ' ' || line[end - 1] == '\t')) --end;
    }
    if (r->nf == DMA_MAX_FIELDS)
      return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, DMA_MAX_FIELDS + 1, NULL,
                        "more than %d fields", DMA_MAX_FIELDS);
    line[end] = '\0';
    r->field[r->nf] = line + start;
    r->flen[r->nf++] = end - start;
    if (i >= len) break;
    ++i; /* the delimiter */
  }
  return 0;
}

/* The unit of column c from text: frequency Hz/kHz/rad/s, temperature C/K, moduli any pressure
 * unit, tan delta and set dimensionless. */
static int set_unit(dma_reader *r, size_t c, const char *text, long lineno) {
  dma_col *col = &r->cols[c];
  const char *u = text;
  while (*u == ' ') ++u;
  col->mul = 1, col->add = 0, col->has_unit = 1;
  deap__strlcpy(col->unit, u, sizeof col->unit);
  const char *want = NULL;
  switch (col->role) {
  case DMA_FREQ:
    if (!strcmp(u, "Hz") || !strcmp(u, "hz") || !strcmp(u, "1/s")) return 0;
    if (!strcmp(u, "kHz")) return col->mul = 1e3, 0;
    if (!strcmp(u, "rad/s")) return col->mul = 1 / (2 * M_PI), 0;
    want = "Hz, kHz, rad/s";
    break;
  case DMA_TEMP:
    if (!strcmp(u, "C") || !strcmp(u, "degC") ||
        !strcmp(u, "\xc2\xb0"
                   "C"))
      return 0;
    if (!strcmp(u, "K")) return col->add = -DEAP_ZERO_CELSIUS_K, 0;
    want = "C, degC, K";
    break;
  case DMA_STORAGE:
  case DMA_LOSS: {
    const deap_unit *pu = deap__unit_find(u);
    if (pu && pu->dim == DEAP_DIM_PRESSURE) return col->mul = pu->mul / pu->div, 0;
    want = deap__role_units_hint(DEAP_ROLE_STRESS);
    break;
  }
  case DMA_TAN:
  case DMA_SET:
  case DMA_NONE:
  case DMA_NROLES:
    if (!*u || !strcmp(u, "-") || !strcmp(u, "1") || col->role == DMA_NONE) return 0;
    want = "- (dimensionless)";
    break;
  }
  return deap__fail(r->err, DEAP_EUNITS, r->path, lineno, (long)c + 1, col->name,
                    "unknown unit '%s' for the %s column: expected %s", u, role_label[col->role],
                    want);
}

static int header(dma_reader *r, long lineno) {
  int shear_any = -1;
  r->ncols = r->nf;
  for (int k = 0; k < DMA_NROLES; ++k) r->col[k] = -1;
  for (size_t c = 0; c < r->nf; ++c) {
    dma_col *col = &r->cols[c];
    char unit[32];
    memset(col, 0, sizeof *col);
    col->mul = 1;
    col->has_unit =
        deap__split_name_unit(r->field[c], col->name, sizeof col->name, unit, sizeof unit);
    int shear = 0;
    col->role = role_of(col->name, &shear);
    if (col->role == DMA_NONE) continue;
    if (r->col[col->role] >= 0)
      return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, (long)c + 1, col->name,
                        "a second %s column (the first is column %ld)", role_label[col->role],
                        r->col[col->role] + 1);
    r->col[col->role] = (long)c;
    if (col->role == DMA_STORAGE || col->role == DMA_LOSS) {
      if (shear_any >= 0 && shear_any != shear)
        return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, (long)c + 1, col->name,
                          "tensile (E) and shear (G) moduli mixed in one file");
      shear_any = shear;
    }
    char low[64];
    lower_name(col->name, low, sizeof low);
    if (!strcmp(low, "omega") || !strcmp(low, "angular frequency"))
      col->mul = 1 / (2 * M_PI); /* rad/s unless a unit says otherwise */
    if (col->has_unit) {
      int rc = set_unit(r, c, unit, lineno);
      if (rc) return rc;
    }
  }
  r->s->shear = shear_any > 0;
  static const dma_role need[] = {DMA_FREQ, DMA_TEMP};
  for (size_t k = 0; k < 2; ++k)
    if (r->col[need[k]] < 0)
      return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                        "no %s column: expected a header naming it (e.g. f, T)",
                        role_label[need[k]]);
  int moduli = (r->col[DMA_STORAGE] >= 0) + (r->col[DMA_LOSS] >= 0) + (r->col[DMA_TAN] >= 0);
  if (moduli < 2)
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                      "expected storage and loss moduli (E_stor, E_loss or G', G''), or one of "
                      "them with tan delta");
  return 0;
}

static int first_is_number(const dma_reader *r) {
  double v;
  return r->nf > 0 &&
         deap__parse_number(r->field[0], r->flen[0], r->decimal_comma, r->loc, &v) == DEAP_NUM_OK;
}

static int units_row(dma_reader *r, long lineno) {
  for (size_t c = 0; c < r->nf && c < r->ncols; ++c) {
    if (r->cols[c].role == DMA_NONE) continue;
    if (r->cols[c].has_unit && r->flen[c] == 0) continue;
    int rc = set_unit(r, c, r->field[c], lineno);
    if (rc) return rc;
  }
  deap__note_add(r->s->notes, sizeof r->s->notes, "units row on line %ld used", lineno);
  return 0;
}

static int missing_units(dma_reader *r, long lineno) {
  for (int k = DMA_STORAGE; k <= DMA_LOSS; ++k) {
    long c = r->col[k];
    if (c >= 0 && !r->cols[c].has_unit)
      return deap__fail(r->err, DEAP_EUNITS, r->path, lineno, c + 1, r->cols[c].name,
                        "the %s column has no unit: give one in brackets (E_stor [MPa]) or in a "
                        "units row under the header (%s)",
                        role_label[k], deap__role_units_hint(DEAP_ROLE_STRESS));
  }
  if (!r->cols[r->col[DMA_FREQ]].has_unit)
    deap__note_add(r->s->notes, sizeof r->s->notes, "frequency without a unit read as %s",
                   r->cols[r->col[DMA_FREQ]].mul == 1 ? "Hz" : "rad/s");
  if (!r->cols[r->col[DMA_TEMP]].has_unit)
    deap__note_add(r->s->notes, sizeof r->s->notes, "temperature without a unit read as degC");
  return 0;
}

static int grow(dma_reader *r) {
  if (r->s->n < r->cap) return 0;
  size_t nc = r->cap ? 2 * r->cap : 256;
  deap_dma_sweep *s = r->s;
  double **arrays[] = {&s->frequency_hz, &s->storage_pa, &s->loss_pa, &s->temperature_c,
                       &r->set_value};
  for (size_t k = 0; k < sizeof arrays / sizeof arrays[0]; ++k) {
    double *a = realloc(*arrays[k], nc * sizeof *a);
    if (!a) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
    *arrays[k] = a;
  }
  long *l = realloc(s->line, nc * sizeof *l);
  if (!l) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory for %zu rows", nc);
  s->line = l;
  r->cap = nc;
  return 0;
}

/* One data row: every role column a finite number in range. */
static int data_row(dma_reader *r, long lineno) {
  double v[DMA_NROLES] = {0};
  for (int k = DMA_FREQ; k < DMA_NROLES; ++k) {
    long c = r->col[k];
    if (c < 0) continue;
    const dma_col *col = &r->cols[c];
    if ((size_t)c >= r->nf)
      return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, c + 1, col->name,
                        "missing field: the row has %zu fields, the header %zu", r->nf, r->ncols);
    int st = deap__parse_number(r->field[c], r->flen[c], r->decimal_comma, r->loc, &v[k]);
    if (st != DEAP_NUM_OK)
      return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, c + 1, col->name,
                        "'%s' is not a finite number (the %s)", r->field[c], role_label[k]);
    v[k] = v[k] * col->mul + col->add;
    const char *bad = NULL;
    if ((k == DMA_FREQ || k == DMA_STORAGE || k == DMA_LOSS || k == DMA_TAN) && !(v[k] > 0))
      bad = "must be > 0";
    else if (k == DMA_TEMP && !(v[k] > -DEAP_ZERO_CELSIUS_K)) bad = "must be above absolute zero";
    if (bad)
      return deap__fail(r->err, DEAP_EDATA, r->path, lineno, c + 1, col->name, "the %s %g %s",
                        role_label[k], v[k], bad);
  }
  int rc = grow(r);
  if (rc) return rc;
  deap_dma_sweep *s = r->s;
  size_t i = s->n++;
  s->frequency_hz[i] = v[DMA_FREQ];
  s->temperature_c[i] = v[DMA_TEMP];
  s->storage_pa[i] = r->col[DMA_STORAGE] >= 0 ? v[DMA_STORAGE] : v[DMA_LOSS] / v[DMA_TAN];
  s->loss_pa[i] = r->col[DMA_LOSS] >= 0 ? v[DMA_LOSS] : v[DMA_STORAGE] * v[DMA_TAN];
  r->set_value[i] = v[DMA_SET];
  s->line[i] = lineno;
  return 0;
}

/* Groups: a new one where the set changes (set column) or the temperature leaves the run's
 * first by more than 1 K. Each needs 4 rows. */
static int group_rows(dma_reader *r) {
  deap_dma_sweep *s = r->s;
  const int by_set = r->col[DMA_SET] >= 0;
  s->n_groups = 0;
  for (size_t i = 0; i < s->n; ++i) {
    size_t g = s->n_groups;
    int fresh =
        i == 0 ||
        (by_set ? r->set_value[i] != r->set_value[i - 1]
                : fabs(s->temperature_c[i] - s->temperature_c[s->group_start[g - 1]]) > 1.0);
    if (!fresh) continue;
    if (g == DEAP_DMA_MAX_TEMPS)
      return deap__fail(r->err, DEAP_EDATA, r->path, s->line[i], r->col[DMA_TEMP] + 1,
                        r->cols[r->col[DMA_TEMP]].name, "more than %d temperatures",
                        DEAP_DMA_MAX_TEMPS);
    s->group_start[s->n_groups++] = i;
  }
  s->group_start[s->n_groups] = s->n;
  for (size_t g = 0; g < s->n_groups; ++g) {
    size_t a = s->group_start[g], b = s->group_start[g + 1];
    if (b - a < 4)
      return deap__fail(r->err, DEAP_EDATA, r->path, s->line[a], r->col[DMA_FREQ] + 1,
                        r->cols[r->col[DMA_FREQ]].name,
                        "the temperature starting here has %zu frequencies: at least 4 needed",
                        b - a);
    double sum = 0;
    for (size_t i = a; i < b; ++i) sum += s->temperature_c[i];
    s->group_temperature_c[g] = sum / (double)(b - a);
    for (size_t i = a; i < b; ++i)
      if (fabs(s->temperature_c[i] - s->group_temperature_c[g]) > 2.0)
        return deap__fail(r->err, DEAP_EDATA, r->path, s->line[i], r->col[DMA_TEMP] + 1,
                          r->cols[r->col[DMA_TEMP]].name,
                          "temperature %g C is more than 2 K from its set's mean %g C",
                          s->temperature_c[i], s->group_temperature_c[g]);
  }
  return 0;
}

static int parse_lines(dma_reader *r, char *text, size_t len) {
  size_t pos = 0;
  if (len >= 3 && !memcmp(text, "\xef\xbb\xbf", 3)) pos = 3;
  long lineno = 0;
  int state = 0; /* 0 header, 1 units row or data, 2 data */
  while (pos < len) {
    char *line = text + pos;
    char *nl = memchr(line, '\n', len - pos);
    size_t ll = nl ? (size_t)(nl - line) : len - pos;
    pos += ll + (nl ? 1 : 0);
    ++lineno;
    if (ll > 0 && line[ll - 1] == '\r') --ll;
    size_t k = 0;
    while (k < ll && (line[k] == ' ' || line[k] == '\t')) ++k;
    if (k == ll || line[k] == '#') continue;
    if (memchr(line, '\0', ll))
      return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                        "a NUL byte: not a text file");
    if (state == 0) {
      r->delim = memchr(line, ';', ll) ? ';' : memchr(line, '\t', ll) ? '\t' : ',';
      r->decimal_comma = r->delim == ';';
    }
    int rc = split(r, line, ll, lineno);
    if (!rc && state == 0) rc = header(r, lineno), state = 1;
    else if (!rc && state == 1 && !first_is_number(r)) rc = units_row(r, lineno), state = 2;
    else if (!rc) {
      if (state == 1) rc = missing_units(r, lineno);
      state = 2;
      if (!rc) rc = data_row(r, lineno);
    }
    if (rc) return rc;
  }
  if (state == 0)
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL, "no header: empty file");
  if (r->s->n == 0) return deap__fail(r->err, DEAP_EDATA, r->path, lineno, 0, NULL, "no data rows");
  return group_rows(r);
}

int deap__dma_parse_buffer(const char *label, const unsigned char *buf, size_t len,
                           deap_dma_sweep **out, deap_error *err) {
  if (out) *out = NULL;
  if (!label || !out || (!buf && len))
    return DEAP_FAIL(err, DEAP_EINVAL, "deap_dma_read: NULL argument");
  deap_error_clear(err);
  char *text = malloc(len + 1); /* the fields are cut in place */
  dma_reader r = {.path = label, .err = err};
  r.s = calloc(1, sizeof *r.s);
  r.loc = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
  int rc = 0;
  if (!text || !r.s || r.loc == (locale_t)0) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (!rc) {
    if (len) memcpy(text, buf, len);
    text[len] = '\0';
    rc = parse_lines(&r, text, len);
  }
  if (!rc && !(r.s->path = strdup(label))) rc = DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (r.loc != (locale_t)0) freelocale(r.loc);
  free(r.set_value);
  free(text);
  if (rc) {
    deap_dma_sweep_free(r.s);
    return rc;
  }
  *out = r.s;
  return 0;
}

int deap_dma_read(const char *path, deap_dma_sweep **out, deap_error *err) {
  if (out) *out = NULL;
  if (!path || !out) return DEAP_FAIL(err, DEAP_EINVAL, "deap_dma_read: NULL argument");
  deap_error_clear(err);
  char *text = NULL;
  size_t len = 0;
  int rc = deap__read_capped(path, DMA_MAX_BYTES, "DMA file", &text, &len, err);
  if (rc) return rc;
  rc = deap__dma_parse_buffer(path, (const unsigned char *)text, len, out, err);
  free(text);
  if (!rc && (rc = deap_sha256_file(path, (*out)->sha256, err)) != 0) {
    deap_dma_sweep_free(*out);
    *out = NULL;
  }
  return rc;
}

void deap_dma_sweep_free(deap_dma_sweep *s) {
  if (!s) return;
  free(s->path);
  free(s->frequency_hz);
  free(s->storage_pa);
  free(s->loss_pa);
  free(s->temperature_c);
  free(s->line);
  free(s);
}
