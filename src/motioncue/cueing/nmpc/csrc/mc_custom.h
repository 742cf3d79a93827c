/* motioncue NonlinearMPC: acados custom_update hook of the generated RTI solver (declarations).
 * A template: the solver generator replaces the @NAME@ placeholder by the solver's name. */
#ifndef MC_CUSTOM_H_
#define MC_CUSTOM_H_
#include "acados_solver_@NAME@.h"
int custom_update_init_function(@NAME@_solver_capsule* capsule);
int custom_update_function(@NAME@_solver_capsule* capsule, double* data, int data_len);
int custom_update_terminate_function(@NAME@_solver_capsule* capsule);
#endif
