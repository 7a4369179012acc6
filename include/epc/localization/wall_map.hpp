#pragma once
/// @file
/// A planar map of wall segments, the world the simulated laser scanner of the skid-steer robot
/// sees (Sect. 5.2.1, Fig. 5.3; App. A.3.2). A wall is a segment
/// @f$ \{ a + u\,(b - a) : u \in [0, 1] \} @f$; a ray from @f$ o @f$ along the unit direction
/// @f$ d @f$ hits it at range
/// @f[ s = \frac{(a - o) \times (b - a)}{d \times (b - a)}, \qquad
///     u = \frac{(a - o) \times d}{d \times (b - a)}, \qquad s \ge 0,\ u \in [0, 1], @f]
/// with @f$ p \times q = p_x q_y - p_y q_x @f$; `CastRay` returns the nearest such hit (exact, by
/// testing every segment) or none within the maximum range. A ray parallel to a wall does not hit
/// it (the wall has no thickness).
///
/// Shipped maps (`ShippedWallMap`):
///  - `room_corridor`: an 8 m x 8 m room, x in [0, 8], y in [-4, 4], with two pillars and two
///    boxes, so that a scan anywhere in it sees walls of every orientation and registration is
///    well conditioned; a 2 m doorway in its east wall, y in [-1, 1], opens onto a 52 m straight
///    corridor (x in [8, 60], y in [-1, 1]) with parallel smooth walls. Inside the corridor, more
///    than 30 m from its far end, a 270 deg scan sees only the two side walls: scan matching
///    cannot tell positions along x apart (the degenerate case of point-to-line ICP).
///
/// YAML (plant `localization.map`, src/runner/plants/skid_steer.cpp): either a shipped name or a
/// list of segments `[[x0, y0, x1, y1], ...]` in metres.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace epc {

/// One wall, from `a` to `b` (m).
struct WallSegment {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::UnitX();
  double length() const { return (b - a).norm(); }
};

/// The nearest wall along a ray.
struct RayHit {
  bool hit = false;  ///< false: nothing within the maximum range
  double range = 0.0;
  int segment = -1;  ///< index of the wall that was hit
};

/// A set of wall segments.
class WallMap {
 public:
  /// Longest segment list a map may hold (a YAML map is user input).
  static constexpr std::size_t kMaxSegments = 100'000;

  WallMap() = default;
  /// @throws std::invalid_argument if a segment is not finite, shorter than 1 mm, or there are
  ///   more than kMaxSegments; the message names the segment index.
  explicit WallMap(std::vector<WallSegment> segments);

  /// Nearest hit of the ray from `origin` along `direction` (need not be unit; must be nonzero)
  /// with range in [0, max_range]. Allocates nothing.
  RayHit CastRay(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                 double max_range) const;

  const std::vector<WallSegment>& segments() const { return segments_; }
  std::size_t size() const { return segments_.size(); }
  bool empty() const { return segments_.empty(); }
  /// Unit normal of segment i (the left normal of a -> b).
  Eigen::Vector2d Normal(std::size_t i) const;

 private:
  std::vector<WallSegment> segments_;
};

/// The names ShippedWallMap accepts.
std::vector<std::string> ShippedWallMapNames();
/// A shipped map by name. @throws std::invalid_argument naming the known maps.
WallMap ShippedWallMap(const std::string& name);

}  // namespace epc
