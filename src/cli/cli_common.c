/* Shared argument helpers of the command line: option values, exit codes, signals and the output checks. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"

#include <ctype.h>
#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>

int cli_record_at_rate(deap_record **rec, double rate, deap_error *err) {
  const deap_record *r = *rec;
  if (r->time || !(rate > 0) || !r->stretch) return DEAP_OK;
  double *t = malloc((r->n ? r->n : 1) * sizeof *t);
  if (!t) {
    deap_error_clear(err);
    snprintf(err->message, sizeof err->message, "out of memory");
    return err->code = DEAP_ENOMEM;
  }
  t[0] = 0;
  for (size_t i = 1; i < r->n; i++)
    t[i] = t[i - 1] + fmax(fabs(r->stretch[i] - r->stretch[i - 1]) / rate, 1e-9);
  deap_record *out = NULL;
  const int rc = deap_record_from_arrays(r->path, r->kind, r->mode, r->n, t, r->stretch, r->stress,
                                         &out, err);
  free(t);
  if (rc) return rc;
  /* the same file: its digest and line numbers, what the reader noted, and the rate */
  memcpy(out->sha256, r->sha256, sizeof out->sha256);
  if (out->line && r->line) memcpy(out->line, r->line, r->n * sizeof *out->line);
  char note[96];
  snprintf(note, sizeof note, "%stime from --stretch-rate %g 1/s (no time column)",
           r->notes[0] ? "; " : "", rate);
  memcpy(out->notes, r->notes, sizeof out->notes);
  const size_t used = strlen(out->notes);
  if (used + strlen(note) < sizeof out->notes) memcpy(out->notes + used, note, strlen(note) + 1);
  deap_record_free(*rec);
  *rec = out;
  return DEAP_OK;
}

int cli_read_set(const char *path, const deap_read_options *o, double rate, deap_record ***recs,
                 size_t *n, deap_error *err) {
  int rc = deap_record_read_set(path, o, recs, n, err);
  for (size_t i = 0; !rc && i < *n; i++) rc = cli_record_at_rate(&(*recs)[i], rate, err);
  if (rc) {
    deap_record_set_free(*recs, *n);
    *recs = NULL;
    *n = 0;
  }
  return rc;
}

int cli_append_set(const char *path, const deap_read_options *o, double rate,
                   deap_record ***recs, size_t *n, deap_error *err) {
  deap_record **set = NULL;
  size_t k = 0;
  int rc = cli_read_set(path, o, rate, &set, &k, err);
  if (rc) return rc;
  deap_record **grown = realloc(*recs, (*n + k) * sizeof *grown);
  if (!grown) {
    deap_record_set_free(set, k);
    deap_error_clear(err);
    snprintf(err->message, sizeof err->message, "out of memory");
    return err->code = DEAP_ENOMEM;
  }
  memcpy(grown + *n, set, k * sizeof *set);
  free(set);
  *recs = grown;
  *n += k;
  return DEAP_OK;
}

/* The library names its own options ("option area_m2"); the command line adds its flag. */
static const struct {
  const char *option, *flag;
} option_flags[] = {
    {"gauge_length_m", "--gauge-length MM"}, {"area_m2", "--area MM2"},
    {"allow_compression", "--allow-compression"}, {"allow_nonrelaxing", "--allow-nonrelaxing"},
    {"prony_terms", "--prony-terms N|auto"}, {"overwrite", "--force"},
    {"stretch_max", "--stretch-max"}, {"rate", "--rate"}, {"ramp_time", "--ramp-time"},
    {"hold_time", "--hold-time"}, {"n_cycles", "--cycles"}, {"n_points", "--points"},
    {"noise_rel", "--noise-rel"},
};

/* Append " (command line: FLAG, ...)" for each "option NAME" in msg, once per flag. */
static void append_flags(const char *msg, char *out, size_t n) {
  const char *sep = " (command line: ";
  for (size_t i = 0; i < sizeof option_flags / sizeof option_flags[0]; i++) {
    const size_t len = strlen(option_flags[i].option);
    for (const char *s = strstr(msg, "option "); s; s = strstr(s + 1, "option ")) {
      const char *name = s + strlen("option ");
      if (strncmp(name, option_flags[i].option, len) || isalnum((unsigned char)name[len]) ||
          name[len] == '_')
        continue;
      const size_t used = strlen(out);
      snprintf(out + used, n - used, "%s%s", sep, option_flags[i].flag);
      sep = ", ";
      break;
    }
  }
  if (*sep == ',') {
    const size_t used = strlen(out);
    snprintf(out + used, n - used, ")");
  }
}

void cli_print_error(const deap_error *err) {
  char buf[2048], flags[256] = "";
  append_flags(err->message, flags, sizeof flags);
  cli_progress_end();
  fprintf(stderr, "deapfit: %s%s\n", deap_error_format(err, buf, sizeof buf), flags);
}

int cli_exit_for(int status, int step_code) {
  if (status == DEAP_EEXIST || status == DEAP_EIO) return CLI_EOUTPUT;
  if (status == DEAP_ENOMEM) return CLI_ENOMEM;
  return step_code;
}

/* ---- signals: no temporary file outlives the process ---- */

static volatile sig_atomic_t child_pid; /* a batch's running fit, to pass the signal on */

void cli_set_child(long pid) { child_pid = (sig_atomic_t)pid; }

/* Async-signal-safe only: pass the signal to a running batch fit, remove the temporaries, then
 * die of the same signal (the handler is reset on entry), so the caller sees the conventional
 * status (128 + N in a shell: 130 for SIGINT, 143 for SIGTERM). */
static void on_fatal_signal(int sig) {
  if (child_pid > 0) kill((pid_t)child_pid, sig);
  deap_atomic_cleanup_signal_safe();
  raise(sig); /* blocked until the handler returns, then delivered with the default action */
}

void cli_install_signal_cleanup(void) {
  static const int fatal[] = {SIGHUP, SIGINT,  SIGQUIT, SIGTERM,  SIGPIPE,
                              SIGALRM, SIGUSR1, SIGUSR2, SIGXCPU, SIGVTALRM};
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_fatal_signal;
  sa.sa_flags = SA_RESETHAND;
  sigfillset(&sa.sa_mask);
  for (size_t i = 0; i < sizeof fatal / sizeof fatal[0]; i++) {
    struct sigaction old;
    /* a signal the caller ignores (nohup, a background job) stays ignored */
    if (sigaction(fatal[i], NULL, &old) == 0 && old.sa_handler != SIG_IGN) sigaction(fatal[i], &sa, NULL);
  }
  /* past a file-size limit (ulimit -f) write() fails with EFBIG and the writer cleans up and
   * reports "File too large", instead of the process dying with its temporary on disk */
  signal(SIGXFSZ, SIG_IGN);
}

int cli_out_of_memory(void) {
  fprintf(stderr, "deapfit: out of memory\n");
  return CLI_ENOMEM;
}
