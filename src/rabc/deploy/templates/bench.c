/* bench.c: the time of one ${P}_step() call on this machine.
 * Calls the step 10^k times in a closed chain (xi_next fed back, the state varied) and
 * prints the fastest mean time per call of five rounds, in microseconds. */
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
  long k, calls = 1;
  int round;
  memset(x, 0, sizeof x);
${ref_zero}  /* calls per round: enough for about 0.1 s */
  do {
    calls *= 10;
    memcpy(xi, ${P}_xi0, sizeof xi);
    start = now();
    for (k = 0; k < calls; ++k) {
      ${P}_step((${real})k * ${PU}_TS, x, xi, ${ref_arg}${P}_p_default, ${PU}_TS, &v, xi_next, &work);
      memcpy(xi, xi_next, sizeof xi);
    }
  } while (now() - start < 0.02 && calls < 100000000L);
  for (round = 0; round < 5; ++round) {
    memcpy(xi, ${P}_xi0, sizeof xi);
    start = now();
    for (k = 0; k < calls; ++k) {
      x[0] = (${real})(1e-3 * (double)(k % 100));
      ${P}_step((${real})k * ${PU}_TS, x, xi, ${ref_arg}${P}_p_default, ${PU}_TS, &v, xi_next, &work);
      memcpy(xi, xi_next, sizeof xi);
    }
    mean = (now() - start) / (double)calls;
    if (mean < best) best = mean;
  }
  printf("%.6g %ld %.17g\n", 1e6 * best, calls, (double)v);
  return 0;
}
