#include "reference_window.hpp"

#include <cmath>

namespace epc_ros {
namespace {

constexpr int kStride = 1 + kFlatSampleValues;

}  // namespace

void PackReferenceWindow(double stamp_s, const std::vector<FlatSample>& samples,
                         std_msgs::Float64MultiArray* message) {
  message->layout.dim.resize(2);
  message->layout.dim[0].label = "sample";
  message->layout.dim[0].size = static_cast<unsigned>(samples.size());
  message->layout.dim[0].stride = static_cast<unsigned>(samples.size() * kStride);
  message->layout.dim[1].label = "t+flat";
  message->layout.dim[1].size = kStride;
  message->layout.dim[1].stride = kStride;
  message->layout.data_offset = 1;
  auto& d = message->data;
  d.resize(1 + samples.size() * kStride);
  d[0] = stamp_s;
  std::size_t i = 1;
  for (const FlatSample& s : samples) {
    d[i++] = s.t;
    for (const double* field : {s.position, s.velocity, s.acceleration, s.jerk, s.snap}) {
      for (int j = 0; j < 3; ++j) d[i++] = field[j];
    }
    d[i++] = s.yaw;
    d[i++] = s.yaw_rate;
    d[i++] = s.yaw_acceleration;
  }
}

bool UnpackReferenceWindow(const std_msgs::Float64MultiArray& message, double* stamp_s,
                           std::vector<FlatSample>* samples) {
  samples->clear();
  const auto& d = message.data;
  if (d.empty() || (d.size() - 1) % kStride != 0 || !std::isfinite(d[0])) return false;
  const std::size_t count = (d.size() - 1) / kStride;
  samples->resize(count);
  std::size_t i = 1;
  for (FlatSample& s : *samples) {
    s.t = d[i++];
    for (double* field : {s.position, s.velocity, s.acceleration, s.jerk, s.snap}) {
      for (int j = 0; j < 3; ++j) field[j] = d[i++];
    }
    s.yaw = d[i++];
    s.yaw_rate = d[i++];
    s.yaw_acceleration = d[i++];
  }
  for (std::size_t k = 1; k < d.size(); ++k) {
    if (!std::isfinite(d[k])) {
      samples->clear();
      return false;
    }
  }
  for (std::size_t k = 1; k < count; ++k) {
    if (!((*samples)[k].t > (*samples)[k - 1].t)) {
      samples->clear();
      return false;
    }
  }
  *stamp_s = d[0];
  return true;
}

}  // namespace epc_ros
