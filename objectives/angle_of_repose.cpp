// Dynamic angle of repose from the end view (x, y) of the bed. Positions must be in the lab
// frame (gravity along -y) with the drum axis through the origin.
//
// Choices:
//  - Columns: [-R, R] split into equal columns as close as possible to 2 mean diameters
//    wide: narrow enough to resolve the surface, wide enough (with the whole drum length
//    projected into them) to hold many particles each.
//  - Surface point of a column: the top of the column's contiguous stack, not the plain
//    maximum (one saltating particle would lift it) and not a percentile (a percentile of a
//    column's heights depends on the column's depth, which varies across the bed and would
//    tilt the line). Walking up the column's centres in height order, the stack ends at the
//    first gap between consecutive centre heights larger than 1.5 mean diameters (one
//    diameter plus slack, so that a loose or lattice packing is not cut short). The point
//    is that particle's (x, y + radius); the same offset on every column leaves the slope.
//  - Columns kept: surface point at least 3 mean diameters inside the wall (the bed bends
//    into the wall there) and column centre within the central 70% of the occupied x range
//    (the bed's ends, the shoulder and toe, curve away from the straight middle).
//  - Line: ordinary least squares y = a + b x; angle = atan(b) in degrees, so positive when
//    the surface rises towards +x. Fewer than 2 columns (or all at one x) give angle NaN.
#include "objectives/angle_of_repose.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <utility>

namespace objectives {

namespace {

constexpr double kPi = 3.14159265358979323846;

struct SurfacePoint {
  double x, y;  // top particle's centre x and centre y + radius
};

}  // namespace

ReposeResult dynamic_angle_of_repose(const std::vector<engine::Vec3>& position,
                                     const std::vector<double>& radius, double drum_radius) {
  if (position.size() != radius.size())
    throw std::invalid_argument("dynamic_angle_of_repose: position and radius differ in size");
  ReposeResult out;
  out.angle_degrees = std::numeric_limits<double>::quiet_NaN();
  out.fit_rms = std::numeric_limits<double>::quiet_NaN();
  if (position.empty() || !(drum_radius > 0.0)) return out;

  double mean_r = 0.0;
  for (double r : radius) mean_r += r;
  mean_r /= radius.size();
  const double d = 2.0 * mean_r;
  if (!(d > 0.0)) return out;

  const double R = drum_radius;
  const int ncol = std::max(1, static_cast<int>(std::lround(2.0 * R / (2.0 * d))));
  const double w = 2.0 * R / ncol;

  // Per column: (centre y, index) pairs, sorted later by height.
  std::vector<std::vector<std::pair<double, std::size_t>>> cols(ncol);
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
  for (std::size_t i = 0; i < position.size(); ++i) {
    const double x = position[i].x;
    if (!(x >= -R && x <= R)) continue;  // outside the drum's end view: not part of the bed
    const int c = std::min(ncol - 1, static_cast<int>((x + R) / w));
    cols[c].emplace_back(position[i].y, i);
    xmin = std::min(xmin, x);
    xmax = std::max(xmax, x);
  }
  if (!(xmax > xmin)) return out;
  const double xmid = 0.5 * (xmin + xmax), half_keep = 0.35 * (xmax - xmin);

  std::vector<SurfacePoint> pts;
  for (int c = 0; c < ncol; ++c) {
    auto& col = cols[c];
    if (col.empty()) continue;
    const double xc = -R + (c + 0.5) * w;
    if (std::abs(xc - xmid) > half_keep) continue;
    std::sort(col.begin(), col.end());
    std::size_t top = 0;
    while (top + 1 < col.size() && col[top + 1].first - col[top].first <= 1.5 * d) ++top;
    const std::size_t i = col[top].second;
    const SurfacePoint p{position[i].x, position[i].y + radius[i]};
    if (R - std::hypot(p.x, p.y) < 3.0 * d) continue;
    pts.push_back(p);
  }
  out.columns_used = static_cast<int>(pts.size());
  if (pts.size() < 2) return out;

  // Least squares about the means (better conditioned than the raw normal equations).
  double mx = 0.0, my = 0.0;
  for (const auto& p : pts) {
    mx += p.x;
    my += p.y;
  }
  mx /= pts.size();
  my /= pts.size();
  double sxx = 0.0, sxy = 0.0;
  for (const auto& p : pts) {
    sxx += (p.x - mx) * (p.x - mx);
    sxy += (p.x - mx) * (p.y - my);
  }
  if (!(sxx > 0.0)) return out;
  const double b = sxy / sxx, a = my - b * mx;
  double ss = 0.0;
  for (const auto& p : pts) {
    const double r = p.y - (a + b * p.x);
    ss += r * r;
  }
  out.angle_degrees = std::atan(b) * 180.0 / kPi;
  out.fit_rms = std::sqrt(ss / pts.size());
  return out;
}

}  // namespace objectives
