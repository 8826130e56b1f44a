/* Column roles and units of test files: the name tables the CSV reader matches headers with. */
#include "record_internal.h"
#include "internal.h"

#include <ctype.h>
#include <string.h>

/* Header names per role. English entries are compared case-insensitively after collapsing
 * spaces, '_' and '-' to one space; the Chinese ones are the Zhao machine export
 * (时间, 位移, 力 = time, displacement, force) plus stress/strain. */
static const struct {
  const char *name;
  deap_role role;
} role_names[] = {
    {"time", DEAP_ROLE_TIME},
    {"t", DEAP_ROLE_TIME},
    {"elapsed time", DEAP_ROLE_TIME},
    {"test time", DEAP_ROLE_TIME},
    {"\xe6\x97\xb6\xe9\x97\xb4", DEAP_ROLE_TIME}, /* 时间 */
    {"stretch", DEAP_ROLE_STRETCH},
    {"lambda", DEAP_ROLE_STRETCH},
    {"\xce\xbb", DEAP_ROLE_STRETCH}, /* λ */
    {"stretch ratio", DEAP_ROLE_STRETCH},
    {"strain", DEAP_ROLE_STRAIN},
    {"engineering strain", DEAP_ROLE_STRAIN},
    {"nominal strain", DEAP_ROLE_STRAIN},
    {"epsilon", DEAP_ROLE_STRAIN},
    {"\xce\xb5", DEAP_ROLE_STRAIN},             /* ε */
    {"\xe5\xba\x94\xe5\x8f\x98", DEAP_ROLE_STRAIN}, /* 应变 */
    {"displacement", DEAP_ROLE_DISPLACEMENT},
    {"crosshead displacement", DEAP_ROLE_DISPLACEMENT},
    {"extension", DEAP_ROLE_DISPLACEMENT},
    {"elongation", DEAP_ROLE_DISPLACEMENT},
    {"\xe4\xbd\x8d\xe7\xa7\xbb", DEAP_ROLE_DISPLACEMENT}, /* 位移 */
    {"stress", DEAP_ROLE_STRESS},
    {"nominal stress", DEAP_ROLE_STRESS},
    {"engineering stress", DEAP_ROLE_STRESS},
    {"\xe5\xba\x94\xe5\x8a\x9b", DEAP_ROLE_STRESS}, /* 应力 */
    {"true stress", DEAP_ROLE_TRUE_STRESS},
    {"cauchy stress", DEAP_ROLE_TRUE_STRESS},
    {"force", DEAP_ROLE_FORCE},
    {"load", DEAP_ROLE_FORCE},
    {"standard force", DEAP_ROLE_FORCE},
    {"\xe5\x8a\x9b", DEAP_ROLE_FORCE}, /* 力 */
    {"voltage", DEAP_ROLE_VOLTAGE},
    {"v", DEAP_ROLE_VOLTAGE},
    {"film voltage", DEAP_ROLE_VOLTAGE},
    {"current", DEAP_ROLE_CURRENT},
    {"i", DEAP_ROLE_CURRENT},
    {"shunt voltage", DEAP_ROLE_SHUNT},
    {"shunt", DEAP_ROLE_SHUNT},
    {"v shunt", DEAP_ROLE_SHUNT},
};

static const struct {
  const char *word;
  deap_role role;
} role_keywords[] = {
    {"time", DEAP_ROLE_TIME},     {"stretch", DEAP_ROLE_STRETCH},
    {"strain", DEAP_ROLE_STRAIN}, {"displacement", DEAP_ROLE_DISPLACEMENT},
    {"stress", DEAP_ROLE_STRESS}, {"force", DEAP_ROLE_FORCE},
    {"skip", DEAP_ROLE_SKIP},     {"true stress", DEAP_ROLE_TRUE_STRESS},
    {"voltage", DEAP_ROLE_VOLTAGE}, {"current", DEAP_ROLE_CURRENT},
    {"shunt voltage", DEAP_ROLE_SHUNT},
};

/* SI and metric factors are exact decimal powers (or 60 s per minute); the US customary ones
 * are their definitions (lbf = 0.45359237 kg x 9.80665 m/s^2 = 4.4482216152605 N exactly,
 * in = 0.0254 m exactly, psi = lbf/in^2 = 6894.757293168361... Pa) rounded to double.
 * case_strict: the first letter is an SI prefix whose case changes the unit (m milli, M mega),
 * so a case-insensitive match must keep that letter's case (see deap__unit_find). */
static const deap_unit units[] = {
    {"s", DEAP_DIM_TIME, 1, 1, 0},
    {"sec", DEAP_DIM_TIME, 1, 1, 0},
    {"ms", DEAP_DIM_TIME, 1, 1e3, 1},
    {"us", DEAP_DIM_TIME, 1, 1e6, 0},
    {"\xc2\xb5s", DEAP_DIM_TIME, 1, 1e6, 0}, /* µs, micro sign */
    {"\xce\xbcs", DEAP_DIM_TIME, 1, 1e6, 0}, /* μs, Greek mu */
    {"min", DEAP_DIM_TIME, 60, 1, 0},
    {"m", DEAP_DIM_LENGTH, 1, 1, 0},
    {"cm", DEAP_DIM_LENGTH, 1, 1e2, 0},
    {"mm", DEAP_DIM_LENGTH, 1, 1e3, 1},
    {"um", DEAP_DIM_LENGTH, 1, 1e6, 0},
    {"\xc2\xb5m", DEAP_DIM_LENGTH, 1, 1e6, 0}, /* µm, micro sign */
    {"\xce\xbcm", DEAP_DIM_LENGTH, 1, 1e6, 0}, /* μm, Greek mu */
    {"in", DEAP_DIM_LENGTH, 0.0254, 1, 0},
    {"N", DEAP_DIM_FORCE, 1, 1, 0},
    {"kN", DEAP_DIM_FORCE, 1e3, 1, 0},
    {"mN", DEAP_DIM_FORCE, 1, 1e3, 1},
    {"lbf", DEAP_DIM_FORCE, 4.4482216152605, 1, 0},
    {"Pa", DEAP_DIM_PRESSURE, 1, 1, 0},
    {"kPa", DEAP_DIM_PRESSURE, 1e3, 1, 0},
    {"MPa", DEAP_DIM_PRESSURE, 1e6, 1, 1},
    {"GPa", DEAP_DIM_PRESSURE, 1e9, 1, 0},
    {"N/m^2", DEAP_DIM_PRESSURE, 1, 1, 0},
    {"N/m2", DEAP_DIM_PRESSURE, 1, 1, 0},
    {"N/mm^2", DEAP_DIM_PRESSURE, 1e6, 1, 0},
    {"N/mm2", DEAP_DIM_PRESSURE, 1e6, 1, 0},
    {"N/mm\xc2\xb2", DEAP_DIM_PRESSURE, 1e6, 1, 0}, /* N/mm² */
    {"psi", DEAP_DIM_PRESSURE, 6894.757293168361, 1, 0},
    {"", DEAP_DIM_RATIO, 1, 1, 0},
    {"-", DEAP_DIM_RATIO, 1, 1, 0},
    {"1", DEAP_DIM_RATIO, 1, 1, 0},
    {"mm/mm", DEAP_DIM_RATIO, 1, 1, 0},
    {"m/m", DEAP_DIM_RATIO, 1, 1, 0},
    {"%", DEAP_DIM_RATIO, 1, 1e2, 0},
    {"V", DEAP_DIM_VOLTAGE, 1, 1, 0},
    {"kV", DEAP_DIM_VOLTAGE, 1e3, 1, 0},
    {"mV", DEAP_DIM_VOLTAGE, 1, 1e3, 1},
    {"A", DEAP_DIM_CURRENT, 1, 1, 0},
    {"mA", DEAP_DIM_CURRENT, 1, 1e3, 1},
    {"uA", DEAP_DIM_CURRENT, 1, 1e6, 0},
    {"\xc2\xb5" "A", DEAP_DIM_CURRENT, 1, 1e6, 0}, /* µA, micro sign */
    {"\xce\xbc" "A", DEAP_DIM_CURRENT, 1, 1e6, 0}, /* μA, Greek mu */
    {"nA", DEAP_DIM_CURRENT, 1, 1e9, 0},
};

/* Lower-case ASCII, runs of space/'_'/'-' to one space, trimmed. */
static void normalise(const char *in, char *out, size_t n) {
  size_t w = 0;
  int pending_space = 0;
  for (const unsigned char *p = (const unsigned char *)in; *p && w + 2 < n; ++p) {
    if (*p == ' ' || *p == '_' || *p == '-' || *p == '\t') {
      pending_space = w > 0;
      continue;
    }
    if (pending_space) out[w++] = ' ';
    pending_space = 0;
    out[w++] = (char)(*p < 0x80 ? tolower(*p) : *p);
  }
  out[w] = '\0';
}

deap_role deap__role_from_name(const char *name) {
  char norm[128];
  normalise(name ? name : "", norm, sizeof norm);
  for (size_t i = 0; i < sizeof role_names / sizeof role_names[0]; ++i)
    if (strcmp(norm, role_names[i].name) == 0) return role_names[i].role;
  return DEAP_ROLE_NONE;
}

int deap__role_from_keyword(const char *word) {
  char norm[64];
  normalise(word ? word : "", norm, sizeof norm);
  for (size_t i = 0; i < sizeof role_keywords / sizeof role_keywords[0]; ++i)
    if (strcmp(norm, role_keywords[i].word) == 0) return (int)role_keywords[i].role;
  return -1;
}

const char *deap__role_name(deap_role role) {
  switch (role) {
  case DEAP_ROLE_SKIP: return "skip";
  case DEAP_ROLE_TIME: return "time";
  case DEAP_ROLE_STRETCH: return "stretch";
  case DEAP_ROLE_STRAIN: return "strain";
  case DEAP_ROLE_DISPLACEMENT: return "displacement";
  case DEAP_ROLE_STRESS: return "stress";
  case DEAP_ROLE_TRUE_STRESS: return "true stress";
  case DEAP_ROLE_FORCE: return "force";
  case DEAP_ROLE_VOLTAGE: return "voltage";
  case DEAP_ROLE_CURRENT: return "current";
  case DEAP_ROLE_SHUNT: return "shunt voltage";
  default: return "unknown";
  }
}

deap_dim deap__role_dim(deap_role role) {
  switch (role) {
  case DEAP_ROLE_TIME: return DEAP_DIM_TIME;
  case DEAP_ROLE_DISPLACEMENT: return DEAP_DIM_LENGTH;
  case DEAP_ROLE_FORCE: return DEAP_DIM_FORCE;
  case DEAP_ROLE_STRESS:
  case DEAP_ROLE_TRUE_STRESS: return DEAP_DIM_PRESSURE;
  case DEAP_ROLE_VOLTAGE:
  case DEAP_ROLE_SHUNT: return DEAP_DIM_VOLTAGE;
  case DEAP_ROLE_CURRENT: return DEAP_DIM_CURRENT;
  default: return DEAP_DIM_RATIO;
  }
}

deap_role deap__role_from_unit(const deap_unit *unit) {
  if (!unit) return DEAP_ROLE_NONE;
  switch (unit->dim) {
  case DEAP_DIM_TIME: return DEAP_ROLE_TIME;
  case DEAP_DIM_LENGTH: return DEAP_ROLE_DISPLACEMENT;
  case DEAP_DIM_FORCE: return DEAP_ROLE_FORCE;
  case DEAP_DIM_PRESSURE: return DEAP_ROLE_STRESS;
  case DEAP_DIM_RATIO: return strcmp(unit->name, "%") == 0 ? DEAP_ROLE_STRAIN : DEAP_ROLE_NONE;
  case DEAP_DIM_VOLTAGE: return DEAP_ROLE_VOLTAGE;
  case DEAP_DIM_CURRENT: return DEAP_ROLE_CURRENT;
  }
  return DEAP_ROLE_NONE;
}

static int ascii_lower(int c) { return c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c; }

/* Case-insensitive ASCII comparison of text[0..len) with name. */
static int same_ignoring_case(const char *text, size_t len, const char *name) {
  if (strlen(name) != len) return 0;
  for (size_t i = 0; i < len; ++i)
    if (ascii_lower((unsigned char)text[i]) != ascii_lower((unsigned char)name[i])) return 0;
  return 1;
}

static const deap_unit *unit_lookup(const char *text, int *ambiguous) {
  if (!text) text = "";
  while (*text == ' ') ++text;
  size_t len = strlen(text);
  while (len > 0 && text[len - 1] == ' ') --len;
  size_t nunits = sizeof units / sizeof units[0];
  for (size_t i = 0; i < nunits; ++i)
    if (strlen(units[i].name) == len && memcmp(units[i].name, text, len) == 0) return &units[i];
  const deap_unit *found = NULL;
  for (size_t i = 0; i < nunits; ++i) {
    if (!same_ignoring_case(text, len, units[i].name)) continue;
    if (units[i].case_strict && text[0] != units[i].name[0]) {
      *ambiguous = 1; /* "mpa": milli or mega? */
      return NULL;
    }
    found = &units[i];
  }
  return found;
}

const deap_unit *deap__unit_find(const char *text) {
  int ambiguous = 0;
  return unit_lookup(text, &ambiguous);
}

int deap__unit_ambiguous(const char *text) {
  int ambiguous = 0;
  return !unit_lookup(text, &ambiguous) && ambiguous;
}

const char *deap__role_units_hint(deap_role role) {
  switch (role) {
  case DEAP_ROLE_TIME: return "s, ms, us, min";
  case DEAP_ROLE_DISPLACEMENT: return "mm, m, cm, um, in";
  case DEAP_ROLE_FORCE: return "N, kN, mN, lbf";
  case DEAP_ROLE_STRESS:
  case DEAP_ROLE_TRUE_STRESS: return "Pa, kPa, MPa, GPa, N/mm^2, psi";
  case DEAP_ROLE_STRAIN: return "- or 1 (fraction), %";
  case DEAP_ROLE_STRETCH: return "- or 1 (dimensionless)";
  case DEAP_ROLE_VOLTAGE:
  case DEAP_ROLE_SHUNT: return "V, kV, mV";
  case DEAP_ROLE_CURRENT: return "A, mA, uA, nA";
  default: return "s, mm, N, Pa, kPa, MPa, %";
  }
}

static void copy_trimmed(const char *s, size_t len, char *out, size_t n) {
  while (len > 0 && (*s == ' ' || *s == '\t')) ++s, --len;
  while (len > 0 && (s[len - 1] == ' ' || s[len - 1] == '\t')) --len;
  if (n == 0) return;
  if (len >= n) len = n - 1;
  memcpy(out, s, len);
  out[len] = '\0';
}

int deap__split_name_unit(const char *text, char *name, size_t nn, char *unit, size_t nu) {
  if (!text) text = "";
  size_t len = strlen(text);
  while (len > 0 && (text[len - 1] == ' ' || text[len - 1] == '\t')) --len;
  if (len >= 2 && (text[len - 1] == ']' || text[len - 1] == ')')) {
    char open = text[len - 1] == ']' ? '[' : '(';
    for (size_t i = len - 1; i-- > 0;) {
      if (text[i] == open) {
        copy_trimmed(text, i, name, nn);
        copy_trimmed(text + i + 1, len - i - 2, unit, nu);
        return 1;
      }
    }
  }
  copy_trimmed(text, len, name, nn);
  if (nu) unit[0] = '\0';
  return 0;
}
