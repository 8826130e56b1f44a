/* Columns of a test file: the header, a units row or a columns override decide what each
 * column holds and in which unit. */
#define _GNU_SOURCE /* newlocale/strtod_l (POSIX 2008 + glibc), GNU strerror_r */
#include "record_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define DEAP_MAX_COLUMNS 256

/* Parse "role[unit],role[unit],..." into r->cols (ncols entries expected). */
static int parse_override(deap__reader *r, long lineno) {
  const char *spec = r->opt->columns;
  size_t count = 1;
  for (const char *p = spec; *p; ++p) count += *p == ',';
  if (count != r->ncols)
    return deap__fail(r->err, DEAP_EINVAL, r->path, lineno, 0, NULL,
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
    deap__column *c = &r->cols[i];
    c->has_ovr_unit = deap__split_name_unit(entry, role_word, sizeof role_word, c->ovr_unit,
                                           sizeof c->ovr_unit);
    int role = deap__role_from_keyword(role_word);
    if (role < 0)
      return deap__fail(r->err, DEAP_EINVAL, r->path, lineno, (long)i + 1, NULL,
                       "columns override entry %zu \"%s\": unknown role '%s' (expected time, "
                       "stretch, strain, displacement, stress, force, voltage, current, shunt "
                       "voltage or skip, with an optional [unit])",
                       i + 1, entry, role_word);
    c->role = (deap_role)role;
    p = end ? end + 1 : p + len;
  }
  return 0;
}

/* Is the current row a units row: every field empty, "(unit)", "[unit]" or a known unit, at
 * least one of them not a bare "1" (so a data row "1,," is not taken for units). */
int deap__is_units_row(const deap__reader *r) {
  int nonempty = 0;
  for (size_t i = 0; i < r->row.n; ++i) {
    const char *f = deap__rb_get(&r->row, i);
    size_t len = r->row.flen[i];
    double v;
    int num = deap__parse_number(f, len, r->decimal_comma, r->c_locale, &v);
    if (num == DEAP_NUM_EMPTY) continue;
    if (num == DEAP_NUM_OK) {
      if (strcmp(f, "1") != 0) return 0;
      continue;
    }
    char name[32], unit[32];
    int bracketed = deap__split_name_unit(f, name, sizeof name, unit, sizeof unit);
    if (bracketed && name[0] == '\0') { nonempty = 1; continue; }
    if (!bracketed && deap__unit_find(f)) { nonempty = 1; continue; }
    return 0;
  }
  return nonempty;
}

static int same_unit(const deap_unit *a, const deap_unit *b) {
  return a && b && a->dim == b->dim && a->mul == b->mul && a->div == b->div;
}

/* Name and unit of column i from its header text. Two known units in one name ("time [s]
 * (ms)", "stress [Pa] (kPa)") are refused unless they are the same unit. */
static int header_name(deap__reader *r, size_t i, long lineno) {
  deap__column *c = &r->cols[i];
  const char *text = deap__rb_get(&r->row, i);
  c->has_hdr_unit = deap__split_name_unit(text, c->name, sizeof c->name, c->hdr_unit,
                                          sizeof c->hdr_unit);
  char inner_name[sizeof c->name], inner_unit[sizeof c->hdr_unit];
  if (c->has_hdr_unit && deap__split_name_unit(c->name, inner_name, sizeof inner_name,
                                               inner_unit, sizeof inner_unit)) {
    const deap_unit *outer = deap__unit_find(c->hdr_unit), *inner = deap__unit_find(inner_unit);
    if (outer && inner && !same_unit(outer, inner))
      return deap__fail(r->err, DEAP_EUNITS, r->path, lineno, (long)i + 1, text,
                       "two units in one header, '%s' and '%s'; keep one", inner_unit,
                       c->hdr_unit);
    if (outer && inner) deap__strlcpy(c->name, inner_name, sizeof c->name);
  }
  if (!r->opt->columns) c->role = deap__role_from_name(c->name);
  /* the name as the user wrote it, unit included, for messages */
  deap__strlcpy(c->name, text, sizeof c->name);
  return 0;
}

int deap__header_row(deap__reader *r, long lineno) {
  r->ncols = r->row.n;
  r->first_line = lineno;
  if (r->ncols > DEAP_MAX_COLUMNS)
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 0, NULL,
                     "%zu columns; at most %d are supported", r->ncols, DEAP_MAX_COLUMNS);
  r->cols = calloc(r->ncols, sizeof *r->cols);
  if (!r->cols) return DEAP_FAIL(r->err, DEAP_ENOMEM, "out of memory");
  int all_numeric = 1;
  for (size_t i = 0; i < r->ncols; ++i) {
    double v;
    if (deap__parse_number(deap__rb_get(&r->row, i), r->row.flen[i], r->decimal_comma,
                           r->c_locale, &v) != DEAP_NUM_OK)
      all_numeric = 0;
  }
  r->have_header = !all_numeric;
  if (r->opt->columns) {
    int rc = parse_override(r, lineno);
    if (rc) return rc;
  } else if (all_numeric) {
    return deap__fail(r->err, DEAP_EPARSE, r->path, lineno, 1, NULL,
                     "expected a header row naming the columns (e.g. \"time [s],stretch,"
                     "stress [kPa]\"), found numbers; add a header or give a columns override");
  }
  if (r->have_header) {
    r->header_line = lineno;
    for (size_t i = 0; i < r->ncols; ++i) {
      int rc = header_name(r, i, lineno);
      if (rc) return rc;
    }
  }
  return 0;
}

void deap__units_row(deap__reader *r, long lineno) {
  r->units_line = lineno;
  for (size_t i = 0; i < r->ncols; ++i) {
    deap__column *c = &r->cols[i];
    const char *f = deap__rb_get(&r->row, i);
    char name[32];
    if (!deap__split_name_unit(f, name, sizeof name, c->row_unit, sizeof c->row_unit))
      deap__strlcpy(c->row_unit, f, sizeof c->row_unit);
    c->has_row_unit = r->row.flen[i] > 0;
  }
}

/* Where column c's unit text comes from (override, header, units row) into *text, *where. */
static int unit_source(deap__reader *r, deap__column *c, long col, const char **text,
                       long *where) {
  *text = NULL;
  *where = r->header_line;
  if (c->has_ovr_unit) *text = c->ovr_unit, *where = r->first_line;
  else if (c->has_hdr_unit) *text = c->hdr_unit;
  else if (c->has_row_unit) *text = c->row_unit, *where = r->units_line;
  if (!c->has_ovr_unit && c->has_hdr_unit && c->has_row_unit) {
    const deap_unit *a = deap__unit_find(c->hdr_unit), *b = deap__unit_find(c->row_unit);
    if (a && b && !same_unit(a, b))
      return deap__fail(r->err, DEAP_EUNITS, r->path, r->units_line, col,
                       c->name[0] ? c->name : NULL,
                       "inconsistent units: '%s' in the header on line %ld but '%s' in the "
                       "units row",
                       c->hdr_unit, r->header_line, c->row_unit);
  }
  return 0;
}

/* The unit of column c (role known) from text, or its default; 0 or a status. */
static int column_unit(deap__reader *r, deap__column *c, long col, const char *text,
                       long where, const deap_unit *u) {
  const char *label = c->name[0] ? c->name : NULL;
  if (text && !u && deap__unit_ambiguous(text))
    return deap__fail(r->err, DEAP_EUNITS, r->path, where, col, label,
                     "ambiguous unit '%s' for %s: the case of its first letter decides between "
                     "milli (m) and mega (M); write it exactly, one of %s",
                     text, deap__role_name(c->role), deap__role_units_hint(c->role));
  if (text && !u)
    return deap__fail(r->err, DEAP_EUNITS, r->path, where, col, label,
                     "unknown unit '%s' for %s; expected one of %s", text,
                     deap__role_name(c->role), deap__role_units_hint(c->role));
  if (!u || u->name[0] == '\0') {
    if (c->role == DEAP_ROLE_TIME) {
      u = deap__unit_find("s");
      deap__note_add(r->notes, sizeof r->notes, "no unit for time, seconds assumed");
    } else if (c->role == DEAP_ROLE_STRETCH || c->role == DEAP_ROLE_STRAIN) {
      u = deap__unit_find("");
    } else {
      return deap__fail(r->err, DEAP_EUNITS, r->path, r->header_line, col, label,
                       "no unit for %s; expected one of %s in brackets (e.g. '%s [%s]') or "
                       "a units row below the header",
                       deap__role_name(c->role), deap__role_units_hint(c->role),
                       deap__role_name(c->role),
                       c->role == DEAP_ROLE_DISPLACEMENT ? "mm"
                       : c->role == DEAP_ROLE_FORCE      ? "N"
                       : c->role == DEAP_ROLE_CURRENT    ? "uA"
                       : deap__role_dim(c->role) == DEAP_DIM_VOLTAGE ? "V"
                                                         : "kPa");
    }
  }
  if (u->dim != deap__role_dim(c->role))
    return deap__fail(r->err, DEAP_EUNITS, r->path, where, col, label,
                     "unit '%s' is not a unit of %s; expected one of %s", text,
                     deap__role_name(c->role), deap__role_units_hint(c->role));
  if (c->role == DEAP_ROLE_STRETCH && u->div != 1)
    return deap__fail(r->err, DEAP_EUNITS, r->path, where, col, label,
                     "stretch is a dimensionless ratio, not a percentage; name a column in "
                     "%% 'strain [%%]'");
  c->unit = u;
  return 0;
}

/* A trace's roles (time, voltage, current, shunt voltage) against a test's (time, stretch,
 * strain, displacement, stress, force): a column of the other kind is ignored. */
static int role_fits_kind(deap_role role, deap_test_kind kind) {
  int trace_role = role == DEAP_ROLE_VOLTAGE || role == DEAP_ROLE_CURRENT ||
                   role == DEAP_ROLE_SHUNT;
  return role == DEAP_ROLE_TIME || trace_role == (kind == DEAP_TEST_TRACE);
}

/* Column i as the time, deformation or load column (a trace: time, voltage, current); refuses
 * a second one of a kind. */
static int assign_slot(deap__reader *r, size_t i) {
  deap_role role = r->cols[i].role;
  int trace = r->opt->kind == DEAP_TEST_TRACE;
  long *slot = role == DEAP_ROLE_TIME ? &r->col_time
               : (role == DEAP_ROLE_STRESS || role == DEAP_ROLE_FORCE ||
                  role == DEAP_ROLE_TRUE_STRESS || role == DEAP_ROLE_CURRENT ||
                  role == DEAP_ROLE_SHUNT)
                   ? &r->col_load
                   : &r->col_def;
  if (*slot >= 0) {
    const char *what = slot == &r->col_time   ? "time"
                       : slot == &r->col_load ? (trace ? "current/shunt voltage" : "stress/force")
                       : trace                ? "voltage"
                                              : "stretch/strain/displacement";
    return deap__fail(r->err, DEAP_EPARSE, r->path, r->header_line, (long)i + 1,
                     r->cols[i].name[0] ? r->cols[i].name : NULL,
                     "two %s columns: %ld '%s' and %ld '%s'; keep one, e.g. with a columns "
                     "override using role 'skip'",
                     what, *slot + 1, deap__col_label(r, *slot), (long)i + 1,
                     deap__col_label(r, (long)i));
  }
  *slot = (long)i;
  return 0;
}

/* The columns a trace needs: time, voltage, and current or a shunt voltage with its resistor. */
static int check_trace_columns(deap__reader *r) {
  if (r->col_time < 0)
    return deap__fail(r->err, DEAP_EPARSE, r->path, r->header_line, 0, NULL,
                     "no time column in a trace; expected a column named e.g. 'time [s]'");
  if (r->col_def < 0)
    return deap__fail(r->err, DEAP_EPARSE, r->path, r->header_line, 0, NULL,
                     "no voltage column in a trace; expected a column named e.g. 'voltage [V]' "
                     "(the voltage across the active area)");
  if (r->col_load < 0)
    return deap__fail(r->err, DEAP_EPARSE, r->path, r->header_line, 0, NULL,
                     "no current column in a trace; expected a column named e.g. 'current "
                     "[uA]', or 'shunt voltage [mV]' with the shunt resistance");
  int shunt = r->cols[r->col_load].role == DEAP_ROLE_SHUNT;
  if (shunt && !(r->opt->shunt_ohm > 0))
    return deap__fail(r->err, DEAP_EINVAL, r->path, r->header_line, r->col_load + 1,
                     deap__col_label(r, r->col_load),
                     "a shunt voltage needs the shunt resistance to give the current I = V/R "
                     "(option shunt_ohm, --shunt OHM)");
  if (!shunt && r->opt->shunt_ohm > 0)
    return deap__fail(r->err, DEAP_EINVAL, r->path, r->header_line, r->col_load + 1,
                     deap__col_label(r, r->col_load),
                     "a shunt resistance was given but the column is a current; expected a "
                     "column named e.g. 'shunt voltage [mV]', or no shunt resistance");
  if (shunt)
    deap__note_add(r->notes, sizeof r->notes, "current = shunt voltage / %.6g ohm",
                   r->opt->shunt_ohm);
  return 0;
}

/* The columns the test needs are there, with the geometry their conversion needs. */
static int check_columns(deap__reader *r) {
  const deap_read_options *opt = r->opt;
  if (opt->kind == DEAP_TEST_TRACE) return check_trace_columns(r);
  if (r->col_load < 0)
    return deap__fail(r->err, DEAP_EPARSE, r->path, r->header_line, 0, NULL,
                     "no stress or force column; expected a column named e.g. 'stress [kPa]' "
                     "or 'force [N]' (or a columns override)");
  if (r->col_def < 0 && opt->kind == DEAP_TEST_TENSILE)
    return deap__fail(r->err, DEAP_EPARSE, r->path, r->header_line, 0, NULL,
                     "no stretch, strain or displacement column in a tensile test; expected a "
                     "column named e.g. 'stretch', 'strain [%%]' or 'displacement [mm]' (or a "
                     "columns override)");
  if (r->col_time < 0 && opt->kind == DEAP_TEST_RELAXATION)
    return deap__fail(r->err, DEAP_EDATA, r->path, r->header_line, 0, NULL,
                     "a relaxation test needs a time column; expected a column named e.g. "
                     "'time [s]' (or a columns override)");
  const deap__column *load = &r->cols[r->col_load];
  if (load->role == DEAP_ROLE_TRUE_STRESS) {
    if (r->col_def < 0)
      return deap__fail(r->err, DEAP_EDATA, r->path, r->header_line, r->col_load + 1,
                       deap__col_label(r, r->col_load),
                       "true (Cauchy) stress needs a stretch, strain or displacement column "
                       "to give nominal stress = true stress / stretch; give nominal stress");
    deap__note_add(r->notes, sizeof r->notes,
                   "column %ld '%s' is true stress: nominal stress = true stress / stretch "
                   "(incompressible)",
                   r->col_load + 1, load->name);
  }
  int need_gauge = r->col_def >= 0 && r->cols[r->col_def].role == DEAP_ROLE_DISPLACEMENT &&
                   !(opt->gauge_length_m > 0);
  int need_area = load->role == DEAP_ROLE_FORCE && !(opt->area_m2 > 0);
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
    return deap__fail(r->err, DEAP_EINVAL, r->path, r->header_line, col + 1,
                     deap__col_label(r, col), "%s", msg);
  }
  return 0;
}

/* Decide roles and units once the header (and a units row, if any) have been seen. */
int deap__finalize_columns(deap__reader *r) {
  long units_used = 0;
  r->col_time = r->col_def = r->col_load = -1;
  for (size_t i = 0; i < r->ncols; ++i) {
    deap__column *c = &r->cols[i];
    long col = (long)i + 1;
    if (c->role == DEAP_ROLE_SKIP) continue;
    if (c->role != DEAP_ROLE_NONE && !role_fits_kind(c->role, r->opt->kind)) {
      deap__note_add(r->notes, sizeof r->notes, "column %ld '%s' ignored", col, c->name);
      continue;
    }
    const char *text;
    long where;
    int rc = unit_source(r, c, col, &text, &where);
    if (rc) return rc;
    const deap_unit *u = text ? deap__unit_find(text) : NULL;
    if (c->role == DEAP_ROLE_NONE) {
      deap_role guess = deap__role_from_unit(u);
      if (guess == DEAP_ROLE_NONE) {
        deap__note_add(r->notes, sizeof r->notes, "column %ld '%s' ignored", col,
                       c->name[0] ? c->name : "?");
        continue;
      }
      if (!role_fits_kind(guess, r->opt->kind)) {
        deap__note_add(r->notes, sizeof r->notes, "column %ld '%s' ignored", col,
                       c->name[0] ? c->name : "?");
        continue;
      }
      c->role = guess;
      deap__note_add(r->notes, sizeof r->notes, "column %ld taken as %s from its unit '%s'",
                     col, deap__role_name(guess), text);
    }
    rc = column_unit(r, c, col, text, where, u);
    if (!rc) rc = assign_slot(r, i);
    if (rc) return rc;
    if (where == r->units_line && where > 0) units_used = r->units_line;
  }
  if (units_used)
    deap__note_add(r->notes, sizeof r->notes, "units row used (line %ld)", units_used);
  return check_columns(r);
}
