/* Private: the fit's problem (records -> blocks of residual rows), its two parameter coordinate
 * systems and the steps shared by the fit's modules:
 *   fit_problem.c  rows of each record, stress moments, the problem's build
 *   fit_eval.c     parameter maps u <-> physical, model evaluation, the solver's callbacks
 *   fit_start.c    linear solves: the Yeoh oracle, elastic and Prony starts (variable projection)
 *   fit_solve.c    one fit at a fixed number of Prony terms (starts, bounds held, restarts)
 *   fit_stats.c    covariance, identifiability, per-file statistics, the result's warnings
 *   fit_search.c   the term-count search, one term count per job, possibly on threads
 *   fit.c          options and the public entry deap_fit
 *
 * Parameters live in two coordinate systems:
 *  - physical p: C10, C20, C30 (Pa), g_1, tau_1 (s), ..., g_K, tau_K, sigma0 of each step record
 *    (Pa). Covariance, standard errors and the parameter file use these.
 *  - solver u: the same count, mapped so that every constraint holds by construction and the
 *    backends see an unconstrained, well-scaled problem:
 *      C_j = s_j u_j                      (s_j makes each column of the Jacobian O(|y|))
 *      g   = stick-breaking of sin^2(u)   (g_k >= 0, sum g_k <= 1, g_inf = 0 reachable at u = pi/2)
 *      ln tau_k = lo + (hi - lo)(1 + sin u)/2   (tau inside the window the data resolve)
 *      sigma0 = s u
 *    A parameter on a constraint shows as a vanishing derivative of the map; it is reported as
 *    "at bound" and not identifiable instead of being given a confident error bar. */
#ifndef DEAP_FIT_INTERNAL_H
#define DEAP_FIT_INTERNAL_H

#include "deapfit/fit.h"
#include "fit_fold.h"
#include "params_internal.h"
#include "internal.h"
#include "rowqr.h"

#include <stddef.h>

#define MAX_P DEAP_MAX_FIT_PARAMS
/* Rows of the compressed linear problem the solver sees (R C - z), and columns of the factor of
 * [basis | y] (rowqr.h) */
#define LINEAR_ROWS DEAP_YEOH_N
#define LINEAR_COLS (DEAP_YEOH_N + 1)
#ifndef M_PI
#define M_PI 3.14159265358979323846

#endif

/* One record's rows as they enter the fit. */
typedef struct block {
  const deap_record *rec;
  size_t n_hist;      /* rows of history simulated (compacted) */
  size_t n_res;       /* leading rows of that history that are residuals */
  size_t n_avail;     /* rows of the record's branch before a row cap (n_res < n_avail: downsampled) */
  double *t, *l, *y;  /* compacted rows: time (s), stretch, measured stress (Pa) */
  double *basis;      /* deap_fit_yeoh_linear only: n_res x 3 Yeoh regression basis */
  /* linear (purely hyperelastic) fits: the rows exist only as the QR factor of the unweighted
   * [basis | y] (rowqr.h); t, l, y and basis stay NULL */
  deap_rowqr *qr;
  double ymin, ymax, ymean, m2; /* stress over the rows used: extremes, mean, sum of squared
                                   deviations from the mean (Pa, Pa, Pa, Pa^2) */
  double weight;      /* 1/Pa */
  deap__shape shape;  /* the record's stretch history (fit_fold.h), for the fit's checks */
  int step;           /* relaxation record without stretch: P = sigma0 G(t) */
  int sigma_index;    /* physical index of sigma0 (step records) */
  size_t res_offset;
} block;

typedef struct problem {
  block *blocks;
  size_t n_blocks;
  size_t n_res;
  int use_C;          /* some record has stretch */
  int has_step;       /* some record is an ideal step (no stretch) */
  deap_slack slack;   /* the model of every record with a stretch history (model.h) */
  deap_formulation formulation;
  int qlv;            /* model has Prony terms (K > 0) */
  int linear;         /* purely hyperelastic, so linear in C: the solver sees the LINEAR_ROWS
                         rows of the compressed problem (factor lin) instead of n_res rows */
  deap_rowqr *lin;    /* linear fits: the weighted factor of every block's rows */
  int K;
  size_t n_p;
  double c_scale[DEAP_YEOH_N];
  double sigma_scale[DEAP_MAX_INPUTS];
  double ln_lo, ln_hi; /* log window of tau */
  /* parameters held on a constraint (see snap_to_bounds): the solver sees only the free ones */
  size_t n_free;
  int free_idx[MAX_P];
  double res_scale;     /* the solver sees res_scale * r: O(1) costs keep the backends'
                           absolute tests (GSL's gradient test) meaningful at any stress unit */
  double u_hold[MAX_P]; /* the full u vector; fixed entries keep their values here */
  /* stream (the default for an analytic Jacobian): the backends see the n_p + 1 rows
   * s [z; rho] and s [R M; 0] of the streaming QR factor Q^T [J | r] = [R z; 0 rho] of the
   * weighted physical Jacobian J and residuals r (rowqr.h), at the point fac_u (full u), instead
   * of the n_res rows: the same cost, gradient and J^T J, and no n_res x n_p Jacobian is stored.
   * Without it (a finite-difference Jacobian asked for) they see the n_res rows and Jphys. */
  int stream;
  deap_rowqr *fac;     /* qlv: the factor at fac_u (also the Prony start's scratch) */
  int fac_ok;          /* fac holds the evaluation at fac_u */
  double fac_u[MAX_P];
  double fac_ss[DEAP_MAX_INPUTS]; /* each block's unweighted sum of squared residuals there (Pa^2) */
  /* the lowest weighted cost (|r|^2 / 2) factored since deap__solve_from began, and the one
   * before it: the gain of the last step the backend accepted (steps are accepted only when
   * they lower the cost), for the settle rule of fit_solve.c */
  double best_cost, prev_best_cost;
  long passes;         /* evaluations of the factor (passes over every row) since the build */
  /* scratch */
  double *Jphys;       /* dense path only: n_res x n_p */
  double *Pblk;        /* max block history */
  double *Jblk;        /* max block history x (3 + 2K) */
  size_t max_hist;
} problem;

/* The best solution found at one term count. */
typedef struct candidate {
  int K;
  double u[MAX_P];
  double cost;
  deap_lsq_summary summary;
  int ok;
} candidate;

/* Index of g_k and tau_k in the parameter vectors (u and physical). */
static inline int deap__idx_g(const problem *pb, int k) { return (pb->use_C ? 3 : 0) + 2 * k; }
static inline int deap__idx_tau(const problem *pb, int k) { return deap__idx_g(pb, k) + 1; }

/* fit.c */
/* opt->max_rows_per_file with DEAP_MAX_ROWS_AUTO resolved: DEAP_MAX_ROWS_PRONY per file for the
 * term-count search (search nonzero), every row (0) for the fit that is the answer, which a
 * search's chosen count gets refitted on from the search's optimum. */
size_t deap__row_cap(const deap_fit_options *opt, int search);
/* deap_fit of files folded as they were read (fit_stream.c; see deap__problem_build_folded):
 * only a purely hyperelastic fit of every row, and one file unless opt->prediction_error is 0
 * (DEAP_EINVAL otherwise). */
int deap__fit_folded(const deap_record *const *shells, deap__folded *folded, size_t n_files,
                     const deap_fit_options *opt, deap_params *out, deap_error *err);

/* fit_problem.c */
/* Free the problem's buffers (safe on a zeroed or partly built problem). */
void deap__problem_free(problem *pb);
/* Chan, Golub & LeVeque's update: merge (n_b, mean_b, m2_b) into (n_a, mean_a, m2_a). */
void deap__merge_moments(double *n_a, double *mean_a, double *m2_a, double n_b, double mean_b,
                          double m2_b);
/* The rows of one record as the fit sees them. compress: a purely hyperelastic problem (K = 0)
 * is linear in C and is kept only as QR factors (the solver sees LINEAR_ROWS rows); without it
 * the rows and their Yeoh basis are stored (deap_fit_yeoh_linear). */
int deap__problem_build(const deap_record *const *recs, size_t n_recs, const deap_fit_options *opt,
                         int K, int compress, problem *pb, deap_error *err);
/* The purely hyperelastic problem of files whose rows were folded as they were read
 * (fit_stream.c): shells[b] is a record without arrays (path, sha256, kind, mode, n, peak) and
 * folded[b] its rows (taken, left flushed); weights and checks as deap__problem_build. */
int deap__problem_build_folded(const deap_record *const *shells, deap__folded *folded,
                               size_t n_recs, const deap_fit_options *opt, problem *pb,
                               deap_error *err);

/* fit_eval.c */
/* u -> material and sigma0 (physical). */
void deap__u_to_phys(const problem *pb, const double *u, deap_material *mat, double *sigma0);
/* Physical -> u (the inverse map). With `start` set, values are clamped strictly inside the
 * constraints so that no derivative of the map vanishes at a starting point; without it the map is
 * inverted exactly (a solution re-mapped after its terms were sorted). */
void deap__phys_to_u(const problem *pb, const deap_material *mat, const double *sigma0, double *u,
                      int start);
/* Weighted residuals and (if Jphys) the weighted physical Jacobian at a physical point. */
int deap__eval_phys(problem *pb, const deap_material *mat, const double *sigma0, double *r,
                     double *Jphys);
/* One pass over every block at a physical point: the streaming QR factor of the weighted
 * [Jphys | r] (n_p + 1 columns) into q, and each block's unweighted sum of squared residuals
 * (Pa^2) into ss. */
int deap__eval_factor(problem *pb, const deap_material *mat, const double *sigma0, deap_rowqr *q,
                      double *ss);
/* One pass over every block but `skip` (SIZE_MAX: none) at a physical point: block b's weighted
 * gradient J_b^T r_b in physical coordinates (1/2 |r_b|^2 differentiated; n_p doubles at
 * g + b n_p), its Gauss-Newton matrix J_b^T J_b (n_p^2 doubles at A + b n_p^2; A may be NULL)
 * and its unweighted sum of squared residuals (Pa^2) into ss[b]. Only pb's scratch (Pblk, Jblk)
 * is written, so copies of a problem that own their scratch may run it at once. */
int deap__eval_gradients(problem *pb, const deap_material *mat, const double *sigma0, size_t skip,
                         double *g, double *A, double *ss);
/* The factor of the weighted [Jphys | r] at solver point u in pb->fac (cached: no work when u is
 * the point it holds). */
int deap__factor_at(problem *pb, const double *u);
/* Rows of the problem the backends see: LINEAR_ROWS, n_p + 1 (stream) or n_res. */
size_t deap__solver_rows(const problem *pb);
/* The full u from the free parameters x (held ones from pb->u_hold). */
void deap__unpack(const problem *pb, const double *x, double *u);
/* The backends' callbacks (lsq.h) over the free parameters; user is the problem. */
int deap__fit_residual(const double *x, double *r, void *user);
int deap__fit_jacobian(const double *x, double *r, double *J, void *user);

/* fit_start.c */
/* One pass over the stretch rows: the start for the Yeoh constants that does not presume the
 * answer (the best neo-Hookean fit, C10 only, C20 = C30 = 0), and the column scales of C,
 * |y| / |basis column|, that make the solver's problem well scaled. */
void deap__elastic_start_and_scale(problem *pb, double C[3]);
/* Prony start for fixed relaxation times (variable projection): with the elastic shape C fixed,
 * the QLV stress is linear in (g_inf, g_1..g_K) up to the overall scale of C, so a non-negative
 * least-squares solve gives amplitudes a >= 0; then C <- C sum(a), g = a / sum(a). With several
 * records, a step record enters normalised by its first stress (its own sigma0 is a separate
 * scale). Returns the squared residual norm of that linear solve in *cost2 (may be NULL), and
 * the start in mat/sigma0 when they are not NULL. */
int deap__prony_linear_start(problem *pb, const deap_material *shape, const double *tau,
                              double *cost2, deap_material *mat, double *sigma0);
/* Variable projection over the relaxation times (Nelder-Mead, at most max_evals iterations):
 * tau in, refined in place. */
int deap__varpro_taus(problem *pb, const deap_material *shape, double *tau, int max_evals);
/* The solver's column scales: C's from the stretch rows, each step record's sigma0 from its
 * first stress. */
void deap__problem_scale(problem *pb);

/* fit_solve.c */
/* Solve from u (refined in place): a short first pass, then parameters on a constraint held
 * there and the rest solved again. */
int deap__solve_from(problem *pb, const deap_fit_options *opt, double *u, deap_lsq_summary *sum,
                      deap_error *err);
/* The best of opt->n_starts starts at the problem's K (one start without Prony terms). */
int deap__fit_fixed_K(problem *pb, const deap_fit_options *opt, const double Cstart[3],
                       candidate *best, deap_error *err);
/* AICc or BIC of a fit with cost = rss / 2 over n rows and k parameters. */
double deap__criterion_score(deap_criterion c, double cost, size_t n, size_t k);

/* fit_stats.c */
/* Append "; "-separated text to out->warnings (truncated when full). */
void deap__append_warning(deap_params *out, const char *fmt, ...) DEAP_PRINTF(2, 3);
/* Statistics and warnings of candidate c into out; DEAP_ENOCONV (out still filled) when the
 * solve did not converge. */
int deap__fit_finish(problem *pb, const deap_fit_options *opt, candidate *c, deap_params *out,
                  deap_error *err);


/* fit_search.c */
/* Fit K = kmin..kmax Prony terms (threads per opt->threads) and keep the best by opt->criterion
 * in *best; the candidates' scores go to out->prony_selection. */
int deap__term_search(const deap_record *const *records, size_t n_records,
                      const deap_fit_options *opt, int kmin, int kmax, const double Cstart[3],
                      candidate *best, deap_params *out, deap_error *err);

/* fit_cv.c */
/* The whole fit with the term count chosen by the worst leave-one-file-out prediction error
 * (DEAP_CRIT_CV) among kmin..kmax; out->prony_selection lists each count's CV error and AICc and
 * says whether AICc would choose the same count. */
int deap__fit_by_cv(const deap_record *const *records, size_t n_records,
                    const deap_fit_options *opt, int kmin, int kmax, deap_params *out,
                    deap_error *err);

#endif
