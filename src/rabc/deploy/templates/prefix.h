/* ${P}.h: one sample of the ${law} controller (${title}),
 * exported by rabc.
 *
 *   ${signature_comment};
 *
 * returns the command *v at sample time t from the measured state x and the controller
 * state xi, and writes the state for the next sample into xi_next (adaptation laws advanced
 * over Ts by ${method}, inputs held; raw estimates clipped to their projection sets).
${ref_comment}
 * The return value is ${PU}_OK (0) on success. Otherwise nothing is written (neither *v nor
 * xi_next), so the caller keeps its state and the next call with finite values works:
 *   ${PU}_BAD_INPUT      1  t, x, xi${ref_or} hold a NaN or an Inf
 *   ${PU}_BAD_PARAMETER  2  p holds a NaN or an Inf, or Ts is not a finite number > 0
 *   ${PU}_NONFINITE      3  the command would not be finite, or a next state would not be
 *                           finite or exceed ${PU}_XI_MAX in magnitude (an input far out of
 *                           range: the step overflows, or one sample would throw an
 *                           estimate without a projection set far off for good)
 *
 * No dynamic allocation, no state outside the caller's arrays: work is scratch memory the
 * caller owns (one per thread), and ${P}_p_default / ${P}_xi0 are constant data.
 * xi and xi_next must not overlap.
 *
 * Time: t is the time since the controller started, in seconds.
 * ${time_uses_c}
 * ${P}_step sees the t it is given; with a board's clock (which does not start at 0 when
 * the controller does) use the controller record instead:
 *
 *   ${P}_reset(&ctl, t0);   start (or restart) at time t0 of the caller's clock: the state
 *                          becomes ${P}_xi0 (the initial estimates) and the time starts at 0
 *   ${sample_signature_comment};
 *                          one sample at time t of that clock: ${P}_step at t - ctl->t0
 *                          with ctl->xi, which on success advances to the next sample (on
 *                          a failure ctl is left as it was)
 *
 * Sample period: ${PU}_TS = ${Ts} s, from ${Ts_source}.
 *
 * Measured state, in the plant's own units (as the scenario names them):
${x_comment}
 *
 * Controller state:
${state_comment}${est_comment}
 */
#ifndef ${PU}_H
#define ${PU}_H

#include "${core}.h"${est_include}

#define ${PU}_N    ${n}   /* plant order: entries of x */
#define ${PU}_NXI  ${nxi}   /* controller states */
#define ${PU}_NR   ${nr}   /* reference entries [y_d, ..., y_d^(n)] */
#define ${PU}_NP   ${np}  /* parameters */
#define ${PU}_TS   ${Ts}  /* sample period of this export (s), from ${Ts_source} */
#define ${PU}_SZ_ARG ${sz_arg}
#define ${PU}_SZ_RES ${sz_res}
#define ${PU}_SZ_IW  ${sz_iw}
#define ${PU}_SZ_W   ${sz_w}
#define ${PU}_REFERENCE_INSIDE ${ref_inside}${est_defines}
/* Arithmetic of the export: every value is a ${real} (${P}_real). */

/* Offsets of the named parameters in p (see README.md). */
${offsets}

/* The largest magnitude of a next controller state (the default of rabc's state_bound);
 * compile with -D${PU}_XI_MAX=... to change it. */
#ifndef ${PU}_XI_MAX
#define ${PU}_XI_MAX 1e8
#endif

/* Return values of ${P}_step (see above). */
#define ${PU}_OK            0
#define ${PU}_BAD_INPUT     1
#define ${PU}_BAD_PARAMETER 2
#define ${PU}_NONFINITE     3

/* Scratch memory for one call; the caller owns it (stack, static or heap). */
typedef struct {
  ${P}_int iw[${PU}_SZ_IW];
  ${P}_real w[${PU}_SZ_W];
  ${P}_real v, xi_next[${PU}_NXI];  /* the result, checked before it is written */${est_work}
} ${P}_work;

/* The parameters and the initial controller state the export was made with. */
extern const ${real} ${P}_p_default[${PU}_NP];
extern const ${real} ${P}_xi0[${PU}_NXI];${est_extern}

${signature};

/* A controller between samples, owned by the caller (one per controller): its state at the
 * next sample and its time origin. */
typedef struct {
  /* the controller state at the next sample (see above) */
  ${real} xi[${PU}_NXI];
  /* the time origin: the step sees the time t - t0 */
  ${real} t0;${est_controller}
} ${P}_controller;

/* Start, or restart, the controller at time t0 of the caller's clock (see above). */
void ${P}_reset(${P}_controller *ctl, ${real} t0);

/* One sample at time t of the caller's clock (see above); the return value is ${P}_step's. */
${sample_signature};

#endif /* ${PU}_H */
