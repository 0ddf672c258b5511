/* bench.c: the time of one ${P}_sample() call on this machine (the estimator and the step).
 * Calls it 10^k times on one controller record (the measurements varied) and prints the
 * fastest mean time per call of five rounds, in microseconds. */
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
  ${real} y[${PU}_NY], v = 0;
${ref_decl}  ${P}_work work;
  ${P}_controller ctl;
  double best = 1e300, start, mean;
  long k, calls = 1;
  int round;
  memset(y, 0, sizeof y);
${ref_zero}  /* calls per round: enough for about 0.1 s */
  do {
    calls *= 10;
    ${P}_reset(&ctl, 0);
    start = now();
    for (k = 0; k < calls; ++k)
      ${P}_sample(&ctl, (${real})k * ${PU}_TS, y, ${ref_arg}${P}_p_default, ${PU}_TS, &v, &work);
  } while (now() - start < 0.02 && calls < 100000000L);
  for (round = 0; round < 5; ++round) {
    ${P}_reset(&ctl, 0);
    start = now();
    for (k = 0; k < calls; ++k) {
      y[0] = (${real})(1e-3 * (double)(k % 100));
      ${P}_sample(&ctl, (${real})k * ${PU}_TS, y, ${ref_arg}${P}_p_default, ${PU}_TS, &v, &work);
    }
    mean = (now() - start) / (double)calls;
    if (mean < best) best = mean;
  }
  printf("%.6g %ld %.17g\n", 1e6 * best, calls, (double)v);
  return 0;
}
