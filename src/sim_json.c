/* The simulation result as JSON (the contract of `deapfit simulate --json`). */
#include "deapfit/sim.h"
#include "internal.h"
#include "sim_result_internal.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>

static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

/* The "limits" object: margins, crossings, pull-in and the long-term check. */
static json_t *limits_json(const deap_sim_result *r) {
  json_t *l = json_object();
  json_object_set_new(l, "first_limit", json_string(deap_limit_name(r->first_limit)));
  json_object_set_new(l, "binding_limit", json_string(deap_limit_name(r->binding_limit)));
  json_t *mg = json_object(), *tt = json_object();
  for (int i = 0; i < DEAP_N_LIMITS; i++) {
    json_object_set_new(mg, deap_limit_name(i), num(r->margin[i]));
    json_object_set_new(tt, deap_limit_name(i), num(r->limit_time_s[i]));
  }
  json_object_set_new(l, "margins", mg);
  json_object_set_new(l, "crossed_at_s", tt);
  /* the pull-in margin is one of two quantities: name it, and give it as a voltage margin */
  const double pm = r->margin[DEAP_LIMIT_PULL_IN];
  json_object_set_new(l, "pull_in_margin_kind",
                      json_string(r->pull_in_margin_kind == 1   ? "voltage-ratio"
                                  : r->pull_in_margin_kind == 2 ? "stiffness-ratio"
                                                                : "none"));
  json_object_set_new(l, "pull_in_voltage_margin",
                      num(r->pull_in_margin_kind == 2 ? 1 - sqrt(fmax(1 - pm, 0))
                          : r->pull_in_margin_kind == 1 ? pm : NAN));
  json_object_set_new(l, "pull_in_stretch", num(r->pull_in_stretch));
  json_object_set_new(l, "pull_in_voltage_V", num(r->pull_in_voltage_V));
  json_object_set_new(l, "pull_in_search_max_stretch", num(r->pull_in_search_max_stretch));
  json_t *lt = json_object(), *ltm = json_object();
  json_object_set_new(lt, "held_voltage_V", num(r->long_term_voltage_V));
  json_object_set_new(lt, "stretch", num(r->long_term_stretch));
  for (int i = 0; i < DEAP_N_LIMITS; i++)
    if (i != DEAP_LIMIT_TENSION)
      json_object_set_new(ltm, deap_limit_name(i), num(r->long_term_margin[i]));
  json_object_set_new(lt, "margins", ltm);
  json_object_set_new(lt, "limit", json_string(deap_limit_name(r->long_term_limit)));
  json_object_set_new(lt, "time_scale_s", num(r->long_term_time_s));
  json_object_set_new(lt, "law",
                      json_string("long-term (g_inf) equilibrium under the held voltage"));
  json_object_set_new(l, "long_term", lt);
  return l;
}

/* The "cycle" object: the ledger of one cycle. */
static json_t *cycle_json(const deap_sim_result *r) {
  json_t *c = json_object();
  json_object_set_new(c, "completed", json_boolean(r->completed));
  json_object_set_new(c, "stretch_max", num(r->stretch_max));
  json_object_set_new(c, "stretch_min", num(r->stretch_min));
  json_object_set_new(c, "capacitance_max_F", num(r->capacitance_max_F));
  json_object_set_new(c, "capacitance_min_F", num(r->capacitance_min_F));
  json_object_set_new(c, "capacitance_plateau_start_F", num(r->capacitance_plateau_start_F));
  json_object_set_new(c, "energy_step_J", num(r->energy_step_J));
  json_object_set_new(c, "charge_moved_C", num(r->charge_moved_C));
  json_object_set_new(c, "voltage_max_V", num(r->voltage_max_V));
  json_object_set_new(c, "energy_converted_J", num(r->energy_converted_J));
  json_object_set_new(c, "actuation_energy_J", num(r->actuation_energy_J));
  json_object_set_new(c, "actuation_J", num(r->actuation_J));
  json_object_set_new(c, "leakage_loss_J", num(r->leakage_loss_J));
  json_object_set_new(c, "series_loss_J", num(r->series_loss_J));
  json_object_set_new(c, "losses_J", num(r->losses_J));
  json_object_set_new(c, "energy_net_J", num(r->energy_net_J));
  json_object_set_new(c, "energy_harvested_J", num(r->energy_harvested_J));
  json_object_set_new(c, "energy_harvested",
                      json_string("net electrical energy: converted - actuation - losses"));
  json_object_set_new(c, "energy_paper_convention_J", num(r->energy_paper_convention_J));
  json_object_set_new(c, "energy_valid", json_boolean(r->energy_valid));
  json_object_set_new(c, "energy_density_J_per_kg", num(r->energy_density_J_per_kg));
  json_object_set_new(c, "mass_for_density_kg", num(r->mass_for_density_kg));
  json_object_set_new(c, "mass_for_density",
                      json_string("film mass density * L0^2 * H0 (active film only)"));
  json_object_set_new(c, "power_W", num(r->power_W));
  json_object_set_new(c, "period_s", num(r->period_s));
  json_object_set_new(c, "work_in_J", num(r->work_in_J));
  json_object_set_new(c, "dissipated_J", num(r->dissipated_J));
  json_object_set_new(c, "snap_loss_J", num(r->snap_loss_J));
  json_object_set_new(c, "elastic_change_J", num(r->elastic_change_J));
  json_object_set_new(c, "kinetic_change_J", num(r->kinetic_change_J));
  json_object_set_new(c, "energy_balance_residual_J", num(r->energy_balance_residual_J));
  json_object_set_new(c, "balance_residual_J", num(r->energy_balance_residual_J));
  return c;
}

char *deap_sim_result_to_json(const deap_scene *s, const deap_sim_result *r) {
  json_t *root = json_object();
  if (!root) return NULL;
  json_object_set_new(root, "schema", json_string("deapfit.simulation/1"));
  char *scene_text = deap_scene_to_json(s);
  json_t *scene = scene_text ? json_loads(scene_text, 0, NULL) : NULL;
  free(scene_text);
  if (scene) {
    json_object_set_new(scene, "side_at_prestretch_m", json_real(s->side_m * s->prestretch));
    json_object_set_new(scene, "thickness_at_prestretch_m",
                        json_real(s->thickness_m / (s->prestretch * s->prestretch)));
    json_object_set_new(scene, "moving_mass_kg", json_real(deap_scene_moving_mass(s)));
    json_object_set_new(root, "scene", scene);
  }
  json_t *u = json_object();
  json_object_set_new(u, "length", json_string("m"));
  json_object_set_new(u, "time", json_string("s"));
  json_object_set_new(u, "energy", json_string("J"));
  json_object_set_new(u, "capacitance", json_string("F"));
  json_object_set_new(u, "voltage", json_string("V"));
  json_object_set_new(u, "field", json_string("V/m"));
  json_object_set_new(u, "force", json_string("N"));
  json_object_set_new(u, "stretch", json_string("-"));
  json_object_set_new(u, "sign_convention",
                      json_string("energy delivered to the electrical side is positive"));
  json_object_set_new(root, "units", u);

  json_t *c = cycle_json(r);
  if (r->range_checked) {
    json_t *x = json_object();
    json_object_set_new(x, "extrapolated", json_boolean(r->range_extrapolated));
    json_object_set_new(x, "note", json_string(r->range_note));
    json_object_set_new(c, "extrapolation", x);
  }
  json_object_set_new(root, "cycle", c);

  json_t *l = limits_json(r);
  json_object_set_new(root, "limits", l);

  json_t *f = json_object();
  json_object_set_new(f, "full", json_boolean(r->full));
  json_object_set_new(f, "quasi_static", json_boolean(r->quasi_static));
  json_object_set_new(f, "integrator", json_string(r->integrator ? r->integrator : "none"));
  json_object_set_new(f, "prony_terms_kept", json_integer(r->n_prony_kept));
  json_t *items = json_array(), *dropped = json_array();
  for (size_t i = 0; i < r->n_items; i++) {
    const deap_fidelity_item *it = &r->items[i];
    json_t *o = json_object();
    json_object_set_new(o, "name", json_string(it->name));
    json_object_set_new(o, "action", json_string(it->action));
    json_object_set_new(o, "time_scale_ratio", num(it->ratio));
    json_object_set_new(o, "force_error_N", num(it->force_error_N));
    json_object_set_new(o, "bound_J", num(it->bound_J));
    json_array_append_new(items, o);
    const char *a = it->action;
    if (a[0] == 'd' || a[0] == 'f' || (a[0] == 'q' && r->quasi_static))
      json_array_append_new(dropped, json_string(it->name));
  }
  json_object_set_new(f, "items", items);
  json_object_set_new(f, "dropped", dropped);
  json_object_set_new(f, "error_bound_J", num(r->error_bound_J));
  json_object_set_new(f, "work_error_bound_J", num(r->work_error_bound_J));
  json_object_set_new(f, "natural_period_s", num(r->natural_period_s));
  json_object_set_new(f, "leakage_time_s", num(r->leakage_time_s));
  json_object_set_new(root, "fidelity", f);

  json_t *sv = json_object();
  json_object_set_new(sv, "steps", json_integer(r->steps));
  json_object_set_new(sv, "rhs_evals", json_integer(r->rhs_evals));
  json_object_set_new(sv, "warnings", json_string(r->warnings));
  json_object_set_new(root, "solver", sv);
  char *text = json_dumps(root, JSON_INDENT(2) | JSON_REAL_PRECISION(12));
  json_decref(root);
  return text;
}

char *deap_cycles_to_json(const deap_sim_result *first, const deap_sim_result *last,
                          const deap_cycles_summary *sm) {
  json_t *o = json_object();
  if (!o) return NULL;
  json_object_set_new(o, "steady_found", json_boolean(sm->steady));
  json_object_set_new(o, "method", json_string(sm->method == 0 ? "periodic-solve" : "integrated"));
  json_object_set_new(o, "count", json_integer(sm->count));
  json_object_set_new(o, "count_meaning",
                      json_string(sm->steady ? "cycles from rest until the state and the energies "
                                               "per cycle change by less than tol"
                                             : "cycles run (no periodic steady state)"));
  json_object_set_new(o, "count_slowest_term", json_integer(sm->count_slowest));
  json_object_set_new(o, "tol", num(sm->tol));
  json_object_set_new(o, "slowest_tau_s", num(sm->slowest_tau_s));
  json_object_set_new(o, "decay_per_cycle", num(sm->decay_per_cycle));
  json_object_set_new(o, "stretch_mean_first", num(sm->stretch_mean_first));
  json_object_set_new(o, "stretch_mean_last", num(sm->stretch_mean_last));
  json_object_set_new(o, "creep_per_cycle", num(sm->creep_per_cycle));
  json_object_set_new(o, "limit", json_string(deap_limit_name(sm->limit)));
  json_object_set_new(o, "limit_cycle", json_integer(sm->limit_cycle));
  json_object_set_new(o, "time_to_limit_s", num(sm->time_to_limit_s));
  json_object_set_new(o, "limit_extrapolated", json_boolean(sm->limit_extrapolated));
  json_object_set_new(o, "solver_cycles", json_integer(sm->iterations));
  json_object_set_new(o, "first", cycle_json(first));
  json_object_set_new(o, sm->steady ? "steady" : "last", cycle_json(last));
  json_object_set_new(o, "error_bound_steady_J", num(last->error_bound_J));
  char *text = json_dumps(o, JSON_INDENT(2) | JSON_REAL_PRECISION(12));
  json_decref(o);
  return text;
}
