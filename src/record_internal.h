/* Private: column roles, the unit table and a buffer entry point of the CSV test-file reader. */
#ifndef DEAP_RECORD_INTERNAL_H
#define DEAP_RECORD_INTERNAL_H

#include "deapfit/record.h"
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
  DEAP_ROLE_FORCE
} deap_role;

/* Physical dimension of a unit. */
typedef enum deap_dim {
  DEAP_DIM_TIME = 0,
  DEAP_DIM_LENGTH,
  DEAP_DIM_FORCE,
  DEAP_DIM_PRESSURE,
  DEAP_DIM_RATIO /* dimensionless: fraction or percent */
} deap_dim;

/* A unit: value_SI = value * mul / div (one of mul, div is 1, so each conversion is a single
 * correctly rounded operation and e.g. 250 ms is exactly 0.25 s). */
typedef struct deap_unit {
  const char *name;
  deap_dim dim;
  double mul;
  double div;
} deap_unit;

/* Role of a column from its header name (unit suffix already removed), English
 * case-insensitive or Chinese (UTF-8); DEAP_ROLE_NONE if not recognised. */
deap_role deap_role_from_name(const char *name);

/* Role from an override keyword (time|stretch|strain|displacement|stress|force|skip);
 * returns -1 if unknown. */
int deap_role_from_keyword(const char *word);

/* Lower-case role name, e.g. "displacement". */
const char *deap_role_name(deap_role role);

/* Dimension a role's values carry. */
deap_dim deap_role_dim(deap_role role);

/* Role implied by a unit when the header name is unreadable (mm -> displacement, N -> force,
 * Pa -> stress, s -> time, % -> strain); DEAP_ROLE_NONE for dimensionless '-' or '1'. */
deap_role deap_role_from_unit(const deap_unit *unit);

/* Unit by exact (case-sensitive: mPa is not MPa) name, surrounding spaces ignored; NULL if
 * unknown. The empty string is the dimensionless fraction. */
const deap_unit *deap_unit_find(const char *text);

/* Comma-separated list of the units accepted for a role, for messages. */
const char *deap_role_units_hint(deap_role role);

/* Split "name [unit]" or "name (unit)": copies the trimmed name into name (size nn) and the
 * unit text into unit (size nu, "" if none); returns 1 if a bracketed unit was present. */
int deap_split_name_unit(const char *text, char *name, size_t nn, char *unit, size_t nu);

/* deap_record_read on bytes in memory (label names them in messages and rec->path; the
 * fuzz target uses this). The sha256 of rec is of buf. */
int deap_record_parse_buffer(const char *label, const unsigned char *buf, size_t len,
                             const deap_read_options *opt, deap_record **out, deap_error *err);

#endif
