#include "epc/controllers/baselines/pd.hpp"

#include "epc/core/check.hpp"

namespace epc {

void PdSettings::Validate() const {
  const Eigen::Index m = K.rows();
  EPC_CHECK(m >= 1 && K.cols() >= 1, "PdSettings.K must be a non-empty m x n matrix");
  EPC_CHECK(K.allFinite(), "PdSettings.K contains NaN or Inf");
  CheckSize(u_nominal, m, 1, "PdSettings.u_nominal");
  CheckSize(input_lower, m, 1, "PdSettings.input_lower");
  CheckSize(input_upper, m, 1, "PdSettings.input_upper");
  EPC_CHECK((input_lower.array() <= input_upper.array()).all(),
            "PdSettings.input_lower must not exceed input_upper");
}

PdController::PdController(PdSettings settings)
    : Controller(
          "pd", static_cast<int>(settings.K.cols()), static_cast<int>(settings.K.rows()), 1,
          (settings.Validate(),
           settings.u_nominal.cwiseMax(settings.input_lower).cwiseMin(settings.input_upper))),
      settings_(std::move(settings)) {}

void PdController::DoCompute(const ControllerInput& input, ControllerOutput* out) {
  out->u_unclamped = settings_.u_nominal;
  out->u_unclamped.noalias() += settings_.K * (input.reference.col(0) - input.x);
  out->u = out->u_unclamped.cwiseMax(settings_.input_lower).cwiseMin(settings_.input_upper);
}

}  // namespace epc
