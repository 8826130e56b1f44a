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
  deap_error err;
  candidate c;
  size_t n_res, n_p;
  char *log;        /* malloc'd text (opt->log set), or NULL */
  size_t log_len;
} k_job;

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
  candidate best;
  double best_score;
  int any, rc_last, worse;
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
    s->len += (size_t)snprintf(s->sel + s->len, s->sel_size - s->len, "%sK=%d %s=%.6g",
                               s->len ? ", " : "", K, criterion_name(opt->criterion), score);
  if (opt->log)
    fprintf(opt->log, "K=%d: cost %.9g, %s %.6g\n", K, c->cost, criterion_name(opt->criterion), score);
  if (score < s->best_score) {
    s->best_score = score;
    s->best = *c;
    s->worse = 0;
  } else {
    s->worse++;
  }
  s->any = 1;
  if (s->worse >= 2) {
    /* two more terms in a row did not pay for themselves: larger K will not either */
    if (s->len + 48 < s->sel_size)
      s->len += (size_t)snprintf(s->sel + s->len, s->sel_size - s->len,
                                 ", stopped (K=%d and K=%d did not improve)", K - 1, K);
    s->state = SEARCH_STOPPED;
  }
}

int deap__term_search(const deap_record *const *records, size_t n_records,
                      const deap_fit_options *opt, int kmin, int kmax, const double Cstart[3],
                      candidate *best, deap_params *out, deap_error *err) {
  search s = {.opt = opt, .kmin = kmin, .kmax = kmax, .best = {.ok = 0}, .best_score = INFINITY,
              .state = SEARCH_GOING, .sel = out->prony_selection,
              .sel_size = sizeof out->prony_selection};
  out->prony_selection[0] = '\0';
  /* Term counts are fitted `threads` at a time; results are taken in K order with the same
   * stopping rule as one at a time, so the answer and the log do not depend on the thread count
   * (a batch may fit a K the rule then never looks at). */
  int threads = opt->threads > 0 ? opt->threads : default_threads();
  if (threads > kmax - kmin + 1) threads = kmax - kmin + 1;
  for (int K0 = kmin; K0 <= kmax && s.state == SEARCH_GOING; K0 += threads) {
    if (opt->progress && opt->progress("fitting Prony terms", (double)(K0 - kmin) / (kmax - kmin + 1),
                                       opt->progress_data))
      return DEAP_FAIL(err, DEAP_ECANCELED, "the fit was cancelled by its progress callback");
    k_job jobs[DEAP_MAX_PRONY + 1];
    const int nj = kmax - K0 + 1 < threads ? kmax - K0 + 1 : threads;
    for (int i = 0; i < nj; i++)
      jobs[i] = (k_job){.records = records, .n_records = n_records, .opt = opt, .Cstart = Cstart,
                        .K = K0 + i};
    run_k_jobs(jobs, nj, threads);
    for (int i = 0; i < nj; i++)
      if (s.state == SEARCH_GOING) take_job(&s, &jobs[i], err); /* else fitted ahead, not needed */
    for (int i = 0; i < nj; i++) free(jobs[i].log);
  }
  if (s.state == SEARCH_FAILED) return s.rc_last;
  if (!s.any) return s.rc_last ? s.rc_last : DEAP_ESOLVER;
  *best = s.best;
  return DEAP_OK;
}
