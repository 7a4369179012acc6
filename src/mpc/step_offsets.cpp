#include "epc/mpc/step_offsets.hpp"

#include "epc/core/check.hpp"
#include "epc/core/failsafe_eigen.hpp"

namespace epc {

void AssignStepOffsets(const char* caller, const Eigen::MatrixXd& c_tilde,
                       const Eigen::MatrixXd& u_p, int n, int m, int N, MpcStepData* data,
                       Eigen::VectorXd* c0) {
  EPC_CHECK(c_tilde.rows() == n && c_tilde.cols() == N, caller << ": c_tilde must be " << n << "x"
                                                               << N << ", got " << c_tilde.rows()
                                                               << "x" << c_tilde.cols());
  EPC_CHECK(u_p.size() == 0 || (u_p.rows() == m && u_p.cols() == N),
            caller << ": u_p must be empty or " << m << " x " << N << ", got " << u_p.rows()
                   << " x " << u_p.cols());
  EPC_CHECK(c_tilde.allFinite(), caller << ": c_tilde must be finite");
  EPC_CHECK(u_p.allFinite(), caller << ": u_p must be finite");
  // The step data outlives a failed call (core/failsafe_eigen.hpp).
  FailsafeAssign(&data->step_offsets, c_tilde);
  FailsafeAssign(c0, c_tilde.col(0));
  if (u_p.size() != 0) {
    FailsafeAssign(&data->step_compensation, u_p);
    FailsafeAssign(&data->u_compensation, u_p.col(0));
  } else {
    data->step_compensation.setZero();
    data->u_compensation.setZero();
  }
}

}  // namespace epc
