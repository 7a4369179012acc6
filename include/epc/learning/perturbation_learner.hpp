#pragma once
/// @file
/// The plug-in seam for online learners of the perturbation to a nominal dynamics model
/// (thesis Sect. 2.5 and 4.1.1). A learner fits, element-wise, the map
/// @f[ \mathbf{p} = \mathbf{x}_{k+1} - \mathbf{x}_{k+1}^{\mathrm{nom}}
///     = g(\mathbf{z}), \qquad \mathbf{z} = [\mathbf{x}_k^T\ \mathbf{u}_k^T]^T, @f]
/// from one sample at a time, and returns at a query z its estimate of p (the mean) with a
/// per-element predictive standard deviation. Shipped learners: Lwpr ("lwpr"), Issgpr ("issgpr")
/// and LuenbergerObserver ("luenberger"); MakePerturbationLearner() builds one by name.
///
/// Drake NVI form: the public non-virtual Update() / Predict() check sizes and hand off to the
/// private virtual DoUpdate() / DoPredict(). Predict() into caller-owned vectors does not allocate
/// for any shipped learner; Update() allocates only when a learner grows (a new LWPR receptive
/// field). Learners keep a mutable workspace, so one instance must not be used from two threads.

#include <Eigen/Core>
#include <cstddef>
#include <string>

namespace epc {

/// Largest model file Lwpr::Load and Issgpr::Load read, and the largest text their FromJson
/// accept (128 MiB). A larger file, or an endless one such as /dev/zero, is refused with a message
/// naming the file and this limit, before it is read.
inline constexpr std::size_t kMaxLearnerModelBytes = std::size_t{128} << 20;

/// Mean and per-element standard deviation of a learner's prediction. A standard deviation of
/// +infinity means the learner has no information at the query point.
struct LearnerPrediction {
  Eigen::VectorXd mean;
  Eigen::VectorXd stddev;
};

class PerturbationLearner {
 public:
  virtual ~PerturbationLearner() = default;
  PerturbationLearner(const PerturbationLearner&) = delete;
  PerturbationLearner& operator=(const PerturbationLearner&) = delete;

  /// Dimension of the query z.
  int num_inputs() const { return num_inputs_; }
  /// Dimension of the learned perturbation p.
  int num_outputs() const { return num_outputs_; }
  /// Registry name ("lwpr", "issgpr", "luenberger").
  const std::string& name() const { return name_; }

  /// Incorporates one sample (z, p).
  /// @throws std::invalid_argument if z or p have the wrong size or are not finite.
  void Update(const Eigen::Ref<const Eigen::VectorXd>& z,
              const Eigen::Ref<const Eigen::VectorXd>& p);

  /// Writes the prediction at z into `mean` and `stddev` (both num_outputs(); not allocating).
  /// @throws std::invalid_argument on wrong sizes.
  void Predict(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> mean,
               Eigen::Ref<Eigen::VectorXd> stddev) const;

  /// Allocating convenience form of Predict().
  LearnerPrediction Predict(const Eigen::Ref<const Eigen::VectorXd>& z) const;

 protected:
  PerturbationLearner(std::string name, int num_inputs, int num_outputs);

 private:
  virtual void DoUpdate(const Eigen::Ref<const Eigen::VectorXd>& z,
                        const Eigen::Ref<const Eigen::VectorXd>& p) = 0;
  virtual void DoPredict(const Eigen::Ref<const Eigen::VectorXd>& z,
                         Eigen::Ref<Eigen::VectorXd> mean,
                         Eigen::Ref<Eigen::VectorXd> stddev) const = 0;

  std::string name_;
  int num_inputs_;
  int num_outputs_;
};

}  // namespace epc
