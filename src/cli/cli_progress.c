/* Progress on stderr: stage, share done and an estimate of the time left, for the stages that
 * can take over a second. On by default when stderr is a terminal (one line rewritten in place),
 * forced by --progress (then whole lines: the start of a stage, each further tenth, its end),
 * silenced by --quiet. The library reports through deap_progress_fn; only this file draws. */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, fileno */
#include "cli.h"

#include <math.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* The CLI's one progress line (the process has one stderr; the library calls back from the
 * calling thread only). */
static struct {
  int on, tty, shown;
  char stage[96];
  struct timespec start;
  int last_tenth;
} state;

static double since(const struct timespec *a) {
  struct timespec b;
  clock_gettime(CLOCK_MONOTONIC, &b);
  return (double)(b.tv_sec - a->tv_sec) + 1e-9 * (double)(b.tv_nsec - a->tv_nsec);
}

void cli_progress_setup(int *argc, char **argv) {
  int quiet = 0, force = 0, n = 1;
  for (int i = 1; i < *argc; i++) {
    if (!strcmp(argv[i], "--quiet")) quiet = 1;
    else if (!strcmp(argv[i], "--progress")) force = 1;
    else argv[n++] = argv[i];
  }
  argv[n] = NULL;
  *argc = n;
  state.tty = isatty(fileno(stderr));
  state.on = !quiet && (force || state.tty);
  /* stdout in whole lines, so that the report and stderr never share a line in a pipe */
  setvbuf(stdout, NULL, _IOLBF, 0);
}

int cli_progress_on(void) { return state.on; }
void cli_progress_off(void) { state.on = 0; }

void cli_progress_end(void) {
  if (!state.on || !state.shown) return;
  if (state.tty) fprintf(stderr, "\r\033[K");
  fflush(stderr);
  state.shown = 0;
  state.stage[0] = '\0';
}

/* Start stage unless it is the one shown: the last one's end on a line of its own (lines). */
static void begin(const char *stage) {
  if (!strcmp(stage, state.stage)) return;
  if (state.shown && !state.tty) fprintf(stderr, "deapfit: %s: done in %.1f s\n", state.stage, since(&state.start));
  cli_progress_end();
  snprintf(state.stage, sizeof state.stage, "%s", stage);
  clock_gettime(CLOCK_MONOTONIC, &state.start);
  state.last_tenth = -1;
}

void cli_progress_count(const char *stage, size_t done) {
  if (!state.on) return;
  fflush(stdout);
  begin(stage);
  if (state.tty) fprintf(stderr, "\r\033[Kdeapfit: %s: %zu done (%.0f s)", stage, done, since(&state.start));
  else if (done == 0) fprintf(stderr, "deapfit: %s ...\n", stage);
  state.shown = 1;
  fflush(stderr);
}

int cli_progress(const char *stage, double fraction, void *user) {
  (void)user;
  if (!state.on) return 0;
  fflush(stdout);
  begin(stage);
  const double t = since(&state.start);
  char left[64] = "";
  if (fraction > 0.02 && fraction < 1 && t > 0.5)
    snprintf(left, sizeof left, ", about %.0f s left", ceil(t * (1 - fraction) / fraction));
  if (state.tty) {
    fprintf(stderr, "\r\033[Kdeapfit: %s %3.0f%% (%.0f s%s)", stage, 100 * fraction, t, left);
    state.shown = 1;
  } else {
    const int tenth = (int)floor(10 * fraction + 1e-9);
    if (tenth != state.last_tenth && fraction < 1) {
      fprintf(stderr, "deapfit: %s %3.0f%% (%.1f s%s)\n", stage, 100 * fraction, t, left);
      state.last_tenth = tenth;
      state.shown = 1;
    }
    if (fraction >= 1) {
      fprintf(stderr, "deapfit: %s: done in %.1f s\n", stage, t);
      state.shown = 0;
      state.stage[0] = '\0';
    }
  }
  if (fraction >= 1 && state.tty) cli_progress_end();
  fflush(stderr);
  return 0;
}
