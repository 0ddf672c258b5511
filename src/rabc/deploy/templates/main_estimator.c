/* main.c: a control loop every ${PU}_TS s (from ${Ts_source}) around ${P}_sample(), which
 * reads the measured outputs and runs the estimator inside.
 * Replace read_outputs(), apply_command() and wait_for_next_tick() with the rig's I/O and timer.
 * Build: make example   (or: cc -std=c99 -O2 main.c ${objs} -lm) */
#include <stdio.h>
#include <string.h>
#include "${P}.h"

/* The measured outputs at t (here: a stub that reads zeros). */
static void read_outputs(${real} t, ${real} y[${PU}_NY]) {
  int i;
  for (i = 0; i < ${PU}_NY; ++i) y[i] = 0 * t;
}
${ref_stub}
/* Send the command to the actuator (here: nothing). */
static void apply_command(${real} v) { (void)v; }

/* Block until the next sample instant (here: return at once). */
static void wait_for_next_tick(void) { }

int main(void) {
  ${real} y[${PU}_NY], v = 0;
${ref_decl}  ${P}_work work;
  ${P}_controller ctl;
  long k, samples = ${samples}; /* one second of samples */
  ${P}_reset(&ctl, 0); /* the controller starts at time 0 of this loop's clock */
  for (k = 0; k < samples; ++k) {
    ${real} t = (${real})k * ${PU}_TS;
    read_outputs(t, y);
${ref_read}    if (${P}_sample(&ctl, t, y, ${ref_arg}${P}_p_default, ${PU}_TS, &v, &work) != 0) {
      fprintf(stderr, "${P}_sample failed at t = %g\n", (double)t);
      return 1;
    }
    apply_command(v);
    wait_for_next_tick();
  }
  printf("%ld samples, last command v = %.6g\n", samples, (double)v);
  return 0;
}
