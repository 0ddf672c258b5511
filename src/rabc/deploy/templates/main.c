/* main.c: a control loop every ${PU}_TS s (from ${Ts_source}) around ${P}_sample()${est_main}.
 * Replace ${in_read}(), apply_command() and wait_for_next_tick() with the rig's I/O and timer.
 * Build: make example   (or: cc -std=c99 -O2 main.c ${objs} -lm) */
#include <stdio.h>
#include <string.h>
#include "${P}.h"

/* The measured ${in_what} at t (here: a stub that reads zeros). */
static void ${in_read}(${real} t, ${real} ${in_name}[${in_size}]) {
  int i;
  for (i = 0; i < ${in_size}; ++i) ${in_name}[i] = 0 * t;
}
${ref_stub}
/* Send the command to the actuator (here: nothing). */
static void apply_command(${real} v) { (void)v; }

/* Block until the next sample instant (here: return at once). */
static void wait_for_next_tick(void) { }

int main(void) {
  ${real} ${in_name}[${in_size}], v = 0;
${ref_decl}  ${P}_work work;
  ${P}_controller ctl;
  long k, samples = ${samples}; /* one second of samples */
  ${P}_reset(&ctl, 0); /* the controller starts at time 0 of this loop's clock */
  for (k = 0; k < samples; ++k) {
    ${real} t = (${real})k * ${PU}_TS;
    ${in_read}(t, ${in_name});
${ref_read}    if (${P}_sample(&ctl, t, ${in_name}, ${ref_arg}${P}_p_default, ${PU}_TS, &v, &work) != 0) {
      fprintf(stderr, "${P}_sample failed at t = %g\n", (double)t);
      return 1;
    }
    apply_command(v);
    wait_for_next_tick();
  }
  printf("%ld samples, last command v = %.6g\n", samples, (double)v);
  return 0;
}
