/* ${P}.c: the documented interface around the CasADi-generated step
 * (see ${P}.h). */
#include "${P}.h"

const ${real} ${P}_p_default[${PU}_NP] = ${p_default};
const ${real} ${P}_xi0[${PU}_NXI] = ${xi0};

${signature} {
  const casadi_real *arg[${PU}_SZ_ARG];
  casadi_real *res[${PU}_SZ_RES];
  int i;
  for (i = 0; i < ${PU}_SZ_ARG; ++i) arg[i] = 0;
  for (i = 0; i < ${PU}_SZ_RES; ++i) res[i] = 0;
${set_args}
  res[0] = v;
  res[1] = xi_next;
  return ${core}(arg, res, work->iw, work->w, 0);
}
