// Exact-area pixel coverage (bake/polygon_coverage.h), the 2D core of the box-filtered rasterizer.
//  * Partition: over random convex polygons (seeded), the areas reported for all pixels sum to the
//    polygon's area to 1e-12 relative (only rounding: every piece is an exact clip).
//  * Per pixel: each reported area and centroid equals an independent computation, the polygon
//    clipped to the pixel by four general half-planes (clipHalfPlane, not the axis clipper the
//    scan uses), to 1e-12; pixels not reported have no overlap by that computation.
//  * A linear density integrates exactly by area x value at the centroid (checked against the
//    polygon's own first moments).
#include "bake/polygon_coverage.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <utility>

using namespace caustic::bake;

namespace {

// Convex hull (monotone chain) of random points: a convex counter-clockwise polygon.
Polygon2 randomConvexPolygon(std::mt19937_64& rng, double scale, double offset) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Point2> pts(3 + rng() % 6);
  for (Point2& p : pts) p = {offset + scale * u(rng), offset + 0.7 * scale * u(rng)};
  std::sort(pts.begin(), pts.end(), [](const Point2& a, const Point2& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  auto cross = [](const Point2& o, const Point2& a, const Point2& b) {
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
  };
  std::vector<Point2> hull(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], pts[i - 1]) <= 0) --k;
    hull[k++] = pts[i - 1];
  }
  Polygon2 poly;
  for (size_t i = 0; i + 1 < k; ++i) poly.add(hull[i]);
  return poly;
}

}  // namespace

TEST(PolygonCoverage, PartitionsTheAreaAndMatchesIndependentClipping) {
  std::mt19937_64 rng(20261215);
  for (int trial = 0; trial < 300; ++trial) {
    const double scale = trial < 100 ? 0.3 : (trial < 200 ? 3.0 : 12.0);  // sub-pixel to many pixels
    const Polygon2 poly = randomConvexPolygon(rng, scale, trial % 2 ? 0.37 : -5.5);
    if (poly.n < 3) continue;
    Point2 c;
    const double area = areaAndCentroid(poly, c);
    std::map<std::pair<int, int>, std::pair<double, Point2>> reported;
    double sum = 0.0;
    forEachPixelCoverage(poly, -1000, 1000, -1000, 1000, [&](int i, int j, double a, const Point2& centroid) {
      EXPECT_TRUE(reported.emplace(std::make_pair(i, j), std::make_pair(a, centroid)).second) << "pixel twice";
      sum += a;
    });
    EXPECT_NEAR(sum, area, 1e-12 * std::max(1.0, area)) << "trial " << trial;
    // Independent per-pixel clipping over the polygon's bounding box.
    double xMin = 1e300, xMax = -1e300, yMin = 1e300, yMax = -1e300;
    for (int k = 0; k < poly.n; ++k)
      xMin = std::min(xMin, poly.v[k].x), xMax = std::max(xMax, poly.v[k].x), yMin = std::min(yMin, poly.v[k].y),
      yMax = std::max(yMax, poly.v[k].y);
    for (int j = int(std::floor(yMin)); j <= int(std::floor(yMax)); ++j)
      for (int i = int(std::floor(xMin)); i <= int(std::floor(xMax)); ++i) {
        Polygon2 a, b;
        clipHalfPlane(poly, -1.0, 0.0, -double(i), a);  // x >= i
        clipHalfPlane(a, 1.0, 0.0, double(i + 1), b);   // x <= i + 1
        clipHalfPlane(b, 0.0, -1.0, -double(j), a);     // y >= j
        clipHalfPlane(a, 0.0, 1.0, double(j + 1), b);   // y <= j + 1
        Point2 cc;
        const double expected = areaAndCentroid(b, cc);
        const auto it = reported.find({i, j});
        if (it == reported.end()) {
          EXPECT_LT(expected, 1e-12) << "missed pixel " << i << "," << j << " trial " << trial;
          continue;
        }
        EXPECT_NEAR(it->second.first, expected, 1e-12) << "pixel " << i << "," << j << " trial " << trial;
        if (expected > 1e-9) {
          EXPECT_NEAR(it->second.second.x, cc.x, 1e-9);
          EXPECT_NEAR(it->second.second.y, cc.y, 1e-9);
        }
      }
    // First moments: sum of area x centroid over pixels equals area x centroid of the polygon.
    double mx = 0.0, my = 0.0;
    for (const auto& [key, v] : reported) mx += v.first * v.second.x, my += v.first * v.second.y;
    EXPECT_NEAR(mx, area * c.x, 1e-9 * std::max(1.0, area * (std::abs(c.x) + 1.0)));
    EXPECT_NEAR(my, area * c.y, 1e-9 * std::max(1.0, area * (std::abs(c.y) + 1.0)));
  }
}

TEST(PolygonCoverage, RangeLimitsAndAxisAlignedEdges) {
  // A square exactly on pixel lines covers its pixels fully, once each.
  Polygon2 sq;
  for (Point2 p : {Point2{1, 1}, Point2{4, 1}, Point2{4, 3}, Point2{1, 3}}) sq.add(p);
  int count = 0;
  double sum = 0.0;
  forEachPixelCoverage(sq, -10, 10, -10, 10, [&](int i, int j, double a, const Point2& c) {
    EXPECT_DOUBLE_EQ(a, 1.0);
    EXPECT_DOUBLE_EQ(c.x, i + 0.5);
    EXPECT_DOUBLE_EQ(c.y, j + 0.5);
    ++count, sum += a;
  });
  EXPECT_EQ(count, 6);
  EXPECT_DOUBLE_EQ(sum, 6.0);
  // Restricted to a range, only pixels inside it are visited.
  count = 0;
  forEachPixelCoverage(sq, 2, 2, 1, 1, [&](int i, int j, double, const Point2&) {
    EXPECT_EQ(i, 2);
    EXPECT_EQ(j, 1);
    ++count;
  });
  EXPECT_EQ(count, 1);
}
