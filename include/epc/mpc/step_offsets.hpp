#pragma once
/// @file
/// The one reader of per-step offsets (Epc::SetStepOffsets, ExplicitNmpc::SetStepOffsets): the
/// prediction model x_{j+1} = A x_j + B u_j + c~_j and the input cost (u_j - u_p,j)' R (u_j -
/// u_p,j) of the condensed QP (condensed_qp.hpp, MpcStepData::step_offsets / step_compensation).

#include <Eigen/Core>

#include "epc/mpc/condensed_qp.hpp"

namespace epc {

/// Checks `c_tilde` (n x N, finite) and `u_p` (empty for zero, or m x N, finite) and writes them
/// into `data` (step_offsets, step_compensation, and u_compensation = column 0 of u_p) and column 0
/// of `c_tilde` into `*c0`. `data`'s matrices must already have their sizes: no allocation.
/// @throws std::invalid_argument naming `caller` and the argument; nothing is written then.
void AssignStepOffsets(const char* caller, const Eigen::MatrixXd& c_tilde,
                       const Eigen::MatrixXd& u_p, int n, int m, int N, MpcStepData* data,
                       Eigen::VectorXd* c0);

}  // namespace epc
