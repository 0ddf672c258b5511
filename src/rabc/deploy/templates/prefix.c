/* ${P}.c: the documented interface around the CasADi-generated step
 * (see ${P}.h). */
#include <math.h>
#include "${P}.h"

const ${real} ${P}_p_default[${PU}_NP] = ${p_default};
const ${real} ${P}_xi0[${PU}_NXI] = ${xi0};${est_const}

static int all_finite(const ${real} *a, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(a[i])) return 0;
  return 1;
}

static int all_within(const ${real} *a, int n, ${real} lim) {
  int i;
  for (i = 0; i < n; ++i)
    if (!(a[i] >= -lim && a[i] <= lim)) return 0; /* (NaN compares false) */
  return 1;
}

${signature} {
  const ${P}_real *arg[${PU}_SZ_ARG];
  ${P}_real *res[${PU}_SZ_RES];
  int i;
  if (!isfinite(t) || !all_finite(x, ${PU}_N) || !all_finite(xi, ${PU}_NXI)${r_check})
    return ${PU}_BAD_INPUT;
  if (!all_finite(p, ${PU}_NP) || !isfinite(Ts) || !(Ts > 0)) return ${PU}_BAD_PARAMETER;
  for (i = 0; i < ${PU}_SZ_ARG; ++i) arg[i] = 0;
  for (i = 0; i < ${PU}_SZ_RES; ++i) res[i] = 0;
${set_args}
  res[0] = &work->v;
  res[1] = work->xi_next;
  if (${core}(arg, res, work->iw, work->w, 0) != 0 || !isfinite(work->v)
      || !all_within(work->xi_next, ${PU}_NXI, (${real})${PU}_XI_MAX))
    return ${PU}_NONFINITE;
  *v = work->v;
  for (i = 0; i < ${PU}_NXI; ++i) xi_next[i] = work->xi_next[i];
  return ${PU}_OK;
}

void ${P}_reset(${P}_controller *ctl, ${real} t0) {
  int i;
  for (i = 0; i < ${PU}_NXI; ++i) ctl->xi[i] = ${P}_xi0[i];
  ctl->t0 = t0;${est_reset}
}

${sample_def} {
  ${real} xi_next[${PU}_NXI];
  int i, code = ${P}_step(t - ctl->t0, x, ctl->xi, ${ref_arg}p, Ts, v, xi_next, work);
  if (code != ${PU}_OK) return code;
  for (i = 0; i < ${PU}_NXI; ++i) ctl->xi[i] = xi_next[i];
  return ${PU}_OK;
}${est_sample}
