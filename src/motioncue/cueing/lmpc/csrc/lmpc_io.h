#ifndef LMPC_IO_H_
#define LMPC_IO_H_
#include "acados_solver_${name}.h"
int custom_update_init_function(${name}_solver_capsule* capsule);
int custom_update_function(${name}_solver_capsule* capsule, double* data, int data_len);
int custom_update_terminate_function(${name}_solver_capsule* capsule);
#endif
