/* replay.c: run ${P}_sample() over a recorded ${replay_what}, to check a build.
 * usage: replay [t0]   (the time origin of ${P}_reset, default 0)
 * stdin: one sample per line, "t ${in_columns}${ref_columns}"${est_replay_in}.
 * stdout: one line per sample, "v xi_next_1 ... xi_next_m${est_replay_out}", printed with 17 digits.
 * The controller starts from ${P}_reset(&ctl, t0) (the state ${P}_xi0${est_replay_s0}) with the parameters
 * ${P}_p_default. */
#include <stdio.h>
#include <stdlib.h>
#include "${P}.h"

#define NIN (1 + ${in_size} + ${nr_in})

int main(int argc, char **argv) {
  double in[NIN];
  ${real} rin[NIN], v;
  ${P}_work work;
  ${P}_controller ctl;
  int i;
  ${P}_reset(&ctl, argc > 1 ? (${real})strtod(argv[1], NULL) : 0);
  for (;;) {
    for (i = 0; i < NIN; ++i)
      if (scanf("%lf", &in[i]) != 1) return i == 0 ? 0 : 2;
    for (i = 0; i < NIN; ++i) rin[i] = (${real})in[i];
    if (${P}_sample(&ctl, rin[0], rin + 1, ${r_arg}${P}_p_default, ${PU}_TS, &v, &work) != 0)
      return 1;
    printf("%.17g", (double)v);
    for (i = 0; i < ${PU}_NXI; ++i) printf(" %.17g", (double)ctl.xi[i]);${est_replay_print}
    printf("\n");
  }
}
