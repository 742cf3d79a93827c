/* motioncue LinearMPC: one call per step sets x0 and every stage's yref, solves, reads u. */
#include "lmpc_io.h"

int custom_update_init_function(${name}_solver_capsule* capsule) { (void)capsule; return 0; }
int custom_update_terminate_function(${name}_solver_capsule* capsule) { (void)capsule; return 0; }

/* data = [x0 (NX) | yref (N NY) | yref_e (NY) | u (N NU, out) | status, qp_iter (out)] */
int custom_update_function(${name}_solver_capsule* capsule, double* data, int data_len)
{
    ocp_nlp_config *config = ${name}_acados_get_nlp_config(capsule);
    ocp_nlp_dims *dims = ${name}_acados_get_nlp_dims(capsule);
    ocp_nlp_in *in = ${name}_acados_get_nlp_in(capsule);
    ocp_nlp_out *out = ${name}_acados_get_nlp_out(capsule);
    const int N = ${NAME}_N, NX = ${NAME}_NX, NU = ${NAME}_NU, NY = ${NAME}_NY;
    if (data_len < NX + (N + 1) * NY + N * NU + 2) return 1;
    double *yref = data + NX, *u = data + NX + (N + 1) * NY;
    ocp_nlp_constraints_model_set(config, dims, in, 0, "lbx", data);
    ocp_nlp_constraints_model_set(config, dims, in, 0, "ubx", data);
    for (int j = 0; j <= N; j++)
        ocp_nlp_cost_model_set(config, dims, in, j, "yref", yref + j * NY);
    int status = ${name}_acados_solve(capsule);
    for (int j = 0; j < N; j++)
        ocp_nlp_out_get(config, dims, out, j, "u", u + j * NU);
    int iter = 0;
    ocp_nlp_get(config, ${name}_acados_get_nlp_solver(capsule), "qp_iter", &iter);
    u[N * NU] = (double) status;
    u[N * NU + 1] = (double) iter;
    return status;
}
