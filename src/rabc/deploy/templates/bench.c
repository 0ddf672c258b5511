/* bench.c: the time of one ${P}_step() call on this machine.
 * Calls the step 10^k times in a closed chain (xi_next fed back, the state varied) and
 * prints the fastest mean time per call of five rounds, in microseconds, the calls per round,
 * the last command and the number of calls that failed (a step that does not return
 * ${PU}_OK leaves xi as it was). Exits with 1 when any call failed: the time is then that of
 * refused steps, not of the controller. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <string.h>
#include <time.h>
#include "${P}.h"

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(void) {
  ${real} x[${PU}_N], xi[${PU}_NXI], xi_next[${PU}_NXI], v = 0;
${ref_decl}  ${P}_work work;
  double best = 1e300, start, mean;
  long k, calls = 1, failed = 0, timed = 0;
  int round;
  memset(x, 0, sizeof x);
${ref_zero}  /* calls per round: enough for about 0.1 s */
  do {
    calls *= 10;
    memcpy(xi, ${P}_xi0, sizeof xi);
    start = now();
    for (k = 0; k < calls; ++k) {
      if (${P}_step((${real})k * ${PU}_TS, x, xi, ${ref_arg}${P}_p_default, ${PU}_TS, &v, xi_next,
                  &work) == ${PU}_OK)
        memcpy(xi, xi_next, sizeof xi);
    }
  } while (now() - start < 0.02 && calls < 100000000L);
  for (round = 0; round < 5; ++round) {
    memcpy(xi, ${P}_xi0, sizeof xi);
    start = now();
    for (k = 0; k < calls; ++k) {
      x[0] = (${real})(1e-3 * (double)(k % 100));
      if (${P}_step((${real})k * ${PU}_TS, x, xi, ${ref_arg}${P}_p_default, ${PU}_TS, &v, xi_next,
                    &work) == ${PU}_OK)
        memcpy(xi, xi_next, sizeof xi);
      else
        ++failed;
    }
    timed += calls;
    mean = (now() - start) / (double)calls;
    if (mean < best) best = mean;
  }
  printf("%.6g %ld %.17g %ld\n", 1e6 * best, calls, (double)v, failed);
  if (failed) {
    fprintf(stderr, "bench: %ld of %ld timed calls of ${P}_step failed\n", failed, timed);
    return 1;
  }
  return 0;
}
