/* Private: column roles, the unit table and a buffer entry point of the CSV test-file reader. */
#ifndef DEAP_RECORD_INTERNAL_H
#define DEAP_RECORD_INTERNAL_H

#ifndef _GNU_SOURCE
#define _GNU_SOURCE /* locale_t (POSIX 2008); each .c including this defines it first */
#endif
#include "deapfit/record.h"
#include "internal.h"

#include <csv.h>
#include <locale.h>
#include <stddef.h>

/* What a column holds. */
typedef enum deap_role {
  DEAP_ROLE_NONE = 0, /* unrecognised name: ignored unless its unit says what it is */
  DEAP_ROLE_SKIP,     /* explicitly ignored (columns override "skip") */
  DEAP_ROLE_TIME,
  DEAP_ROLE_STRETCH,
  DEAP_ROLE_STRAIN,
  DEAP_ROLE_DISPLACEMENT,
  DEAP_ROLE_STRESS,
  DEAP_ROLE_FORCE,
  DEAP_ROLE_TRUE_STRESS, /* true (Cauchy) stress: nominal = true / stretch (incompressible) */
  DEAP_ROLE_VOLTAGE,     /* trace: voltage across the active area */
  DEAP_ROLE_CURRENT,     /* trace: current into the film */
  DEAP_ROLE_SHUNT        /* trace: voltage across the shunt (current = it / shunt_ohm) */
} deap_role;

/* Physical dimension of a unit. */
typedef enum deap_dim {
  DEAP_DIM_TIME = 0,
  DEAP_DIM_LENGTH,
  DEAP_DIM_FORCE,
  DEAP_DIM_PRESSURE,
  DEAP_DIM_RATIO, /* dimensionless: fraction or percent */
  DEAP_DIM_VOLTAGE,
  DEAP_DIM_CURRENT
} deap_dim;

/* A unit: value_SI = value * mul / div (one of mul, div is 1, so each conversion is a single
 * correctly rounded operation and e.g. 250 ms is exactly 0.25 s). */
typedef struct deap_unit {
  const char *name;
  deap_dim dim;
  double mul;
  double div;
  int case_strict; /* first letter is a case-sensitive SI prefix (m milli / M mega) */
} deap_unit;

/* Role of a column from its header name (unit suffix already removed), English
 * case-insensitive or Chinese (UTF-8); DEAP_ROLE_NONE if not recognised. */
deap_role deap__role_from_name(const char *name);

/* Role from an override keyword (time|stretch|strain|displacement|stress|force|skip);
 * returns -1 if unknown. */
int deap__role_from_keyword(const char *word);

/* Lower-case role name, e.g. "displacement". */
const char *deap__role_name(deap_role role);

/* Dimension a role's values carry. */
deap_dim deap__role_dim(deap_role role);

/* Role implied by a unit when the header name is unreadable (mm -> displacement, N -> force,
 * Pa -> stress, s -> time, % -> strain); DEAP_ROLE_NONE for dimensionless '-' or '1'. */
deap_role deap__role_from_unit(const deap_unit *unit);

/* Unit by name, surrounding spaces ignored; NULL if unknown. The empty string is the
 * dimensionless fraction. The exact name first; else an ASCII case-insensitive match ("KPa",
 * "PA", "Psi", "MPA"), except that the case of a milli/mega prefix is never guessed: "mpa" or
 * "mPa" is not MPa, "MS" is not ms, "MN" is not mN (deap__unit_ambiguous says so). */
const deap_unit *deap__unit_find(const char *text);

/* 1 if text is unknown only because its m/M prefix has the other case (see above). */
int deap__unit_ambiguous(const char *text);

/* Comma-separated list of the units accepted for a role, for messages. */
const char *deap__role_units_hint(deap_role role);

/* Split "name [unit]" or "name (unit)": copies the trimmed name into name (size nn) and the
 * unit text into unit (size nu, "" if none); returns 1 if a bracketed unit was present. */
int deap__split_name_unit(const char *text, char *name, size_t nn, char *unit, size_t nu);

/* deap_record_read on bytes in memory (label names them in messages and rec->path; the
 * fuzz target uses this). The sha256 of rec is of buf. */
int deap__record_parse_buffer(const char *label, const unsigned char *buf, size_t len,
                             const deap_read_options *opt, deap_record **out, deap_error *err);

/* ---------------------------------------------------------------- shared by the reader's files
 * record.c (entry points, records), record_csv.c (the line-by-line CSV pass),
 * record_columns.c (header, units row, override: roles and units of the columns),
 * record_number.c (decimal numbers), record_check.c (checks on the values read). */

/* Largest strain read as a fraction (stretch 11): above it the values are taken for percent
 * written without the unit and refused (a fraction of 3 is a stretch of 4, plausible; 300 is
 * not). */
#define DEAP_STRAIN_FRACTION_MAX 10.0

/* Longest physical line the reader takes (a 256-column header is far shorter). */
#define DEAP_MAX_LINE_BYTES (1 << 20)

/* Outcome of deap__parse_number. */
enum { DEAP_NUM_OK = 0, DEAP_NUM_EMPTY, DEAP_NUM_TEXT, DEAP_NUM_NONFINITE, DEAP_NUM_RANGE };

/* A decimal number with optional sign, fraction and exponent, surrounded by optional spaces or
 * tabs; ',' is the decimal mark when decimal_comma. Hex, "inf", "nan" and thousands separators
 * are not numbers here. On DEAP_NUM_OK *out is the correctly rounded double (as strtod_l in
 * c_locale gives). */
int deap__parse_number(const char *s, size_t len, int decimal_comma, locale_t c_locale,
                       double *out);

/* The number at the start of s[0..avail) (no spaces skipped): the longest prefix of the form
 * above, its length in *used; the same value deap__parse_number gives for that prefix alone.
 * DEAP_NUM_TEXT when s does not start with a number. The reader's fast line path. */
int deap__parse_number_prefix(const char *s, size_t avail, int decimal_comma, locale_t c_locale,
                              double *out, size_t *used);

/* Append "; "-separated printf text to the NUL-terminated notes (size n); drops it if full. */
void deap__note_add(char *notes, size_t n, const char *fmt, ...) DEAP_PRINTF(3, 4);

/* The fields of one line as libcsv split them. */
typedef struct deap__rowbuf {
  char *text; /* fields, each NUL-terminated */
  size_t len, cap;
  size_t *off, *flen;
  size_t n, cap_f;
  int oom;
} deap__rowbuf;

/* Field i of a split line (NUL-terminated). */
static inline const char *deap__rb_get(const deap__rowbuf *rb, size_t i) {
  return rb->text + rb->off[i];
}

/* One column: its role and where its unit came from. */
typedef struct deap__column {
  deap_role role;
  const deap_unit *unit;
  char name[64];     /* header text as UTF-8 ("" when there is no readable header) */
  char hdr_unit[32]; /* unit in brackets in the header name */
  char row_unit[32]; /* unit from the units row */
  char ovr_unit[32]; /* unit from the columns override */
  int has_hdr_unit, has_row_unit, has_ovr_unit;
} deap__column;

/* Where the CSV pass is: what the next content line may be. */
typedef enum deap__line_state {
  DEAP_LINE_HEADER = 0,    /* first content line: a header, or data under a columns override */
  DEAP_LINE_UNITS_OR_DATA, /* the line after a header: a units row or the first data row */
  DEAP_LINE_DATA           /* data rows */
} deap__line_state;

/* record_check.c: where a record's values came from, for messages. */
typedef struct deap__check_ctx {
  const char *path;
  const char *unit_word; /* "line" (file) or "row" (arrays) */
  long header_line;
  long col_time, col_def, col_load; /* 1-based, 0 = n/a */
  const char *name_time, *name_def, *name_load;
  int rows_checked; /* deap__check_row already ran on every row (the file reader does it as
                       the rows arrive, while they are in cache) */
} deap__check_ctx;

/* State of one read. */
typedef struct deap__reader {
  const char *path;
  const deap_read_options *opt;
  deap_error *err;
  struct csv_parser csv;
  deap__rowbuf row;
  locale_t c_locale;
  unsigned char delim;
  int decimal_comma;
  size_t ncols;
  deap__column *cols;
  long col_time, col_def, col_load; /* 0-based column of each quantity, -1 if absent */
  long header_line, units_line;
  long first_line; /* first content line: where override errors point */
  int have_header;
  deap__line_state state;
  long lineno;       /* physical lines seen */
  size_t bytes_seen; /* bytes consumed by deap__feed */
  struct evp_md_ctx_st *sha; /* SHA-256 of the bytes read (OpenSSL EVP_MD_CTX) */
  double peak_def;           /* largest stretch so far (-inf before the first row) */
  long peak_line;            /* its line */
  size_t peak_index;         /* its row */
  deap_row_fn row_fn;        /* deap_record_stream: rows go here instead of the arrays */
  void *row_user;
  deap__check_ctx ctx;       /* for the per-row checks, set at the first data row */
  int have_ctx;
  double prev_time;          /* streaming: the previous row's time and line */
  long prev_line;
  size_t n, cap;
  double *time, *stretch, *stress;
  long *line;
  size_t comment_lines, empty_rows;
  char notes[sizeof((deap_record *)0)->notes];
} deap__reader;

/* Name of column c (0-based) for messages: header text, else its role, else NULL. */
const char *deap__col_label(const deap__reader *r, long c);

/* record_columns.c: the first content line (header, or data with a columns override); a
 * units row; roles and units decided once both have been seen. Return 0 or a status. */
int deap__header_row(deap__reader *r, long lineno);
int deap__is_units_row(const deap__reader *r);
void deap__units_row(deap__reader *r, long lineno);
int deap__finalize_columns(deap__reader *r);

/* record_csv.c: the complete lines of buf[0..len) into r's rows; *used = bytes consumed (an
 * incomplete last line is left for the next call unless final). Refuses a line longer than
 * DEAP_MAX_LINE_BYTES. Returns 0 or a status. */
int deap__feed(deap__reader *r, const unsigned char *buf, size_t len, int final, size_t *used);

/* record_csv.c: after the last deap__feed: refuses a file without content, adds notes. */
int deap__finish(deap__reader *r);


/* Check a record's values row by row with deap__check_row (finite, time increasing, stretch
 * positive; skipped if c->rows_checked), then the row count and the relaxation shape; set its
 * peak_stretch and peak_index. The first failing row is reported. Returns 0 or DEAP_EDATA. */
int deap__check_record(deap_record *rec, const deap__check_ctx *c, int allow_compression,
                       int allow_nonrelaxing, deap_error *err);

/* The check context of a file read by r (after its columns are known). */
void deap__reader_ctx(const deap__reader *r, deap__check_ctx *c);

/* At least DEAP_MIN_ROWS rows (n rows, the last on last_line). Returns 0 or DEAP_EDATA. */
int deap__check_count(const deap__check_ctx *c, size_t n, long last_line, deap_error *err);

/* The checks of deap__check_record on one row v (time, stretch, stress) as it arrives:
 * finite, time above t_prev of the row on prev_line (0 = first row), stretch positive and no
 * compression unless allowed. Same messages. Returns 0 or DEAP_EDATA. */
int deap__check_row(const deap__check_ctx *c, const double v[3], int has_time, int has_stretch,
                    double t_prev, long line, long prev_line, int allow_compression,
                    deap_test_kind kind, deap_error *err);

/* Kind and mode are valid values. Returns 0 or DEAP_EINVAL. */
int deap__check_options(const char *path, deap_test_kind kind, deap_mode mode, deap_error *err);

#endif
