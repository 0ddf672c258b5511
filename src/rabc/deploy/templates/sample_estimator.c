${estimate_signature} {
  const ${P}_real *arg[${PU}_ESZ_ARG];
  ${P}_real *res[${PU}_ESZ_RES];
  int i;
  if (!isfinite(t) || !all_finite(s, ${PU}_NS) || !all_finite(y, ${PU}_NY) || !isfinite(u)
      || !all_finite(xi, ${PU}_NXI))
    return ${PU}_BAD_INPUT;
  if (!all_finite(p, ${PU}_NP) || !isfinite(Ts) || !(Ts > 0)) return ${PU}_BAD_PARAMETER;
  for (i = 0; i < ${PU}_ESZ_ARG; ++i) arg[i] = 0;
  for (i = 0; i < ${PU}_ESZ_RES; ++i) res[i] = 0;
${set_args}
  res[0] = work->s_next;
  res[1] = work->x_hat;
  if (${est_core}(arg, res, work->est_iw, work->est_w, 0) != 0
      || !all_finite(work->s_next, ${PU}_NS) || !all_finite(work->x_hat, ${PU}_N))
    return ${PU}_NONFINITE;
  return ${PU}_OK;
}

/* One sample from the measured outputs y: the estimator, then the law on its estimate. */
${sample_signature} {
  int i, code = ${P}_estimate(t - ctl->t0, ctl->s, y, ctl->u, ctl->xi, p, Ts, work);
  if (code != ${PU}_OK) return code;
  code = ${P}_sample_state(ctl, t, work->x_hat, ${ref_arg}p, Ts, v, work);
  if (code != ${PU}_OK) return code;
  for (i = 0; i < ${PU}_NS; ++i) ctl->s[i] = work->s_next[i];
  ctl->u = *v;
  return ${PU}_OK;
}
