#include "plants.hpp"

namespace epc::plants {

Eigen::VectorXd ModelPlantInputOffset(const ConfigNode* disturbances, int input_size) {
  Eigen::VectorXd offset = Eigen::VectorXd::Zero(input_size);
  for (std::size_t i = 0; disturbances != nullptr && i < disturbances->size(); ++i) {
    const ConfigNode d = disturbances->Element(i);
    const std::string type = d.Get<std::string>("type");
    if (type != "input_offset") {
      d.Child("type").Fail("expected input_offset (this plant's only disturbance), got '" + type +
                           "'");
    }
    const Eigen::VectorXd v = d.GetVector("value", input_size);
    if (!v.allFinite()) d.Child("value").Fail("expected finite values");
    offset += v;
  }
  return offset;
}

}  // namespace epc::plants
