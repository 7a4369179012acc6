#pragma once
/// @file
/// Point-to-line ICP in the plane (Censi 2008, "An ICP variant using a point-to-line metric";
/// the registration behind the laser odometry and map localization of App. A.3.2), with the
/// covariance of its solution (Censi 2007, "An accurate closed-form estimate of ICP's
/// covariance").
///
/// A reference is a set of lines, each a point @f$ q_j @f$ and a unit normal @f$ n_j @f$: either
/// the walls of a known map (`SetReference(WallMap)`: exact lines, sampled every
/// `map_sample_spacing_m` for the nearest-neighbour search) or a previous scan
/// (`SetReference(LaserScan)`: the line through the centroid of the neighbouring returns, normal
/// by a principal-component fit, Censi's "normals from neighbouring reference points"). A reading
/// is a scan, points @f$ p_i = r_i u_i @f$ in its own frame. ICP finds the pose
/// @f$ \xi = (t, \theta) @f$ of the reading's frame in the reference frame minimizing
/// @f[ J(\xi) = \sum_{k} e_k^2, \qquad e_k = n_{j_k}^T \big( R(\theta) p_{i_k} + t - q_{j_k}
/// \big), @f]
/// over the correspondences @f$ k = (i_k, j_k) @f$: each reading point with its nearest reference
/// sample (nanoflann k-d tree) when that lies within `max_correspondence_distance_m` (outlier
/// gate); against a map, the wall nearest to the point among those of its few nearest samples,
/// so that points near a corner take their own wall. Each iteration is one Gauss-Newton step on
/// fixed correspondences, with
/// @f$ \partial e_k / \partial \xi = [\, n^T,\ n^T R'(\theta) p \,] @f$:
/// @f[ H = \sum_k \nabla e_k \nabla e_k^T, \qquad g = \sum_k \nabla e_k\, e_k, \qquad
///     \delta\xi = -H^{+} g, @f]
/// until @f$ \|\delta t\| @f$ and @f$ |\delta\theta| @f$ are below their tolerances, or two
/// successive steps cancel (a correspondence at a corner alternating between two walls: the
/// midpoint is returned), which is convergence, or `max_iterations` (not converged).
///
/// **Degeneracy.** H is compared in scaled coordinates @f$ (t, L\theta) @f$, L the RMS range of
/// the matched points: its eigenvectors whose eigenvalue is below `degeneracy_ratio` times the
/// largest are unobservable (a corridor of parallel smooth walls: any shift along its axis fits
/// equally well). Against a scan, a fitted normal is tilted by its returns' noise, variance
/// @f$ \sigma_\phi^2 = \sigma_r^2 (n^T b)^2 / (m\,\lambda_1) @f$ (m returns spread
/// @f$ \lambda_1 @f$ along the line), which adds @f$ \phi [n_\perp;\ n_\perp^T R' p] @f$ to the
/// gradient: a direction is also unobservable when its information is below
/// `tilt_information_factor` times @f$ \sum_k \sigma_{\phi,k}^2 (g_{\perp,k}^T v)^2 @f$, what
/// those tilts alone would fake (a noisy corridor's axis: ratio 2-5; the room: above 100). The step
/// @f$ H^{+} @f$ (pseudo-inverse) leaves the pose unchanged along them, the covariance gets
/// `unobserved_std_m`^2 along them, and the status is kDegenerate.
///
/// **Covariance** (Censi 2007 with correspondences fixed at the solution). Each residual is
/// perturbed by the range noise of its reading point, @f$ \partial e_k / \partial r_i =
/// n^T R u_i @f$, and, for a scan reference, by that of the reference line. A line's offset is the
/// mean of m neighbouring returns, but neighbouring lines share those returns: summed over the
/// correspondences, the reference noise enters as that of one return per line, variance
/// @f$ \sigma_r^2 (n^T b_j)^2 @f$ (b_j the beam direction at the line's centroid). So
/// @f[ \Sigma_\xi = H^{+} \Big( \sum_k \sigma_k^2 \nabla e_k \nabla e_k^T \Big) H^{+}, \qquad
///     \sigma_k^2 = \sigma_r^2 \big( (n^T R u_{i_k})^2 + [\text{scan ref}]\,(n^T b_{j_k})^2
///     \big). @f]
/// With all @f$ \sigma_k = \sigma_r @f$ this is the plain @f$ \sigma_r^2 H^{-1} @f$; the sandwich
/// accounts for the incidence angle (a range error at grazing incidence barely moves a point off
/// its wall). Correlations beyond that aggregate (e.g. of the lines' normals) are neglected.
///
/// Statuses are outcomes, not errors: every Result holds a finite pose and a finite, symmetric
/// positive-definite covariance (the initial guess with `unobserved_std_m`^2 on every axis when
/// there are too few correspondences). `Align` allocates nothing; `SetReference` rebuilds the k-d
/// tree (allocates).

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "epc/localization/laser_scanner.hpp"
#include "epc/localization/wall_map.hpp"

namespace epc {

enum class IcpStatus {
  kConverged,
  kNotConverged,  ///< iteration cap reached; the last iterate is returned
  kTooFewPoints,  ///< fewer than `min_correspondences` matches (or an empty reference/reading)
  kDegenerate,    ///< converged, but some direction of the pose is unobservable
};

const char* ToString(IcpStatus status);

struct IcpSettings {
  int max_iterations = 30;
  double max_correspondence_distance_m = 0.3;  ///< outlier gate, reading point to its match
  double translation_tolerance_m = 1e-5;       ///< convergence: |delta t| below
  double rotation_tolerance_rad = 1e-5;        ///< and |delta theta| below
  int min_correspondences = 20;
  double degeneracy_ratio = 1e-3;  ///< lambda / lambda_max of scaled H below: unobservable
  /// A direction whose information is below this multiple of what the scan reference's normal
  /// errors alone put into H along it is unobservable (0: the test is off; map references fake
  /// nothing).
  double tilt_information_factor = 10.0;
  double unobserved_std_m = 10.0;   ///< std along an unobservable direction (L theta for rotation)
  double range_noise_std_m = 0.01;  ///< sigma_r of the scans (the covariance's noise model)
  double map_sample_spacing_m = 0.02;  ///< map reference: sampling of the walls
  // Scan reference: the neighbourhood of each return for its line fit.
  int normal_half_window = 20;      ///< beams on each side
  double normal_radius_m = 0.25;    ///< neighbours within this distance
  int normal_min_points = 7;        ///< fewer: the return is not a reference line
  double normal_max_rms_m = 0.015;  ///< RMS off the fitted line above (a corner): rejected
  /// @throws std::invalid_argument naming the field.
  void Validate() const;
};

struct IcpResult {
  IcpStatus status = IcpStatus::kTooFewPoints;
  Eigen::Vector3d pose = Eigen::Vector3d::Zero();  ///< [t_x, t_y, theta] of reading in reference
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  int iterations = 0;
  int correspondences = 0;
  double rms_residual_m = 0.0;
  /// Eigenvalues of the scaled H (ascending) at the solution: its conditioning.
  Eigen::Vector3d information_eigenvalues = Eigen::Vector3d::Zero();
  bool ok() const { return status == IcpStatus::kConverged; }
};

/// Point-to-line ICP against one reference (a map or a scan).
class PointToLineIcp {
 public:
  /// @throws std::invalid_argument for invalid settings.
  explicit PointToLineIcp(IcpSettings settings = {});
  ~PointToLineIcp();
  PointToLineIcp(PointToLineIcp&&) noexcept;
  PointToLineIcp& operator=(PointToLineIcp&&) noexcept;

  /// The walls of `map` as the reference (exact lines; reference noise zero).
  void SetReference(const WallMap& map);
  /// The returns of `scan` as the reference (fitted lines; the scan's noise counted).
  void SetReference(const LaserScan& scan);
  /// Reference lines kept (a scan's corners and isolated returns are dropped).
  std::size_t reference_size() const;

  /// Registers `reading` starting from `initial_guess` = [t_x, t_y, theta].
  IcpResult Align(const LaserScan& reading, const Eigen::Vector3d& initial_guess);

  const IcpSettings& settings() const { return settings_; }

 private:
  static constexpr std::size_t kCandidates = 4;  // nearest samples examined per reading point
  // The reference line matched to world point p (nearest wall segment among the samples within
  // the gate, or the nearest return's line), or the largest uint32 for none.
  std::uint32_t Match(const Eigen::Vector2d& p, double gate2) const;
  struct Impl;
  IcpSettings settings_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace epc
