/* replay.c: run ${P}_step() over a recorded input sequence, to check a build.
 * stdin: one sample per line, "t x_1 ... x_n${ref_columns}".
 * stdout: one line per sample, "v xi_next_1 ... xi_next_m", printed with 17 digits.
 * The controller starts from ${P}_xi0 with the parameters ${P}_p_default. */
#include <stdio.h>
#include <string.h>
#include "${P}.h"

#define NIN (1 + ${PU}_N + ${nr_in})

int main(void) {
  double in[NIN];
  ${real} rin[NIN], xi[${PU}_NXI], xi_next[${PU}_NXI], v;
  ${P}_work work;
  int i;
  memcpy(xi, ${P}_xi0, sizeof xi);
  for (;;) {
    for (i = 0; i < NIN; ++i)
      if (scanf("%lf", &in[i]) != 1) return i == 0 ? 0 : 2;
    for (i = 0; i < NIN; ++i) rin[i] = (${real})in[i];
    if (${P}_step(rin[0], rin + 1, xi, ${r_arg}${P}_p_default, ${PU}_TS, &v, xi_next, &work) != 0)
      return 1;
    printf("%.17g", (double)v);
    for (i = 0; i < ${PU}_NXI; ++i) printf(" %.17g", (double)xi_next[i]);
    printf("\n");
    memcpy(xi, xi_next, sizeof xi);
  }
}
