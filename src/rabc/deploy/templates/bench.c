/* bench.c: the time of one ${P}_${bench_call}() call on this machine${est_bench}.
 * Calls the ${bench_call} 10^k times in a closed chain (${bench_chain}) and
 * prints the fastest mean time per call of five rounds, in microseconds, the calls per round,
 * the last command and the number of calls that failed (a ${bench_call} that does not return
 * ${PU}_OK leaves ${bench_kept} as it was). Exits with 1 when any call failed: the time is then that of
 * refused ${bench_call}s, not of the controller. */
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
  ${real} ${in_name}[${in_size}]${bench_vars}, v = 0;
${ref_decl}  ${P}_work work;${est_bench_ctl}
  double best = 1e300, start, mean;
  long k, calls = 1, failed = 0, timed = 0;
  int round;
  memset(${in_name}, 0, sizeof ${in_name});
${ref_zero}  /* calls per round: enough for about 0.1 s */
  do {
    calls *= 10;
    ${bench_reset}
    start = now();
    for (k = 0; k < calls; ++k) {
${bench_warm}
    }
  } while (now() - start < 0.02 && calls < 100000000L);
  for (round = 0; round < 5; ++round) {
    ${bench_reset}
    start = now();
    for (k = 0; k < calls; ++k) {
      ${in_name}[0] = (${real})(1e-3 * (double)(k % 100));
${bench_timed}
    }
    timed += calls;
    mean = (now() - start) / (double)calls;
    if (mean < best) best = mean;
  }
  printf("%.6g %ld %.17g %ld\n", 1e6 * best, calls, (double)v, failed);
  if (failed) {
    fprintf(stderr, "bench: %ld of %ld timed calls of ${P}_${bench_call} failed\n", failed, timed);
    return 1;
  }
  return 0;
}
