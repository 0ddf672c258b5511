/* main.c: a control loop at 1/${PU}_TS Hz (1 kHz for Ts = 1e-3) around ${P}_step().
 * Replace read_state(), apply_command() and wait_for_next_tick() with the rig's I/O and timer.
 * Build: make example   (or: cc -std=c99 -O2 main.c ${P}.c ${core}.c -lm) */
#include <stdio.h>
#include <string.h>
#include "${P}.h"

/* The measured state at t (here: a stub that reads zeros). */
static void read_state(${real} t, ${real} x[${PU}_N]) {
  int i;
  for (i = 0; i < ${PU}_N; ++i) x[i] = 0 * t;
}
${ref_stub}
/* Send the command to the actuator (here: nothing). */
static void apply_command(${real} v) { (void)v; }

/* Block until the next sample instant (here: return at once). */
static void wait_for_next_tick(void) { }

int main(void) {
  ${real} x[${PU}_N], xi[${PU}_NXI], xi_next[${PU}_NXI], v = 0;
${ref_decl}  ${P}_work work;
  long k, samples = ${samples}; /* one second of samples */
  memcpy(xi, ${P}_xi0, sizeof xi);
  for (k = 0; k < samples; ++k) {
    ${real} t = (${real})k * ${PU}_TS;
    read_state(t, x);
${ref_read}    if (${P}_step(t, x, xi, ${ref_arg}${P}_p_default, ${PU}_TS, &v, xi_next, &work) != 0) {
      fprintf(stderr, "${P}_step failed at t = %g\n", (double)t);
      return 1;
    }
    apply_command(v);
    memcpy(xi, xi_next, sizeof xi);
    wait_for_next_tick();
  }
  printf("%ld samples, last command v = %.6g\n", samples, (double)v);
  return 0;
}
