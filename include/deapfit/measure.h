/* deapfit: capacitances and converted energy of a generator cycle from a bench trace (time,
 * voltage across the active area, current), as in section 4 of Jean-Mistral et al. */
#ifndef DEAPFIT_MEASURE_H
#define DEAPFIT_MEASURE_H

#include "deapfit/export.h"
#include "deapfit/error.h"
#include "deapfit/sim.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Options of deap_measure_read / deap_measure_arrays. Start from deap_measure_default_options(). */
typedef struct deap_measure_options {
  double shunt_ohm;     /* ohm, > 0: the trace's current channel is a shunt voltage (I = V/R);
                           0 = the trace has a current column */
  const char *columns;  /* NULL, or a columns override as in deap_read_options, roles
                           time|voltage|current|shunt voltage|skip */
  int mc_draws;         /* Monte Carlo draws for the uncertainties (2 to 100000, default 200) */
  unsigned long seed;   /* of the Monte Carlo noise (default 1) */
} deap_measure_options;

/* Defaults: current column, no override, 200 draws, seed 1. */
DEAP_API deap_measure_options deap_measure_default_options(void);

/* A measured quantity: value, standard error from the current noise, 95 % interval
 * value +- 1.96 std_error. */
typedef struct deap_estimate {
  double value;
  double std_error;
  double ci95[2];
} deap_estimate;

/* Cycles measured in one trace at most (more are refused). */
#define DEAP_MEASURE_MAX_CYCLES 16

/* One cycle of a trace with several: its rows and main results. */
typedef struct deap_measure_cycle {
  long first_line, last_line; /* the cycle's part of the trace, split midway through the rests */
  deap_estimate capacitance_start_F, capacitance_end_F, energy_converted_J,
      energy_integrated_J, leakage_conductance_S;
} deap_measure_cycle;

/* What a trace gave. Current is positive into the film; energies are J, positive when the cycle
 * delivers electrical energy. */
typedef struct deap_measure_result {
  size_t n;                       /* rows */
  size_t charge_start, active_start, active_end, discharge_end; /* row indices */
  long active_start_line, active_end_line; /* their lines in the file (row number + 1 for
                                              arrays) */
  double active_start_s, active_end_s;
  double voltage_active_V;        /* mean voltage over the active phase */
  double voltage_peak_V;          /* highest voltage of the trace */
  double current_offset_A[2];     /* mean current of the quiet segments before the charge and
                                     after the discharge */
  double current_drift_A_per_s;   /* slope of the linear offset between them */
  double current_noise_A;         /* standard deviation of the current in the quiet segments
                                     (floored at its resolution / sqrt 12) */
  double voltage_noise_V;         /* ... of the voltage (the same floor) */
  size_t quiet_rows[2];           /* rows in each quiet segment (0 before the charge: the
                                     offset from the segment after the discharge alone) */
  deap_estimate capacitance_start_F; /* film charge / voltage at the start of the active phase:
                                        the charge transient's q = C V fitted over its rows */
  deap_estimate capacitance_end_F;   /* ... at its end: the discharge transient's */
  deap_estimate capacitance_max_F, capacitance_min_F; /* the larger and smaller of the two */
  deap_estimate charge_start_C;      /* film charge at the start of the active phase */
  deap_estimate charge_moved_C;      /* returned to the source in the active phase */
  deap_estimate energy_converted_J;  /* constant voltage: 1/2 (C_start - C_end) V^2, negative
                                        when the film expands (C_end > C_start), as simulate */
  deap_estimate energy_constant_charge_J; /* constant charge Q = C_start V: 1/2 Q^2 (1/C_end -
                                             1/C_start), signed the same way */
  deap_estimate energy_integrated_J; /* -int V I dt over the whole trace (net of leakage and of
                                        what the charge and discharge cost) */
  deap_estimate leakage_conductance_S; /* charge not returned by the discharge / int V dt */
  deap_estimate leakage_current_A;     /* that conductance x the active voltage */
  /* The named capacitances, as simulate names them. With a high-voltage phase before the
   * active one (the charge peaks above 1.05 x the active voltage, held 3 rows at least at 99 %
   * of the peak: the paper's 4 kV -> 2 kV drop) capacitance_start_F (and max/min, the charge
   * and the energies above) is the film charge over the voltage at the high-voltage phase's
   * last row, capacitance_hv_end_F; capacitance_plateau_start_F the same at the plateau's
   * first row after the drop's transient (its current settled); capacitance_end_F the plateau
   * end. energy_step_J = 1/2 (C_hv_end - C_plateau_start) V^2 is the conversion inside the
   * voltage step (the film contracting at the plateau voltage V), energy_plateau_J =
   * 1/2 (C_plateau_start - C_end) V^2 the plateau's; they add up to energy_converted_J.
   * Without a high-voltage phase both capacitances are the fitted capacitance_start_F and
   * energy_step_J is 0. */
  deap_estimate capacitance_hv_end_F, capacitance_plateau_start_F;
  deap_estimate energy_step_J, energy_plateau_J;
  int mc_draws;                   /* draws behind the std_error values (>= 2) */
  size_t n_cycles;                /* cycles in the trace (a rest of 8 rows or more between
                                     charges); with more than one, each is measured on its own
                                     part of the trace into cycles[] and every field above is
                                     the first cycle's (row indices and lines of the trace) */
  deap_measure_cycle cycles[DEAP_MEASURE_MAX_CYCLES];
  char notes[512];                /* what the reader and the analysis did, '; '-separated */
  char warnings[512];             /* what makes a value doubtful (e.g. a negative leakage
                                     conductance beyond its error), '; '-separated; "" = none */
} deap_measure_result;

/* Read a trace CSV (time, voltage, current or shunt voltage; units in the headers or a units
 * row, as deap_record_read) and measure it. Returns 0, or a status with err naming the file,
 * line and what was expected (DEAP_EDATA for a trace without an active phase, with several
 * cycles, a saturated channel, a one-row current glitch, a current channel without signal, no
 * quiet segment after the discharge or one that is not quiet, a non-finite result; DEAP_EINVAL
 * for mc_draws outside 2..100000 or a shunt outside 1e-6..1e12 ohm; the reader's codes for
 * malformed files). */
DEAP_API int deap_measure_read(const char *path, const deap_measure_options *opt,
                               deap_measure_result *out, deap_error *err);

/* The same on arrays in SI units (s, V, A), n rows; label names them in messages (rows are
 * numbered from 1). opt->shunt_ohm must be 0 (the current is given). */
DEAP_API int deap_measure_arrays(const char *label, size_t n, const double *time_s,
                                 const double *voltage_V, const double *current_A,
                                 const deap_measure_options *opt, deap_measure_result *out,
                                 deap_error *err);

/* A bench trace in SI units, rows in time order. */
typedef struct deap_trace {
  size_t n;                /* rows */
  double *time_s;          /* s, strictly increasing */
  double *voltage_V;       /* across the active area, V */
  double *current_A;       /* into the film branch (the film's capacitance with its own
                              resistance Rp in parallel: what a shunt in series with the source
                              measures), positive while the film charges, A */
  deap_sim_sample *state;  /* the simulator's state at each row, or NULL (a read trace) */
  double *branch_charge_C; /* the charge that entered the film branch, q + int V/Rp dt, C
                              (simulated traces; NULL for a read trace) */
} deap_trace;

/* Free a trace's arrays (the struct itself is the caller's); zeroes it. NULL is a no-op. */
DEAP_API void deap_trace_free(deap_trace *trace);

/* The simulator's samples of one cycle (in time order, as deap_simulate hands them to its
 * trajectory callback or buffer) as a bench trace: one row per distinct time; a voltage step
 * (two samples at one time) becomes the row at the midpoint of its ramp; quiet rows (a third of
 * the cycle's rows, the state held at the first and last sample) come before time 0 and after
 * the cycle, where measure takes the current's offset; the current is the
 * cell average of d(q + int V/Rp dt)/dt, so that the trapezoid integral of the current gives
 * the simulated charge back (see src/bench_trace.c: at row j, within a quarter of the second
 * difference of the charge). Returns 0, DEAP_EINVAL (fewer than 3 distinct times, time going
 * backwards) or DEAP_ENOMEM; *out then holds nothing. */
DEAP_API int deap_trace_from_sim(const deap_sim_sample *samples, size_t n, deap_trace *out,
                                 deap_error *err);

/* Add seeded white Gaussian noise (standard deviations in A and V, >= 0) to the current and
 * voltage channels. Returns 0 or DEAP_EINVAL. */
DEAP_API int deap_trace_add_noise(deap_trace *trace, double current_sd_A, double voltage_sd_V,
                                  unsigned long seed, deap_error *err);

/* Read a trace CSV as deap_measure_read does (opt: shunt_ohm and columns; may be NULL), without
 * measuring it; state is NULL. */
DEAP_API int deap_trace_read(const char *path, const deap_measure_options *opt, deap_trace *out,
                             deap_error *err);

/* Write a trace CSV atomically: "time [s],voltage [V],current [A]" and, for a simulated trace,
 * the state columns after them ("phase [-],stretch [-],velocity [1/s],charge [C],capacitance
 * [F],field [V/m],stress [Pa],force [N],branch charge [C]"), which deap_measure_read ignores (note
 * "column N ignored"). overwrite 0 refuses an existing file. */
DEAP_API int deap_trace_write_csv(const char *path, const deap_trace *trace, int overwrite,
                                  deap_error *err);

#ifdef __cplusplus
}
#endif
#endif
