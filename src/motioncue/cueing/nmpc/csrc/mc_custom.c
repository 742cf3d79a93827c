/* motioncue NonlinearMPC: a C helper compiled into the acados solver library (the
 * custom_update hook) that moves references, parameters and iterates of all stages in one call
 * each and runs the feedback phase. Written for motioncue against the headers shipped with
 * comma-deps-acados 0.2.x.
 *
 * A template: the solver generator replaces @NAME@ (the solver's name) and @NX@, @NU@, @NY@,
 * @NYE@, @NP@, @NREF@, @DISCRETE@ (its dimensions) before compiling. */
#include <stdlib.h>
#include <string.h>
#include "mc_custom.h"
#include "acados_c/ocp_nlp_interface.h"
#include "acados/ocp_nlp/ocp_nlp_common.h"
#include "acados/ocp_nlp/ocp_nlp_cost_nls.h"
#include "acados/ocp_nlp/ocp_nlp_sqp_rti.h"
#include "blasfeo/include/blasfeo_d_aux.h"
#include "hpipm/include/hpipm_d_ocp_qp.h"
#if MC_DISCRETE
#include "@NAME@_model/@NAME@_model.h"
#endif
#include "blasfeo/include/blasfeo_d_blas.h"

#define MC_NX @NX@
#define MC_NU @NU@
#define MC_NY @NY@
#define MC_NYE @NYE@
#define MC_NP @NP@
#define MC_NREF @NREF@
#define MC_DISCRETE @DISCRETE@

typedef struct { struct blasfeo_dvec dw; void *raw; int *iw; double *w; } mc_memory;

int custom_update_init_function(@NAME@_solver_capsule* capsule)
{
    mc_memory *m = (mc_memory *) malloc(sizeof(mc_memory));
    size_t size = blasfeo_memsize_dvec(MC_NREF);
    m->raw = malloc(size + 64);
    char *aligned = (char *) m->raw + (64 - ((size_t) m->raw % 64)) % 64;
    blasfeo_create_dvec(MC_NREF, &m->dw, aligned);
    m->iw = NULL;
    m->w = NULL;
#if MC_DISCRETE
    int sz_arg, sz_res, sz_iw, sz_w;
    @NAME@_dyn_disc_phi_fun_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    m->iw = (int *) malloc((sz_iw + 1) * sizeof(int));
    m->w = (double *) malloc((sz_w + 1) * sizeof(double));
#endif
    capsule->custom_update_memory = m;
    return 0;
}

int custom_update_function(@NAME@_solver_capsule* capsule, double* data, int data_len)
{
    (void) capsule; (void) data; (void) data_len;
    return 0;
}

int custom_update_terminate_function(@NAME@_solver_capsule* capsule)
{
    mc_memory *m = (mc_memory *) capsule->custom_update_memory;
    if (m) { free(m->raw); free(m->iw); free(m->w); free(m); }
    capsule->custom_update_memory = NULL;
    return 0;
}

/* yref: N x NY, yref_e: NYE, p: (N+1) x NP (may be NULL) */
int @NAME@_mc_set_reference(@NAME@_solver_capsule* c, double *yref, double *yref_e, double *p)
{
    int N = c->nlp_dims->N;
    for (int i = 0; i < N; i++)
        ocp_nlp_cost_model_set(c->nlp_config, c->nlp_dims, c->nlp_in, i, "yref", yref + i * MC_NY);
    ocp_nlp_cost_model_set(c->nlp_config, c->nlp_dims, c->nlp_in, N, "yref", yref_e);
    if (p)
        for (int i = 0; i <= N; i++)
            @NAME@_acados_update_params(c, i, p + i * MC_NP, MC_NP);
    return 0;
}

int @NAME@_mc_set_iterate(@NAME@_solver_capsule* c, double *x, double *u)
{
    int N = c->nlp_dims->N;
    for (int i = 0; i <= N; i++)
        ocp_nlp_out_set(c->nlp_config, c->nlp_dims, c->nlp_out, i, "x", x + i * MC_NX);
    for (int i = 0; i < N; i++)
        ocp_nlp_out_set(c->nlp_config, c->nlp_dims, c->nlp_out, i, "u", u + i * MC_NU);
    return 0;
}

int @NAME@_mc_get_iterate(@NAME@_solver_capsule* c, double *x, double *u)
{
    int N = c->nlp_dims->N;
    for (int i = 0; i <= N; i++)
        ocp_nlp_out_get(c->nlp_config, c->nlp_dims, c->nlp_out, i, "x", x + i * MC_NX);
    for (int i = 0; i < N; i++)
        ocp_nlp_out_get(c->nlp_config, c->nlp_dims, c->nlp_out, i, "u", u + i * MC_NU);
    return 0;
}

/* The gradient change of a reference change: out_k = beta out_k - scaling_k J_k[:, :NREF]
 * dw_k on the [u; x] part of every stage, where dw_k = W (y_ref_new - y_ref_old) restricted
 * to the first NREF residuals (Gauss-Newton: the reference enters the QP only there). */
static void mc_reference_gradient(@NAME@_solver_capsule* c, double *dw, double beta,
                                  struct blasfeo_dvec *out)
{
    int N = c->nlp_dims->N;
    mc_memory *m = (mc_memory *) c->custom_update_memory;
    ocp_nlp_sqp_rti_memory *rti = (ocp_nlp_sqp_rti_memory *) c->nlp_solver->mem;
    ocp_nlp_memory *nlp_mem = rti->nlp_mem;
    for (int i = 0; i <= N; i++)
    {
        ocp_nlp_cost_nls_memory *cm = (ocp_nlp_cost_nls_memory *) nlp_mem->cost[i];
        ocp_nlp_cost_nls_model *cmod = (ocp_nlp_cost_nls_model *) c->nlp_in->cost[i];
        int nv = c->nlp_dims->nu[i] + c->nlp_dims->nx[i];
        blasfeo_pack_dvec(MC_NREF, dw + i * MC_NREF, 1, &m->dw, 0);
        blasfeo_dgemv_n(nv, MC_NREF, -cmod->scaling, &cm->Jt, 0, 0, &m->dw, 0, beta,
                        out + i, 0, out + i, 0);
    }
}

/* Add the gradient change of dw to the prepared cost gradient of every stage; then store the
 * new references so the next preparation starts from them. */
int @NAME@_mc_correct_reference(@NAME@_solver_capsule* c, double *dw, double *yref,
                                 double *yref_e)
{
    ocp_nlp_sqp_rti_memory *rti = (ocp_nlp_sqp_rti_memory *) c->nlp_solver->mem;
    mc_reference_gradient(c, dw, 1.0, rti->nlp_mem->cost_grad);
    @NAME@_mc_set_reference(c, yref, yref_e, NULL);
    return 0;
}

/* Feedback phase: embed x0, solve the prepared QP; returns the acados status. */
int @NAME@_mc_feedback(@NAME@_solver_capsule* c, double *x0, double *u0)
{
    ocp_nlp_constraints_model_set(c->nlp_config, c->nlp_dims, c->nlp_in, 0, "lbx", x0);
    ocp_nlp_constraints_model_set(c->nlp_config, c->nlp_dims, c->nlp_in, 0, "ubx", x0);
    int phase = 2;
    ocp_nlp_solver_opts_set(c->nlp_config, c->nlp_opts, "rti_phase", &phase);
    int status = @NAME@_acados_solve(c);
    ocp_nlp_out_get(c->nlp_config, c->nlp_dims, c->nlp_out, 0, "u", u0);
    return status;
}

/* Advanced-step feedback. The QP of this sample was solved in the preparation phase at the
 * predicted x0 and the guessed references (mc_prepare then mc_feedback). Its solution moves
 * along the tangential predictor for the measured-minus-predicted state dx0 and the
 * reference change dw (as in mc_correct_reference): the QP's right-hand side is replaced by
 * that perturbation - the initial-state bounds move by dx0, the gradient by
 * -scaling_k J_k[:, :NREF] dw_k, everything else is zero - and HPIPM back-solves it through
 * the factorization of its last interior-point iteration (eval_sens). The step is added to
 * the iterate; the QP data is rebuilt by the next preparation. */
int @NAME@_mc_feedback_sens(@NAME@_solver_capsule* c, double *dx0, double *dw, double *yref,
                            double *yref_e, double *u0)
{
    ocp_nlp_solver *s = c->nlp_solver;
    ocp_nlp_config *config = s->config;
    ocp_nlp_dims *dims = (ocp_nlp_dims *) s->dims;
    ocp_nlp_sqp_rti_opts *opts = (ocp_nlp_sqp_rti_opts *) s->opts;
    ocp_nlp_sqp_rti_memory *rti = (ocp_nlp_sqp_rti_memory *) s->mem;
    ocp_nlp_sqp_rti_workspace *work = (ocp_nlp_sqp_rti_workspace *) s->work;
    ocp_nlp_memory *nlp_mem = rti->nlp_mem;
    ocp_qp_in *qp = nlp_mem->qp_in;
    ocp_qp_out *dz = work->tmp_qp_out;
    int N = dims->N;
    d_ocp_qp_set_rhs_zero(qp);
    d_ocp_qp_set_lbx(0, dx0, qp);
    d_ocp_qp_set_ubx(0, dx0, qp);
    mc_reference_gradient(c, dw, 0.0, qp->rqz);
    config->qp_solver->eval_sens(config->qp_solver, dims->qp_solver, qp, dz,
                                 opts->nlp_opts->qp_solver_opts, nlp_mem->qp_solver_mem,
                                 work->nlp_work->qp_work);
    for (int i = 0; i <= N; i++)
        blasfeo_daxpy(dims->nu[i] + dims->nx[i], 1.0, dz->ux + i, 0, c->nlp_out->ux + i, 0,
                      c->nlp_out->ux + i, 0);
    @NAME@_mc_set_reference(c, yref, yref_e, NULL);
    ocp_nlp_out_get(c->nlp_config, c->nlp_dims, c->nlp_out, 0, "u", u0);
    return 0;
}

/* Preparation phase: linearise at the current iterate and condense. */
int @NAME@_mc_prepare(@NAME@_solver_capsule* c)
{
    int phase = 1;
    ocp_nlp_solver_opts_set(c->nlp_config, c->nlp_opts, "rti_phase", &phase);
    return @NAME@_acados_solve(c);
}

/* Both phases in one call (x0 embedded). */
int @NAME@_mc_solve_full(@NAME@_solver_capsule* c, double *x0, double *u0)
{
    ocp_nlp_constraints_model_set(c->nlp_config, c->nlp_dims, c->nlp_in, 0, "lbx", x0);
    ocp_nlp_constraints_model_set(c->nlp_config, c->nlp_dims, c->nlp_in, 0, "ubx", x0);
    int phase = 0;
    ocp_nlp_solver_opts_set(c->nlp_config, c->nlp_opts, "rti_phase", &phase);
    int status = @NAME@_acados_solve(c);
    ocp_nlp_out_get(c->nlp_config, c->nlp_dims, c->nlp_out, 0, "u", u0);
    return status;
}

/* The shooting map of one interval: out = phi(x, u, p) (DISCRETE dynamics only). */
int @NAME@_mc_predict(@NAME@_solver_capsule* c, double *x, double *u, double *p, double *out)
{
#if MC_DISCRETE
    mc_memory *m = (mc_memory *) c->custom_update_memory;
    const double *arg[3] = {x, u, p};
    double *res[1] = {out};
    return @NAME@_dyn_disc_phi_fun(arg, res, m->iw, m->w, NULL);
#else
    (void) c; (void) x; (void) u; (void) p; (void) out;
    return -1;
#endif
}

/* out: qp_status, qp_iter of the last QP */
int @NAME@_mc_qp_stats(@NAME@_solver_capsule* c, double *out)
{
    ocp_nlp_sqp_rti_memory *rti = (ocp_nlp_sqp_rti_memory *) c->nlp_solver->mem;
    int row = rti->stat_m > 1 ? 1 : 0;
    out[0] = rti->stat[rti->stat_n * row + 0];
    out[1] = rti->stat[rti->stat_n * row + 1];
    return 0;
}
