/* Scenes: defaults, the JSON scene file (schema "deapfit.scene/1"), validation, the built-in
 * default scene. Units: SI; keys carry their unit in the name. */
#include "deapfit/sim.h"
#include "internal.h"

#include <jansson.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#define SCENE_SCHEMA "deapfit.scene/1"
/* A scene is a few kB of JSON; anything larger than this is refused before it is parsed (and a
 * stream such as /dev/zero after this many bytes). */
#define SCENE_MAX_BYTES ((size_t)4 << 20)

const char *deap_cycle_name(deap_cycle_kind c) {
  return c == DEAP_CYCLE_CONSTANT_CHARGE ? "constant-charge" : "constant-voltage";
}
const char *deap_boundary_name(deap_boundary b) {
  switch (b) {
  case DEAP_BOUNDARY_PRESCRIBED: return "prescribed";
  case DEAP_BOUNDARY_FRAME: return "frame";
  default: return "dead-load";
  }
}
const char *deap_actuation_name(deap_actuation a) {
  return a == DEAP_ACTUATION_ELECTRICAL ? "electrical" : "mechanical";
}
const char *deap_dynamics_name(deap_dynamics d) {
  switch (d) {
  case DEAP_DYNAMICS_QUASI_STATIC: return "quasi-static";
  case DEAP_DYNAMICS_DYNAMIC: return "dynamic";
  default: return "auto";
  }
}

const char *deap_waveform_name(deap_waveform w) {
  return w == DEAP_WAVEFORM_SINE ? "sine" : "smooth";
}

deap_scene_options deap_scene_default_options(void) {
  return (deap_scene_options){.allow_unknown_keys = 0};
}

void deap_scene_init(deap_scene *s) {
  memset(s, 0, sizeof *s);
  deap__strlcpy(s->name, "scene", sizeof s->name);
  s->side_m = NAN;
  s->thickness_m = NAN;
  s->prestretch = 1.0;
  s->stretch_act = 1.0;
  s->cycle = DEAP_CYCLE_CONSTANT_VOLTAGE;
  s->voltage_V = NAN;
  s->actuation_voltage_V = 0.0;
  s->frequency_Hz = 1.0;
  s->phase_fraction[0] = s->phase_fraction[1] = s->phase_fraction[2] = 1.0 / 3.0;
  s->boundary = DEAP_BOUNDARY_DEAD_LOAD;
  s->area_ratio = 0.25;
  s->actuation = DEAP_ACTUATION_MECHANICAL;
  s->dynamics = DEAP_DYNAMICS_AUTO;
  s->mass_kg = NAN;
  s->gravity_m_per_s2 = 0.0;
  s->density_kg_per_m3 = 960.0;
  s->permittivity = 4.7;
  s->breakdown.field_V_per_m = 140e6;
  s->breakdown.exponent = 0.0;
  s->film_resistance_ohm = INFINITY;
  s->resistivity_ohm_m = INFINITY;
  s->series_resistance_ohm = 0.0;
  s->rupture_area_stretch = 36.0;
}

void deap_scene_default(deap_scene *s) {
  /* Keep identical to datasets/scenes/paper-design-lp3.json (tests/test_sim.c checks it). */
  deap_scene_init(s);
  deap__strlcpy(s->name, "paper-design-lp3", sizeof s->name);
  deap__strlcpy(s->description,
               "The paper's design study (section 3.2, near point B of figure 5) inside every "
               "limit: a 1 cm square VHB 4910 membrane pre-stretched to lp = 3, stretched to 0.95 "
               "of the rupture stretch (lmax = 0.95 * 6 = 5.7, lact = 1.9), poled at 0.95 of the "
               "140 MV/m field cap (133 MV/m at lmax), constant voltage.",
               sizeof s->description);
  s->prestretch = 3.0;
  s->side_m = 0.01 / 3.0;   /* 1 cm at pre-stretch */
  s->thickness_m = 1e-3;    /* VHB 4910 film, 1 mm unstretched */
  s->stretch_act = 1.9;     /* lmax = 5.7 = 0.95 sqrt(36) */
  s->voltage_V = 133e6 * 1e-3 / (5.7 * 5.7); /* field 0.95 * 140 MV/m at lmax = 5.7 */
  s->frequency_Hz = 10.0;   /* inside the loss-of-tension limit on strongly relaxing fits */
}

double deap_scene_lmax(const deap_scene *s) { return s->prestretch * s->stretch_act; }
double deap_scene_film_mass(const deap_scene *s) {
  return s->density_kg_per_m3 * s->side_m * s->side_m * s->thickness_m;
}
double deap_scene_moving_mass(const deap_scene *s) {
  return isnan(s->mass_kg) ? deap_scene_film_mass(s) : s->mass_kg;
}
double deap_scene_capacitance(const deap_scene *s, double l) {
  const double l2 = l * l;
  return DEAP_EPSILON0 * s->permittivity * s->side_m * s->side_m * l2 * l2 / s->thickness_m;
}
double deap_scene_breakdown_field(const deap_scene *s, double l) {
  return s->breakdown.exponent == 0.0 ? s->breakdown.field_V_per_m
                                      : s->breakdown.field_V_per_m * pow(l, s->breakdown.exponent);
}

/* ---------- validation ---------- */

static int bad(deap_error *err, const char *label, const char *key, const char *fmt, double v) {
  return deap__fail(err, DEAP_ESCENE, label, 0, 0, key, fmt, v);
}

/* keys[] names the file keys that set each checked field (so errors name what the user wrote). */
typedef struct key_names {
  const char *side, *thickness, *voltage, *stretch;
} key_names;

static int validate(const deap_scene *s, const char *label, const key_names *k, deap_error *err) {
  if (!(isfinite(s->side_m) && s->side_m > 0))
    return bad(err, label, k->side, "side must be a positive length in m (got %g)", s->side_m);
  if (!(isfinite(s->thickness_m) && s->thickness_m > 0))
    return bad(err, label, k->thickness, "thickness must be a positive length in m (got %g)",
               s->thickness_m);
  if (!(isfinite(s->prestretch) && s->prestretch >= 1.0))
    return bad(err, label, "prestretch", "pre-stretch must be >= 1 (got %g)", s->prestretch);
  if (!(isfinite(s->stretch_act) && s->stretch_act >= 1.0))
    return bad(err, label, k->stretch, "stretch must be >= 1 (got %g)", s->stretch_act);
  if (s->prestretch * s->stretch_act > DEAP_SCENE_STRETCH_CAP)
    return deap__fail(err, DEAP_ESCENE, label, 0, 0,
                     s->prestretch > DEAP_SCENE_STRETCH_CAP ? "prestretch" : k->stretch,
                     "lp * lact = %g exceeds %g (area stretch %g, 25 times the default rupture "
                     "limit of 36): no film survives that, and the cycle's solvers only grind there",
                     s->prestretch * s->stretch_act, DEAP_SCENE_STRETCH_CAP,
                     DEAP_SCENE_STRETCH_CAP * DEAP_SCENE_STRETCH_CAP);
  if (!(isfinite(s->voltage_V) && s->voltage_V > 0))
    return bad(err, label, k->voltage, "poling voltage must be positive, V (got %g)", s->voltage_V);
  if (!(isfinite(s->frequency_Hz) && s->frequency_Hz > 0))
    return bad(err, label, "frequency_Hz", "frequency must be positive, Hz (got %g)",
               s->frequency_Hz);
  double sum = 0;
  for (int i = 0; i < 3; i++) {
    if (!(isfinite(s->phase_fraction[i]) && s->phase_fraction[i] > 0))
      return bad(err, label, "phase_fractions", "phase shares must be positive (got %g)",
                 s->phase_fraction[i]);
    sum += s->phase_fraction[i];
  }
  if (fabs(sum - 1.0) > 1e-9)
    return bad(err, label, "phase_fractions", "phase shares must sum to 1 (sum %g)", sum);
  if (s->waveform != DEAP_WAVEFORM_SMOOTH && s->waveform != DEAP_WAVEFORM_SINE)
    return bad(err, label, "stretch_waveform", "unknown stretch waveform %g", (double)s->waveform);
  if (s->waveform == DEAP_WAVEFORM_SINE &&
      (s->boundary != DEAP_BOUNDARY_PRESCRIBED || s->actuation != DEAP_ACTUATION_MECHANICAL))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "stretch_waveform",
                      "a sine stretch is a prescribed history: it needs boundary prescribed and "
                      "mechanical actuation (boundary %s, actuation %s given)",
                      deap_boundary_name(s->boundary), deap_actuation_name(s->actuation));
  if (s->boundary == DEAP_BOUNDARY_FRAME && !(s->area_ratio > 0 && s->area_ratio < 1))
    return bad(err, label, "area_ratio", "area ratio must lie in (0, 1) (got %g)", s->area_ratio);
  if (s->frame_elements != 0 && !(s->frame_elements >= 4 && s->frame_elements <= 4096))
    return bad(err, label, "frame_elements", "frame elements must be 4 to 4096 (got %g)",
               (double)s->frame_elements);
  if (!isnan(s->mass_kg) && !(isfinite(s->mass_kg) && s->mass_kg >= 0))
    return bad(err, label, "mass_kg", "mass must be >= 0 kg (got %g)", s->mass_kg);
  if (!(isfinite(s->gravity_m_per_s2) && s->gravity_m_per_s2 >= 0))
    return bad(err, label, "gravity_m_per_s2", "gravity must be >= 0 (got %g)",
               s->gravity_m_per_s2);
  if (s->gravity_m_per_s2 > 0 && s->boundary != DEAP_BOUNDARY_DEAD_LOAD)
    return bad(err, label, "gravity_m_per_s2",
               "a hanging weight needs boundary dead-load (gravity %g m/s^2 given)",
               s->gravity_m_per_s2);
  if (!(isfinite(s->density_kg_per_m3) && s->density_kg_per_m3 > 0))
    return bad(err, label, "density_kg_per_m3", "density must be positive (got %g)",
               s->density_kg_per_m3);
  if (!(isfinite(s->permittivity) && s->permittivity >= 1 &&
        s->permittivity <= DEAP_SCENE_PERMITTIVITY_MAX))
    return bad(err, label, "permittivity", "relative permittivity must be >= 1 and at most 1e4 "
               "(the linear dielectric of an elastomer film; got %g)", s->permittivity);
  if (!(s->thickness_m >= DEAP_SCENE_THICKNESS_MIN_M && s->thickness_m <= s->side_m))
    return bad(err, label, k->thickness, "thickness must be at least 1e-7 m (a film with bulk "
               "properties) and at most the side (a membrane), got %g m", s->thickness_m);
  if (!(s->breakdown.field_V_per_m > 0))
    return bad(err, label, "breakdown.field_V_per_m", "breakdown field must be positive (got %g)",
               s->breakdown.field_V_per_m);
  if (!isfinite(s->breakdown.exponent))
    return bad(err, label, "breakdown.exponent", "exponent must be finite (got %g)",
               s->breakdown.exponent);
  if (!(s->film_resistance_ohm > 0))
    return bad(err, label, "film_resistance_ohm", "film resistance must be positive (got %g)",
               s->film_resistance_ohm);
  if (!(s->resistivity_ohm_m > 0))
    return bad(err, label, "resistivity_ohm_m", "resistivity must be positive (got %g)",
               s->resistivity_ohm_m);
  if (isfinite(s->resistivity_ohm_m) && isfinite(s->film_resistance_ohm))
    return bad(err, label, "resistivity_ohm_m",
               "give film_resistance_ohm or resistivity_ohm_m, not both (resistivity %g)",
               s->resistivity_ohm_m);
  if (!(isfinite(s->series_resistance_ohm) && s->series_resistance_ohm >= 0))
    return bad(err, label, "series_resistance_ohm", "series resistance must be >= 0 (got %g)",
               s->series_resistance_ohm);
  if (!(isfinite(s->rupture_area_stretch) && s->rupture_area_stretch > 1 &&
        s->rupture_area_stretch <= DEAP_SCENE_STRETCH_CAP * DEAP_SCENE_STRETCH_CAP))
    return bad(err, label, "rupture_area_stretch",
               "rupture area stretch must be > 1 and at most 900 (the largest area stretch a "
               "scene may reach; got %g)", s->rupture_area_stretch);
  if (s->actuation == DEAP_ACTUATION_ELECTRICAL) {
    if (s->boundary == DEAP_BOUNDARY_PRESCRIBED)
      return bad(err, label, "actuation",
                 "electrical actuation needs a dead-load or frame boundary, not a prescribed "
                 "stretch (%g)", 0.0);
    if (!(isfinite(s->actuation_voltage_V) && s->actuation_voltage_V > 0))
      return bad(err, label, "actuation_voltage_V",
                 "electrical actuation needs a positive actuation voltage (got %g V)",
                 s->actuation_voltage_V);
    if (s->stretch_act != 1.0)
      return bad(err, label, k->stretch,
                 "stretch is set by the actuation voltage in electrical actuation (got %g)",
                 s->stretch_act);
    const double l = s->prestretch, H0 = s->thickness_m;
    const double E = s->actuation_voltage_V * l * l / H0;
    if (E > deap_scene_breakdown_field(s, l) * (1 + 1e-12))
      return bad(err, label, "actuation_voltage_V",
                 "actuation field at the start %.4g V/m is beyond breakdown", E);
    const double Eh = s->voltage_V * l * l / H0;
    if (Eh > deap_scene_breakdown_field(s, l) * (1 + 1e-12))
      return bad(err, label, k->voltage, "poling field %.4g V/m is beyond breakdown", Eh);
  } else {
    const double l = deap_scene_lmax(s);
    const double E = s->voltage_V * l * l / s->thickness_m;
    if (E > deap_scene_breakdown_field(s, l) * (1 + 1e-12))
      return bad(err, label, k->voltage,
                 "poling field at lmax %.4g V/m is beyond breakdown at the start", E);
  }
  return DEAP_OK;
}

int deap_scene_validate(const deap_scene *s, deap_error *err) {
  static const key_names k = {.side = "side_m", .thickness = "thickness_m",
                              .voltage = "voltage_V", .stretch = "stretch_act"};
  return validate(s, NULL, &k, err);
}

/* ---------- parsing ---------- */

/* Number-valued keys as a descriptor table: name, offset into deap_scene, null = infinity. */
typedef struct num_key {
  const char *name;
  size_t offset;
  int null_is_inf;
} num_key;

static const num_key num_keys[] = {
    {"side_m", offsetof(deap_scene, side_m), 0},
    {"thickness_m", offsetof(deap_scene, thickness_m), 0},
    {"prestretch", offsetof(deap_scene, prestretch), 0},
    {"stretch_act", offsetof(deap_scene, stretch_act), 0},
    {"voltage_V", offsetof(deap_scene, voltage_V), 0},
    {"actuation_voltage_V", offsetof(deap_scene, actuation_voltage_V), 0},
    {"frequency_Hz", offsetof(deap_scene, frequency_Hz), 0},
    {"area_ratio", offsetof(deap_scene, area_ratio), 0},
    {"mass_kg", offsetof(deap_scene, mass_kg), 0},
    {"gravity_m_per_s2", offsetof(deap_scene, gravity_m_per_s2), 0},
    {"density_kg_per_m3", offsetof(deap_scene, density_kg_per_m3), 0},
    {"permittivity", offsetof(deap_scene, permittivity), 0},
    {"film_resistance_ohm", offsetof(deap_scene, film_resistance_ohm), 1},
    {"resistivity_ohm_m", offsetof(deap_scene, resistivity_ohm_m), 1},
    {"series_resistance_ohm", offsetof(deap_scene, series_resistance_ohm), 0},
    {"rupture_area_stretch", offsetof(deap_scene, rupture_area_stretch), 0},
};

/* Keys handled by code below (not numbers in the table). */
static const char *const other_keys[] = {
    "schema", "name", "description", "source", "side_at_prestretch_m",
    "thickness_at_prestretch_m", "stretch_max", "field_V_per_m", "cycle", "boundary",
    "actuation", "dynamics", "phase_fractions", "phase_durations_s", "breakdown", "notes",
    "window_area_at_prestretch_m2", "frame_elements", "stretch_waveform",
};

static int get_number(json_t *v, const char *label, const char *key, int null_is_inf,
                      double *out, deap_error *err) {
  if (json_is_null(v) && null_is_inf) {
    *out = INFINITY;
    return DEAP_OK;
  }
  if (!json_is_number(v))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, key, "key \"%s\" must be a number", key);
  *out = json_number_value(v);
  return DEAP_OK;
}

typedef struct enum_name {
  const char *name;
  int value;
} enum_name;

static int get_enum(json_t *root, const char *label, const char *key, const enum_name *names,
                    size_t n, int *out, deap_error *err) {
  json_t *v = json_object_get(root, key);
  if (!v) return DEAP_OK;
  const char *s = json_string_value(v);
  if (s)
    for (size_t i = 0; i < n; i++)
      if (strcmp(s, names[i].name) == 0) {
        *out = names[i].value;
        return DEAP_OK;
      }
  char allowed[256] = "";
  for (size_t i = 0; i < n; i++) {
    strncat(allowed, i ? ", " : "", sizeof allowed - strlen(allowed) - 1);
    strncat(allowed, names[i].name, sizeof allowed - strlen(allowed) - 1);
  }
  return deap__fail(err, DEAP_ESCENE, label, 0, 0, key, "key \"%s\" must be one of: %s", key,
                   allowed);
}

static int get_triple(json_t *root, const char *label, const char *key, double out[3],
                      deap_error *err) {
  json_t *a = json_object_get(root, key);
  if (!json_is_array(a) || json_array_size(a) != 3)
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, key,
                     "key \"%s\" must be an array of 3 numbers (stretch, active, return)", key);
  for (size_t i = 0; i < 3; i++) {
    json_t *v = json_array_get(a, i);
    if (!json_is_number(v))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, key, "key \"%s\" must hold numbers", key);
    out[i] = json_number_value(v);
    if (!(out[i] > 0))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, key, "key \"%s\" entries must be > 0",
                       key);
  }
  return DEAP_OK;
}

static int known_key(const char *key) {
  for (size_t i = 0; i < sizeof num_keys / sizeof num_keys[0]; i++)
    if (strcmp(key, num_keys[i].name) == 0) return 1;
  for (size_t i = 0; i < sizeof other_keys / sizeof other_keys[0]; i++)
    if (strcmp(key, other_keys[i]) == 0) return 1;
  return 0;
}

static int parse_breakdown(json_t *b, const char *label, deap_scene *s, deap_error *err) {
  if (!json_is_object(b))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "breakdown",
                     "key \"breakdown\" must be an object {\"law\", \"field_V_per_m\", "
                     "\"exponent\"}");
  const char *key;
  json_t *v;
  int law_power = -1;
  json_object_foreach(b, key, v) {
    if (strcmp(key, "law") == 0) {
      const char *t = json_string_value(v);
      if (t && strcmp(t, "constant") == 0) law_power = 0;
      else if (t && strcmp(t, "power") == 0) law_power = 1;
      else
        return deap__fail(err, DEAP_ESCENE, label, 0, 0, "breakdown.law",
                         "key \"breakdown.law\" must be \"constant\" or \"power\"");
    } else if (strcmp(key, "field_V_per_m") == 0) {
      if (get_number(v, label, "breakdown.field_V_per_m", 0, &s->breakdown.field_V_per_m, err))
        return DEAP_ESCENE;
    } else if (strcmp(key, "exponent") == 0) {
      if (get_number(v, label, "breakdown.exponent", 0, &s->breakdown.exponent, err))
        return DEAP_ESCENE;
    } else if (strcmp(key, "source") != 0 && strcmp(key, "description") != 0) {
      char full[96];
      snprintf(full, sizeof full, "breakdown.%s", key);
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, full, "unknown key \"%s\"", full);
    }
  }
  if (law_power == 0 && s->breakdown.exponent != 0)
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "breakdown.exponent",
                     "a constant breakdown law takes no exponent (got %g)", s->breakdown.exponent);
  if (law_power == 1 && !json_object_get(b, "exponent"))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "breakdown.exponent",
                     "the power breakdown law E_b0 * l^a needs \"exponent\"");
  return DEAP_OK;
}

/* The object check, unknown keys, schema, name, description and the plain numbers. */
static int parse_header(json_t *root, const char *label, const deap_scene_options *o,
                        deap_scene *s, deap_error *err) {
  if (!json_is_object(root))
    return deap__fail(err, DEAP_EPARSE, label, 0, 0, NULL, "a scene must be a JSON object");
  const char *key;
  json_t *v;
  json_object_foreach(root, key, v) {
    if (!known_key(key) && !o->allow_unknown_keys)
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, key, "unknown key \"%s\"", key);
  }
  json_t *schema = json_object_get(root, "schema");
  if (schema && !(json_is_string(schema) && strcmp(json_string_value(schema), SCENE_SCHEMA) == 0))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "schema", "schema must be \"%s\"",
                     SCENE_SCHEMA);
  if ((v = json_object_get(root, "name"))) {
    if (!json_is_string(v))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "name", "key \"name\" must be a string");
    deap__strlcpy(s->name, json_string_value(v), sizeof s->name);
  }
  if ((v = json_object_get(root, "description"))) {
    if (!json_is_string(v))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "description",
                       "key \"description\" must be a string");
    deap__strlcpy(s->description, json_string_value(v), sizeof s->description);
  }
  for (size_t i = 0; i < sizeof num_keys / sizeof num_keys[0]; i++)
    if ((v = json_object_get(root, num_keys[i].name)))
      if (get_number(v, label, num_keys[i].name, num_keys[i].null_is_inf,
                     (double *)((char *)s + num_keys[i].offset), err))
        return DEAP_ESCENE;
  return DEAP_OK;
}

/* The enumerated keys: cycle, boundary, actuation, dynamics. */
static int parse_enums(json_t *root, const char *label, deap_scene *s, deap_error *err) {
  static const enum_name cycles[] = {{"constant-voltage", DEAP_CYCLE_CONSTANT_VOLTAGE},
                                     {"constant-charge", DEAP_CYCLE_CONSTANT_CHARGE}};
  static const enum_name bounds[] = {{"prescribed", DEAP_BOUNDARY_PRESCRIBED},
                                     {"dead-load", DEAP_BOUNDARY_DEAD_LOAD},
                                     {"frame", DEAP_BOUNDARY_FRAME}};
  static const enum_name acts[] = {{"mechanical", DEAP_ACTUATION_MECHANICAL},
                                   {"electrical", DEAP_ACTUATION_ELECTRICAL}};
  static const enum_name dyns[] = {{"auto", DEAP_DYNAMICS_AUTO},
                                   {"quasi-static", DEAP_DYNAMICS_QUASI_STATIC},
                                   {"dynamic", DEAP_DYNAMICS_DYNAMIC}};
  int e;
  e = (int)s->cycle;
  if (get_enum(root, label, "cycle", cycles, 2, &e, err)) return DEAP_ESCENE;
  s->cycle = (deap_cycle_kind)e;
  e = (int)s->boundary;
  if (get_enum(root, label, "boundary", bounds, 3, &e, err)) return DEAP_ESCENE;
  s->boundary = (deap_boundary)e;
  e = (int)s->actuation;
  if (get_enum(root, label, "actuation", acts, 2, &e, err)) return DEAP_ESCENE;
  s->actuation = (deap_actuation)e;
  e = (int)s->dynamics;
  if (get_enum(root, label, "dynamics", dyns, 3, &e, err)) return DEAP_ESCENE;
  s->dynamics = (deap_dynamics)e;
  static const enum_name waves[] = {{"smooth", DEAP_WAVEFORM_SMOOTH}, {"sine", DEAP_WAVEFORM_SINE}};
  e = (int)s->waveform;
  if (get_enum(root, label, "stretch_waveform", waves, 2, &e, err)) return DEAP_ESCENE;
  s->waveform = (deap_waveform)e;
  return DEAP_OK;
}

/* Geometry and poling voltage: reference values or values at pre-stretch, not both; k gets the
 * key each one came from (for validate's messages). */
static int parse_geometry(json_t *root, const char *label, deap_scene *s, key_names *k,
                          deap_error *err) {
  json_t *v;
  const double lp = s->prestretch;
  /* the values at pre-stretch are divided by it: check it first (0 made the side inf) */
  if (json_object_get(root, "prestretch") && !(isfinite(lp) && lp >= 1.0))
    return bad(err, label, "prestretch", "pre-stretch must be >= 1 (got %g)", lp);
  if ((v = json_object_get(root, "side_at_prestretch_m"))) {
    if (json_object_get(root, "side_m"))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "side_at_prestretch_m",
                       "give side_m (reference) or side_at_prestretch_m, not both");
    double a = 0;
    if (get_number(v, label, "side_at_prestretch_m", 0, &a, err)) return DEAP_ESCENE;
    if (!(a > 0))
      return bad(err, label, "side_at_prestretch_m", "side must be a positive length (got %g)", a);
    s->side_m = a / lp;
    k->side = "side_at_prestretch_m";
  }
  if ((v = json_object_get(root, "thickness_at_prestretch_m"))) {
    if (json_object_get(root, "thickness_m"))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "thickness_at_prestretch_m",
                       "give thickness_m (reference) or thickness_at_prestretch_m, not both");
    double h = 0;
    if (get_number(v, label, "thickness_at_prestretch_m", 0, &h, err)) return DEAP_ESCENE;
    if (!(h > 0))
      return bad(err, label, "thickness_at_prestretch_m",
                 "thickness must be a positive length (got %g)", h);
    s->thickness_m = h * lp * lp;
    k->thickness = "thickness_at_prestretch_m";
  }
  if (!json_object_get(root, k->side))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "side_m",
                     "missing geometry: give side_m or side_at_prestretch_m");
  if (!json_object_get(root, k->thickness))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "thickness_m",
                     "missing geometry: give thickness_m or thickness_at_prestretch_m");
  if (!json_object_get(root, "prestretch"))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "prestretch",
                     "missing key \"prestretch\": give the pre-stretch lp (1 for a film that is "
                     "not pre-stretched)");
  if ((v = json_object_get(root, "stretch_max"))) {
    double lmax = 0;
    if (get_number(v, label, "stretch_max", 0, &lmax, err)) return DEAP_ESCENE;
    if (json_object_get(root, "stretch_act") &&
        fabs(lmax - lp * s->stretch_act) > 1e-9 * lmax)
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "stretch_max",
                       "stretch_max %g contradicts prestretch * stretch_act = %g", lmax,
                       lp * s->stretch_act);
    if (!(lmax >= 1))
      return bad(err, label, "stretch_max", "stretch must be >= 1 (got %g)", lmax);
    if (lmax < lp)
      return bad(err, label, "stretch_max", "stretch_max below the pre-stretch (got %g)", lmax);
    s->stretch_act = lmax / lp;
    k->stretch = "stretch_max";
  }
  if ((v = json_object_get(root, "field_V_per_m"))) {
    if (json_object_get(root, "voltage_V"))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "field_V_per_m",
                       "give voltage_V or field_V_per_m (poling field at lmax), not both");
    if (s->actuation == DEAP_ACTUATION_ELECTRICAL)
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "field_V_per_m",
                       "field_V_per_m needs a known lmax; give voltage_V with electrical "
                       "actuation");
    double E = 0;
    if (get_number(v, label, "field_V_per_m", 0, &E, err)) return DEAP_ESCENE;
    if (!(E > 0)) return bad(err, label, "field_V_per_m", "field must be positive (got %g)", E);
    const double lmax = deap_scene_lmax(s);
    s->voltage_V = E * s->thickness_m / (lmax * lmax);
    k->voltage = "field_V_per_m";
  } else if (!json_object_get(root, "voltage_V")) {
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "voltage_V",
                     "missing poling voltage: give voltage_V or field_V_per_m");
  }
  return DEAP_OK;
}

/* Phase timing, the frame keys and the electrical-actuation voltage. */
static int parse_timing_frame(json_t *root, const char *label, deap_scene *s, deap_error *err) {
  json_t *v;
  if (json_object_get(root, "phase_fractions") && json_object_get(root, "phase_durations_s"))
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "phase_durations_s",
                     "give phase_fractions or phase_durations_s, not both");
  if (json_object_get(root, "phase_fractions") &&
      get_triple(root, label, "phase_fractions", s->phase_fraction, err))
    return DEAP_ESCENE;
  if (json_object_get(root, "phase_durations_s")) {
    if (json_object_get(root, "frequency_Hz"))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "phase_durations_s",
                       "give frequency_Hz or phase_durations_s, not both");
    double d[3];
    if (get_triple(root, label, "phase_durations_s", d, err)) return DEAP_ESCENE;
    const double T = d[0] + d[1] + d[2];
    for (int i = 0; i < 3; i++) s->phase_fraction[i] = d[i] / T;
    s->frequency_Hz = 1.0 / T;
  }
  for (int i = 0; i < 3; i++) {
    static const char *const fk[] = {"area_ratio", "window_area_at_prestretch_m2", "frame_elements"};
    if (json_object_get(root, fk[i]) && s->boundary != DEAP_BOUNDARY_FRAME)
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, fk[i],
                       "%s applies only to boundary \"frame\"", fk[i]);
  }
  if ((v = json_object_get(root, "window_area_at_prestretch_m2"))) {
    if (json_object_get(root, "area_ratio"))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "window_area_at_prestretch_m2",
                       "give area_ratio or window_area_at_prestretch_m2, not both");
    double w = 0;
    if (get_number(v, label, "window_area_at_prestretch_m2", 0, &w, err)) return DEAP_ESCENE;
    const double ae = pow(s->side_m * s->prestretch, 2);
    if (!(isfinite(w) && w > ae))
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "window_area_at_prestretch_m2",
                       "the window must be larger than the electrode (%g m^2 at pre-stretch), "
                       "m^2 (got %g)", ae, w);
    s->area_ratio = ae / w;
  }
  if ((v = json_object_get(root, "frame_elements"))) {
    const json_int_t n = json_integer_value(v);
    if (!json_is_integer(v) || n < 4 || n > 4096)
      return deap__fail(err, DEAP_ESCENE, label, 0, 0, "frame_elements",
                       "key \"frame_elements\" must be an integer from 4 to 4096");
    s->frame_elements = (int)n;
  }
  if (json_object_get(root, "actuation_voltage_V") && s->actuation != DEAP_ACTUATION_ELECTRICAL)
    return deap__fail(err, DEAP_ESCENE, label, 0, 0, "actuation_voltage_V",
                     "actuation_voltage_V applies only to actuation \"electrical\"");
  return DEAP_OK;
}

static int parse_root(json_t *root, const char *label, const deap_scene_options *o,
                      deap_scene *s, deap_error *err) {
  int rc = parse_header(root, label, o, s, err);
  if (rc) return rc;
  if ((rc = parse_enums(root, label, s, err))) return rc;
  json_t *v;
  if ((v = json_object_get(root, "breakdown")) && parse_breakdown(v, label, s, err))
    return DEAP_ESCENE;
  key_names k = {.side = "side_m", .thickness = "thickness_m", .voltage = "voltage_V",
                 .stretch = "stretch_act"};
  if ((rc = parse_geometry(root, label, s, &k, err))) return rc;
  if ((rc = parse_timing_frame(root, label, s, err))) return rc;
  return validate(s, label, &k, err);
}

int deap_scene_parse(const char *text, const char *label, const deap_scene_options *opts,
                     deap_scene *scene, deap_error *err) {
  const deap_scene_options o = opts ? *opts : deap_scene_default_options();
  deap_scene_init(scene);
  if (!text) return DEAP_FAIL(err, DEAP_EINVAL, "no scene text");
  json_error_t je;
  json_t *root = json_loads(text, JSON_REJECT_DUPLICATES, &je);
  if (!root)
    return deap__fail(err, DEAP_EPARSE, label, je.line, je.column, NULL, "malformed JSON: %s",
                     je.text);
  const int rc = parse_root(root, label, &o, scene, err);
  json_decref(root);
  return rc;
}

int deap_scene_read(const char *path, const deap_scene_options *opts, deap_scene *scene,
                    deap_error *err) {
  deap_scene_init(scene);
  char *buf;
  size_t len;
  int rc = deap__read_capped(path, SCENE_MAX_BYTES, "scene file", &buf, &len, err);
  if (!rc) rc = deap_scene_parse(buf, path, opts, scene, err);
  free(buf);
  return rc;
}

static json_t *num_or_null(double v) { return isfinite(v) ? json_real(v) : json_null(); }

char *deap_scene_to_json(const deap_scene *s) {
  json_t *o = json_object();
  if (!o) return NULL;
  json_object_set_new(o, "schema", json_string(SCENE_SCHEMA));
  json_object_set_new(o, "name", json_string(s->name));
  json_object_set_new(o, "description", json_string(s->description));
  json_object_set_new(o, "side_m", json_real(s->side_m));
  json_object_set_new(o, "thickness_m", json_real(s->thickness_m));
  json_object_set_new(o, "prestretch", json_real(s->prestretch));
  if (s->actuation == DEAP_ACTUATION_MECHANICAL)
    json_object_set_new(o, "stretch_act", json_real(s->stretch_act));
  json_object_set_new(o, "cycle", json_string(deap_cycle_name(s->cycle)));
  json_object_set_new(o, "voltage_V", json_real(s->voltage_V));
  json_object_set_new(o, "actuation", json_string(deap_actuation_name(s->actuation)));
  if (s->actuation == DEAP_ACTUATION_ELECTRICAL)
    json_object_set_new(o, "actuation_voltage_V", json_real(s->actuation_voltage_V));
  json_object_set_new(o, "frequency_Hz", json_real(s->frequency_Hz));
  json_t *pf = json_array();
  for (int i = 0; i < 3; i++) json_array_append_new(pf, json_real(s->phase_fraction[i]));
  json_object_set_new(o, "phase_fractions", pf);
  json_object_set_new(o, "boundary", json_string(deap_boundary_name(s->boundary)));
  if (s->boundary == DEAP_BOUNDARY_FRAME) {
    json_object_set_new(o, "area_ratio", json_real(s->area_ratio));
    if (s->frame_elements) json_object_set_new(o, "frame_elements", json_integer(s->frame_elements));
  }
  json_object_set_new(o, "dynamics", json_string(deap_dynamics_name(s->dynamics)));
  if (s->waveform != DEAP_WAVEFORM_SMOOTH) /* only when set: older outputs stay as they were */
    json_object_set_new(o, "stretch_waveform", json_string(deap_waveform_name(s->waveform)));
  if (!isnan(s->mass_kg)) json_object_set_new(o, "mass_kg", json_real(s->mass_kg));
  json_object_set_new(o, "gravity_m_per_s2", json_real(s->gravity_m_per_s2));
  json_object_set_new(o, "density_kg_per_m3", json_real(s->density_kg_per_m3));
  json_object_set_new(o, "permittivity", json_real(s->permittivity));
  json_t *b = json_object();
  json_object_set_new(b, "law", json_string(s->breakdown.exponent == 0 ? "constant" : "power"));
  json_object_set_new(b, "field_V_per_m", json_real(s->breakdown.field_V_per_m));
  json_object_set_new(b, "exponent", json_real(s->breakdown.exponent));
  json_object_set_new(o, "breakdown", b);
  json_object_set_new(o, "film_resistance_ohm", num_or_null(s->film_resistance_ohm));
  json_object_set_new(o, "resistivity_ohm_m", num_or_null(s->resistivity_ohm_m));
  json_object_set_new(o, "series_resistance_ohm", json_real(s->series_resistance_ohm));
  json_object_set_new(o, "rupture_area_stretch", json_real(s->rupture_area_stretch));
  char *text = json_dumps(o, JSON_INDENT(2) | JSON_REAL_PRECISION(17));
  json_decref(o);
  return text;
}
