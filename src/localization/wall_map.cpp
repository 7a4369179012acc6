#include "epc/localization/wall_map.hpp"

#include <cmath>
#include <utility>

#include "epc/core/check.hpp"

namespace epc {
namespace {

double Cross(const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
  return p.x() * q.y() - p.y() * q.x();
}

void AddBox(std::vector<WallSegment>* walls, double x0, double y0, double x1, double y1) {
  const Eigen::Vector2d c[4] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
  for (int i = 0; i < 4; ++i) walls->push_back({c[i], c[(i + 1) % 4]});
}

WallMap RoomCorridor() {
  std::vector<WallSegment> w;
  // Room x in [0, 8], y in [-4, 4]; the doorway y in [-1, 1] in the east wall.
  w.push_back({{0, -4}, {8, -4}});
  w.push_back({{8, -4}, {8, -1}});
  w.push_back({{8, 1}, {8, 4}});
  w.push_back({{8, 4}, {0, 4}});
  w.push_back({{0, 4}, {0, -4}});
  // Corridor x in [8, 60], y in [-1, 1], closed at its far end.
  w.push_back({{8, -1}, {60, -1}});
  w.push_back({{60, -1}, {60, 1}});
  w.push_back({{60, 1}, {8, 1}});
  // Features of the room: two pillars and two boxes, clear of the robot's path.
  AddBox(&w, 2.8, 1.8, 3.2, 2.2);
  AddBox(&w, 5.3, -2.7, 5.7, -2.3);
  AddBox(&w, 1.0, -3.0, 2.0, -2.4);
  AddBox(&w, 5.6, 2.6, 6.6, 3.2);
  return WallMap(std::move(w));
}

}  // namespace

WallMap::WallMap(std::vector<WallSegment> segments) : segments_(std::move(segments)) {
  EPC_CHECK(segments_.size() <= kMaxSegments,
            "WallMap: at most " << kMaxSegments << " segments, got " << segments_.size());
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    const WallSegment& s = segments_[i];
    EPC_CHECK(s.a.allFinite() && s.b.allFinite(),
              "WallMap: segment " << i << " must have finite end points");
    EPC_CHECK(s.length() >= 1e-3,
              "WallMap: segment " << i << " must be at least 1 mm long, got " << s.length());
  }
}

RayHit WallMap::CastRay(const Eigen::Vector2d& origin, const Eigen::Vector2d& direction,
                        double max_range) const {
  RayHit best;
  const double norm = direction.norm();
  if (!(norm > 0.0) || !std::isfinite(norm) || !(max_range >= 0.0)) return best;
  const Eigen::Vector2d d = direction / norm;
  double nearest = max_range;
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    const Eigen::Vector2d e = segments_[i].b - segments_[i].a;
    const double denom = Cross(d, e);
    if (std::abs(denom) < 1e-12 * e.norm()) continue;  // parallel
    const Eigen::Vector2d ao = segments_[i].a - origin;
    const double s = Cross(ao, e) / denom;
    const double u = Cross(ao, d) / denom;
    if (s >= 0.0 && s <= nearest && u >= 0.0 && u <= 1.0) {
      nearest = s;
      best.hit = true;
      best.range = s;
      best.segment = static_cast<int>(i);
    }
  }
  return best;
}

Eigen::Vector2d WallMap::Normal(std::size_t i) const {
  const Eigen::Vector2d e = (segments_.at(i).b - segments_.at(i).a).normalized();
  return {-e.y(), e.x()};
}

std::vector<std::string> ShippedWallMapNames() { return {"room_corridor"}; }

WallMap ShippedWallMap(const std::string& name) {
  if (name == "room_corridor") return RoomCorridor();
  std::string known;
  for (const auto& n : ShippedWallMapNames()) known += (known.empty() ? "" : ", ") + n;
  EPC_CHECK(false, "unknown wall map '" << name << "' (known: " << known << ")");
  return {};
}

}  // namespace epc
