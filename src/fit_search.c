/* The term-count search: each candidate number of Prony terms is one job (its own problem and
 * log), run on threads, and the results are taken in K order. */
#define _POSIX_C_SOURCE 200809L /* open_memstream, sysconf */
#include "fit_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>
#include <unistd.h>

/* Everything one candidate term count needs and gives back. A job touches only its own problem
 * and output (the records are read-only), so jobs run on threads; its log goes to a memory
 * stream that the caller prints in K order, so output does not depend on the thread count. */
typedef struct k_job {
  const deap_record *const *records;
  size_t n_records;
  const deap_fit_options *opt;
  const double *Cstart;
  int K;
  int rc;           /* 0, or the build or fit failure */
  int build_failed; /* the problem could not be built (K not possible) */
  int judge;        /* a search over several counts: judge the candidate's eligibility */
  deap_error err;
  candidate c;
  size_t n_res, n_p;
  char why[200];    /* empty: eligible; else why the candidate is set aside (term_eligibility) */
  char *log;        /* malloc'd text (opt->log set), or NULL */
  size_t log_len;
} k_job;

/* Whether a fitted candidate's terms are ones the data support; why it is not, in why (empty when
 * it is). Set aside: a term flagged not identifiable, two terms on one time constant (shared tau,
 * both on a bound included), a g_k whose largest stress contribution g_k max|P| is below the fit's
 * RMS residual. The fastest term on the window's lower bound is an honest data limit (the
 * relaxation faster than the window is not resolved): its flags are allowed, with the warning
 * deap__fit_finish gives it. st: the candidate's statistics (deap__fit_finish). */
static void term_eligibility(const problem *pb, const deap_params *st, char *why, size_t n) {
  why[0] = '\0';
  const deap_material *m = &st->material;
  double ymax = 0;
  for (size_t b = 0; b < pb->n_blocks; b++) {
    const double a = fmax(fabs(pb->blocks[b].ymax), fabs(pb->blocks[b].ymin));
    ymax = a > ymax ? a : ymax;
  }
  for (int k = 0; k < pb->K; k++) {
    const int ig = deap__idx_g(pb, k), it = deap__idx_tau(pb, k);
    const int fastest_on_lo = k == 0 && st->at_bound[it] && fabs(log(m->tau[0]) - pb->ln_lo) < 1e-6;
    if (m->g[k] * ymax < st->rms_Pa) {
      snprintf(why, n, "g_%d = %.3g: its largest stress %.3g Pa is below the RMS residual %.3g Pa",
               k + 1, m->g[k], m->g[k] * ymax, st->rms_Pa);
      return;
    }
    if (k > 0 && fabs(log(m->tau[k]) - log(m->tau[k - 1])) < 1e-3) {
      snprintf(why, n, "tau_%d and tau_%d share %.4g s%s", k, k + 1, m->tau[k],
               st->at_bound[it] ? " (a bound)" : "");
      return;
    }
    if (!fastest_on_lo && (!st->identifiable[ig] || !st->identifiable[it])) {
      snprintf(why, n, "%s flagged not identifiable%s", st->identifiable[ig] ? st->names[it] : st->names[ig],
               st->at_bound[it] ? " (tau on a bound)" : "");
      return;
    }
  }
}

/* The candidate's statistics at its optimum and its eligibility (term_eligibility) in j->why. */
static void judge_candidate(problem *pb, const deap_fit_options *o, k_job *j) {
  deap_params *st = deap_params_alloc();
  if (!st) {
    snprintf(j->why, sizeof j->why, "out of memory for its statistics");
    return;
  }
  candidate c = j->c;
  deap_error e;
  const int rc = deap__fit_finish(pb, o, &c, st, &e);
  if (rc && rc != DEAP_ENOCONV) snprintf(j->why, sizeof j->why, "no statistics (%.150s)", e.message);
  else if (!st->has_covariance) snprintf(j->why, sizeof j->why, "no covariance");
  else term_eligibility(pb, st, j->why, sizeof j->why);
  deap_params_free(st);
}

static int run_k_job(void *arg) {
  k_job *j = arg;
  deap_fit_options o = *j->opt;
  o.progress = NULL; /* the caller reports progress, from its own thread */
  FILE *logf = o.log ? open_memstream(&j->log, &j->log_len) : NULL;
  o.log = logf;
  deap_error_clear(&j->err);
  problem pb;
  j->rc = deap__problem_build(j->records, j->n_records, &o, j->K, 1, &pb, &j->err);
  if (j->rc) {
    j->build_failed = 1;
  } else {
    deap__problem_scale(&pb);
    j->rc = deap__fit_fixed_K(&pb, &o, j->Cstart, &j->c, &j->err);
    if (!j->rc && j->judge && j->K > 0) judge_candidate(&pb, &o, j);
    j->n_res = pb.n_res;
    j->n_p = pb.n_p;
  }
  deap__problem_free(&pb);
  if (logf) fclose(logf);
  return 0;
}

/* Run jobs[0..n) on up to `threads` threads (the calling one included); 1 = in order here. */
static void run_k_jobs(k_job *jobs, int n, int threads) {
  thrd_t tid[DEAP_MAX_PRONY + 1];
  int started[DEAP_MAX_PRONY + 1] = {0};
  for (int i = 1; i < n && threads > 1; i++) started[i] = thrd_create(&tid[i], run_k_job, &jobs[i]) == thrd_success;
  run_k_job(&jobs[0]);
  for (int i = 1; i < n; i++) {
    if (started[i]) thrd_join(tid[i], NULL);
    else run_k_job(&jobs[i]); /* one thread, or a thread could not be started */
  }
}

static int default_threads(void) {
  const long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n < 1 ? 1 : n > DEAP_MAX_PRONY ? DEAP_MAX_PRONY : (int)n;
}


/* Where the search stands after a term count's result has been taken. */
typedef enum search_state {
  SEARCH_GOING = 0, /* take the next term count */
  SEARCH_STOPPED,   /* the candidates end here (a K not possible, or two K that did not improve) */
  SEARCH_FAILED     /* the fit fails: the first K could not be built, or a fixed K failed */
} search_state;

/* The search's running state: the best candidate so far and the selection text in out. */
typedef struct search {
  const deap_fit_options *opt;
  int kmin, kmax;
  candidate best;          /* the best eligible candidate so far */
  double best_score;
  candidate best_any;      /* the best candidate, eligible or not (stopping rule, fallback) */
  double best_any_score;
  int any, any_eligible, rc_last, worse;
  search_state state;
  char *sel;       /* out->prony_selection */
  size_t sel_size, len;
} search;

static const char *criterion_name(deap_criterion c) { return c == DEAP_CRIT_BIC ? "BIC" : "AICc"; }

/* Take one job's result in K order: keep it if its score is the best, and decide whether the
 * search goes on. */
static void take_job(search *s, k_job *j, deap_error *err) {
  const deap_fit_options *opt = s->opt;
  const int K = j->K;
  if (j->log && opt->log) fwrite(j->log, 1, j->log_len, opt->log);
  if (j->build_failed) {
    if (!s->any) {
      if (err) *err = j->err;
      s->rc_last = j->rc;
      s->state = SEARCH_FAILED;
      return;
    }
    /* more terms than the rows or the parameter table allow: the candidates end here */
    if (s->len + 64 < s->sel_size)
      s->len += (size_t)snprintf(s->sel + s->len, s->sel_size - s->len,
                                 ", K=%d not possible (%.120s)", K, j->err.message);
    s->state = SEARCH_STOPPED;
    return;
  }
  if (j->rc) {
    s->rc_last = j->rc;
    if (err) *err = j->err;
    if (s->kmin == s->kmax) s->state = SEARCH_FAILED;
    return;
  }
  const candidate *c = &j->c;
  const double score = deap__criterion_score(opt->criterion, c->cost, j->n_res, j->n_p);
  if (s->kmin != s->kmax && s->len + 64 < s->sel_size)
    s->len += (size_t)snprintf(s->sel + s->len, s->sel_size - s->len, "%sK=%d %s=%.6g%s%s%s",
                               s->len ? ", " : "", K, criterion_name(opt->criterion), score,
                               j->why[0] ? " set aside (" : "", j->why, j->why[0] ? ")" : "");
  if (opt->log)
    fprintf(opt->log, "K=%d: cost %.9g, %s %.6g%s%s\n", K, c->cost, criterion_name(opt->criterion),
            score, j->why[0] ? ", set aside: " : "", j->why);
  if (score < s->best_any_score) {
    s->best_any_score = score;
    s->best_any = *c;
  }
  if (!j->why[0] && score < s->best_score) {
    s->best_score = score;
    s->best = *c;
    s->any_eligible = 1;
    s->worse = 0;
  } else {
    s->worse++; /* set aside, or no better than the best eligible count */
  }
  s->any = 1;
  if (s->worse >= 2) {
    /* two more terms in a row did not pay for themselves or were set aside: larger K will not
     * do better (an unsupported term stays unsupported with more terms beside it) */
    if (s->len + 64 < s->sel_size)
      s->len += (size_t)snprintf(s->sel + s->len, s->sel_size - s->len,
                                 ", stopped (K=%d and K=%d did not improve on an eligible count)",
                                 K - 1, K);
    s->state = SEARCH_STOPPED;
  }
}

int deap__term_search(const deap_record *const *records, size_t n_records,
                      const deap_fit_options *opt, int kmin, int kmax, const double Cstart[3],
                      candidate *best, deap_params *out, deap_error *err) {
  search s = {.opt = opt, .kmin = kmin, .kmax = kmax, .best = {.ok = 0}, .best_score = INFINITY,
              .best_any_score = INFINITY,
              .state = SEARCH_GOING, .sel = out->prony_selection,
              .sel_size = sizeof out->prony_selection};
  out->prony_selection[0] = '\0';
  /* Term counts are fitted `threads` at a time; results are taken in K order with the same
   * stopping rule as one at a time, so the answer and the log do not depend on the thread count
   * (a batch may fit a K the rule then never looks at). */
  int threads = opt->threads > 0 ? opt->threads : default_threads();
  if (threads > kmax - kmin + 1) threads = kmax - kmin + 1;
  for (int K0 = kmin, nj = 0; K0 <= kmax && s.state == SEARCH_GOING; K0 += nj) {
    if (opt->progress && opt->progress("fitting Prony terms", (double)(K0 - kmin) / (kmax - kmin + 1),
                                       opt->progress_data))
      return DEAP_FAIL(err, DEAP_ECANCELED, "the fit was cancelled by its progress callback");
    k_job jobs[DEAP_MAX_PRONY + 1];
    /* no more counts than the stopping rule may still look at: after one count that did not
     * improve, the next decides whether the search goes on */
    nj = kmax - K0 + 1 < threads ? kmax - K0 + 1 : threads;
    if (nj > 2 - s.worse) nj = 2 - s.worse;
    for (int i = 0; i < nj; i++)
      jobs[i] = (k_job){.records = records, .n_records = n_records, .opt = opt, .Cstart = Cstart,
                        .K = K0 + i, .judge = kmin != kmax};
    run_k_jobs(jobs, nj, threads);
    for (int i = 0; i < nj; i++)
      if (s.state == SEARCH_GOING) take_job(&s, &jobs[i], err); /* else fitted ahead, not needed */
    for (int i = 0; i < nj; i++) free(jobs[i].log);
  }
  if (s.state == SEARCH_FAILED) return s.rc_last;
  if (!s.any) return s.rc_last ? s.rc_last : DEAP_ESOLVER;
  if (!s.any_eligible && kmin != kmax) {
    /* every count was set aside: the lowest score, with the flags its statistics will carry */
    s.best = s.best_any;
    if (s.len + 80 < s.sel_size)
      s.len += (size_t)snprintf(s.sel + s.len, s.sel_size - s.len,
                                "; no count was eligible: the lowest %s is kept, flags and all",
                                criterion_name(opt->criterion));
  }
  *best = kmin == kmax ? s.best_any : s.best;
  return DEAP_OK;
}
