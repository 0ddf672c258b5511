/* rabc: a closed loop integrated by SUNDIALS CVODES, called straight from compiled code.
 *
 * Compiled into the loop's cached library with the CasADi-generated functions
 *   rabc_ode(t, s, p) -> sdot        the closed-loop right-hand side
 *   rabc_ode_jac(t, s, p) -> J       its Jacobian d sdot / d s (sparse, from CasADi's AD)
 * rabc_cvodes_run() integrates from t0 through the output times tout[0..n_out-1], one CVode
 * call per output interval, and writes the state at each output time into out (column-major,
 * n_s rows). The settings are those of rabc's CasADi path: BDF, Newton iterations on the exact
 * Jacobian (re-evaluated at every linear-solver setup, as CasADi does), max_steps per output
 * interval, a minimum step, the stop time at the last output time, and a non-finite
 * right-hand side or Jacobian reported as a recoverable failure. A wall-clock limit is checked
 * between output intervals.
 *
 * Supported: SUNDIALS 6.x and 7.x. The Newton matrix I - gamma J is solved by SUNDIALS' dense
 * LU (rabc's loops have at most a few dozen states; see rabc.simulation.native).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_version.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#if SUNDIALS_VERSION_MAJOR < 6 || SUNDIALS_VERSION_MAJOR > 7
#error "rabc's CVODES driver supports SUNDIALS 6.x and 7.x"
#endif

#ifdef _WIN32
#define RABC_EXPORT __declspec(dllexport)
#else
#define RABC_EXPORT __attribute__((visibility("default")))
#endif

typedef long long int rabc_int; /* casadi_int of the generated code */

extern int rabc_ode(const double** arg, double** res, rabc_int* iw, double* w, int mem);
extern int rabc_ode_work(rabc_int* sz_arg, rabc_int* sz_res, rabc_int* sz_iw, rabc_int* sz_w);
extern const rabc_int* rabc_ode_sparsity_in(rabc_int i);
extern int rabc_ode_jac(const double** arg, double** res, rabc_int* iw, double* w, int mem);
extern int rabc_ode_jac_work(rabc_int* sz_arg, rabc_int* sz_res, rabc_int* sz_iw,
                             rabc_int* sz_w);
extern const rabc_int* rabc_ode_jac_sparsity_out(rabc_int i);

/* return codes of the driver itself, besides CVODE's flags */
#define RABC_WALL_CLOCK (-9001)
#define RABC_NO_MEMORY (-9002)
#define RABC_SETUP_FAILED (-9003)

/* what rabc_cvodes_run reports in stats[] */
enum { ST_NSTEPS, ST_NFEVALS, ST_NLINSETUPS, ST_NETFAILS, ST_NNITERS, ST_NNCFAILS, ST_NJEVALS,
       ST_TCUR, ST_HCUR, ST_SIZE };

typedef struct {
  double t;
  const double** arg; /* t, s, p, then the generated code's own */
  double** res;
  rabc_int* iw;
  double* w;
  const rabc_int* jsp; /* [nrow, ncol, colind[ncol + 1], row[nnz]] */
  double* jval;
  long int njev;
} rabc_data;

static int all_finite(const double* v, rabc_int n) {
  for (rabc_int i = 0; i < n; ++i)
    if (!isfinite(v[i])) return 0;
  return 1;
}

static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* user_data) {
  rabc_data* d = (rabc_data*)user_data;
  d->t = t;
  d->arg[1] = N_VGetArrayPointer(y);
  d->res[0] = N_VGetArrayPointer(ydot);
  if (rabc_ode(d->arg, d->res, d->iw, d->w, 0)) return -1;
  /* NaN or Inf: a recoverable failure (CVODE retries with a smaller step), as in CasADi */
  return all_finite(d->res[0], N_VGetLength(y)) ? 0 : 1;
}

/* The Newton matrix A = I - gamma J, with J evaluated afresh at every linear-solver setup
 * (as CasADi's CVODES interface does: jok is ignored and *jcur is always true). */
static int linsys(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix A, sunbooleantype jok,
                  sunbooleantype* jcur, sunrealtype gamma, void* user_data, N_Vector tmp1,
                  N_Vector tmp2, N_Vector tmp3) {
  (void)fy; (void)jok; (void)tmp1; (void)tmp2; (void)tmp3;
  rabc_data* d = (rabc_data*)user_data;
  const rabc_int nrow = d->jsp[0], ncol = d->jsp[1];
  const rabc_int* colind = d->jsp + 2;
  const rabc_int* row = colind + ncol + 1;
  double* a = SUNDenseMatrix_Data(A); /* column-major */
  d->t = t;
  d->arg[1] = N_VGetArrayPointer(y);
  d->res[0] = d->jval;
  d->njev += 1;
  *jcur = SUNTRUE;
  if (rabc_ode_jac(d->arg, d->res, d->iw, d->w, 0)) return -1;
  if (!all_finite(d->jval, colind[ncol])) return 1;
  memset(a, 0, sizeof(double) * (size_t)(nrow * ncol));
  for (rabc_int j = 0; j < ncol; ++j)
    for (rabc_int k = colind[j]; k < colind[j + 1]; ++k) a[j * nrow + row[k]] = -gamma * d->jval[k];
  for (rabc_int i = 0; i < nrow; ++i) a[i * nrow + i] += 1.0;
  return 0;
}

#if SUNDIALS_VERSION_MAJOR < 7
static void silent(int error_code, const char* module, const char* function, char* msg,
                   void* user_data) {
  (void)error_code; (void)module; (void)function; (void)msg; (void)user_data;
}
#endif

static double now_s(void) {
  struct timespec ts;
#if defined(CLOCK_MONOTONIC)
  clock_gettime(CLOCK_MONOTONIC, &ts);
#else
  timespec_get(&ts, TIME_UTC);
#endif
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The SUNDIALS version the library runs with (it must be the one it was compiled against). */
RABC_EXPORT int rabc_cvodes_version(char* buf, int len) {
  return SUNDIALSGetVersion(buf, len);
}

/* Integrate from (t0, s0) through tout[0..n_out-1]; see the file's header.
 * max_steps: CVODE's step budget per output interval; min_step: smallest step (0: none);
 * wall_limit: seconds of wall time after which the run stops between output intervals
 * (<= 0: none). On return, *done is the number of output columns written, stats[] the
 * integrator's counts and flag_name CVODE's name of the returned flag. */
RABC_EXPORT int rabc_cvodes_run(double t0, const double* tout, rabc_int n_out,
                                const double* s0, const double* p, double rtol, double atol,
                                rabc_int max_steps, double min_step, double wall_limit,
                                double* out, rabc_int* done, double* stats, char* flag_name,
                                int flag_len) {
  const rabc_int n = rabc_ode_sparsity_in(1)[0];
  rabc_int sz_arg, sz_res, sz_iw, sz_w, a2, r2, iw2, w2, n_arg, n_res;
  rabc_data d;
  SUNContext ctx = NULL;
  N_Vector y = NULL;
  SUNMatrix A = NULL;
  SUNLinearSolver LS = NULL;
  void* mem = NULL;
  int flag = 0;
  const double start = wall_limit > 0 ? now_s() : 0.0;

  *done = 0;
  memset(stats, 0, sizeof(double) * ST_SIZE);
  memset(&d, 0, sizeof d);
  rabc_ode_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  rabc_ode_jac_work(&a2, &r2, &iw2, &w2);
  n_arg = 3 + (a2 > sz_arg ? a2 : sz_arg);
  n_res = 1 + (r2 > sz_res ? r2 : sz_res);
  d.arg = (const double**)calloc((size_t)n_arg, sizeof(double*));
  d.res = (double**)calloc((size_t)n_res, sizeof(double*));
  if (!d.arg || !d.res) { flag = RABC_NO_MEMORY; goto cleanup; }
  d.arg[0] = &d.t;
  d.arg[2] = p;
  d.jsp = rabc_ode_jac_sparsity_out(0);
  d.iw = (rabc_int*)malloc(sizeof(rabc_int) * (size_t)(1 + (iw2 > sz_iw ? iw2 : sz_iw)));
  d.w = (double*)malloc(sizeof(double) * (size_t)(1 + (w2 > sz_w ? w2 : sz_w)));
  d.jval = (double*)malloc(sizeof(double) * (size_t)(1 + d.jsp[2 + d.jsp[1]]));
  if (!d.iw || !d.w || !d.jval) { flag = RABC_NO_MEMORY; goto cleanup; }

#if SUNDIALS_VERSION_MAJOR >= 7
  if (SUNContext_Create(SUN_COMM_NULL, &ctx)) { flag = RABC_SETUP_FAILED; goto cleanup; }
  SUNContext_ClearErrHandlers(ctx);
#else
  if (SUNContext_Create(NULL, &ctx)) { flag = RABC_SETUP_FAILED; goto cleanup; }
#endif
  y = N_VNew_Serial((sunindextype)n, ctx);
  if (!y) { flag = RABC_NO_MEMORY; goto cleanup; }
  memcpy(N_VGetArrayPointer(y), s0, sizeof(double) * (size_t)n);
  N_VEnableFusedOps_Serial(y, SUNTRUE); /* fewer passes over the (short) vectors */
  A = SUNDenseMatrix((sunindextype)n, (sunindextype)n, ctx);
  if (!A) { flag = RABC_NO_MEMORY; goto cleanup; }
  LS = SUNLinSol_Dense(y, A, ctx);
  if (!LS) { flag = RABC_NO_MEMORY; goto cleanup; }
  mem = CVodeCreate(CV_BDF, ctx);
  if (!mem) { flag = RABC_NO_MEMORY; goto cleanup; }
#if SUNDIALS_VERSION_MAJOR < 7
  CVodeSetErrHandlerFn(mem, silent, NULL);
#endif
  if ((flag = CVodeInit(mem, rhs, t0, y)) < 0) goto cleanup;
  if ((flag = CVodeSStolerances(mem, rtol, atol)) < 0) goto cleanup;
  if ((flag = CVodeSetUserData(mem, &d)) < 0) goto cleanup;
  if ((flag = CVodeSetMaxNumSteps(mem, (long int)max_steps)) < 0) goto cleanup;
  if (min_step > 0 && (flag = CVodeSetMinStep(mem, min_step)) < 0) goto cleanup;
  if ((flag = CVodeSetStopTime(mem, tout[n_out - 1])) < 0) goto cleanup;
  if ((flag = CVodeSetLinearSolver(mem, LS, A)) < 0) goto cleanup;
  if ((flag = CVodeSetLinSysFn(mem, linsys)) < 0) goto cleanup;

  for (rabc_int k = 0; k < n_out; ++k) {
    sunrealtype tret = t0;
    if (wall_limit > 0 && now_s() - start > wall_limit) { flag = RABC_WALL_CLOCK; break; }
    flag = CVode(mem, tout[k], y, &tret, CV_NORMAL);
    if (flag < 0) break;
    memcpy(out + k * n, N_VGetArrayPointer(y), sizeof(double) * (size_t)n);
    *done = k + 1;
    flag = 0;
  }

cleanup:
  if (mem) {
    long int nst = 0, nfe = 0, nsetups = 0, netf = 0, nni = 0, ncf = 0;
    int qlast, qcur;
    sunrealtype h0, hlast, hcur = NAN, tcur = t0;
    CVodeGetIntegratorStats(mem, &nst, &nfe, &nsetups, &netf, &qlast, &qcur, &h0, &hlast,
                            &hcur, &tcur);
    CVodeGetNonlinSolvStats(mem, &nni, &ncf);
    stats[ST_NSTEPS] = (double)nst;
    stats[ST_NFEVALS] = (double)nfe;
    stats[ST_NLINSETUPS] = (double)nsetups;
    stats[ST_NETFAILS] = (double)netf;
    stats[ST_NNITERS] = (double)nni;
    stats[ST_NNCFAILS] = (double)ncf;
    stats[ST_NJEVALS] = (double)d.njev;
    stats[ST_TCUR] = tcur;
    stats[ST_HCUR] = hcur;
  }
  if (flag_len > 0) {
    flag_name[0] = '\0';
    if (flag == RABC_WALL_CLOCK) {
      strncpy(flag_name, "RABC_WALL_CLOCK", (size_t)flag_len - 1);
    } else if (flag == RABC_NO_MEMORY || flag == RABC_SETUP_FAILED) {
      strncpy(flag_name, flag == RABC_NO_MEMORY ? "RABC_NO_MEMORY" : "RABC_SETUP_FAILED",
              (size_t)flag_len - 1);
    } else if (flag < 0) {
      char* nm = CVodeGetReturnFlagName(flag);
      if (nm) { strncpy(flag_name, nm, (size_t)flag_len - 1); free(nm); }
    }
    flag_name[flag_len - 1] = '\0';
  }
  if (mem) CVodeFree(&mem);
  if (LS) SUNLinSolFree(LS);
  if (A) SUNMatDestroy(A);
  if (y) N_VDestroy(y);
  if (ctx) SUNContext_Free(&ctx);
  free((void*)d.arg);
  free(d.res);
  free(d.iw);
  free(d.w);
  free(d.jval);
  return flag;
}
