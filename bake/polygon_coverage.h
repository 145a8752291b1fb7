// Exact-area coverage of a convex polygon over a grid of unit pixels, the 2D core of the exact
// box-filtered section rasterizer (section_raster.cpp; issue 11 "Exact box filter").
//
// Pixel (i, j) is the unit square [i, i+1) x [j, j+1) of the polygon's plane. For every pixel the
// polygon overlaps, forEachPixelCoverage reports the exact area of the overlap and its centroid
// (so a density linear over the polygon is integrated exactly too: area times the value at the
// centroid). The polygon is clipped to each pixel row, then to each pixel of the row
// (Sutherland-Hodgman against axis-aligned lines, the clipped coordinate set exactly); pixels
// whose four corners lie inside the row's polygon are fully covered and skip the clip. The areas
// reported over all pixels sum to the polygon's area up to rounding (a partition of the plane).
// Cost: O(boundary pixels x vertices + interior pixels).
#pragma once
#include <algorithm>
#include <array>
#include <cmath>

namespace caustic::bake {

// Trivially default-constructible (no member initializers): the polygons' vertex arrays are
// built per sub-slice and per pixel, and zeroing them was a noticeable part of the rasterizer's
// time (measurements: docs/design-measurements.md, "Point2 without member initializers").
// Point2{} is still zero; a plain `Point2 p;` is uninitialized.
struct Point2 {
  double x, y;
};

// A convex polygon, counter-clockwise. A triangle clipped by a few half-planes and by a pixel's
// four sides has at most 3 + 6 vertices; the capacity leaves room.
struct Polygon2 {
  static constexpr int kCapacity = 16;
  std::array<Point2, kCapacity> v;
  int n = 0;
  void add(const Point2& p) {
    if (n < kCapacity) v[n++] = p;
  }
};

// Twice the signed area (positive for counter-clockwise).
inline double doubleSignedArea(const Polygon2& p) {
  double a = 0.0;
  for (int i = 0, j = p.n - 1; i < p.n; j = i++) a += p.v[j].x * p.v[i].y - p.v[i].x * p.v[j].y;
  return a;
}

// Area and centroid of a convex polygon (shoelace). Zero area gives the vertex mean.
inline double areaAndCentroid(const Polygon2& p, Point2& centroid) {
  double a2 = 0.0, cx = 0.0, cy = 0.0;
  if (p.n < 3) {
    centroid = p.n ? p.v[0] : Point2{};
    return 0.0;
  }
  const Point2 o = p.v[0];  // relative to a vertex: less cancellation far from the origin
  for (int i = 1; i + 1 < p.n; ++i) {
    const double ax = p.v[i].x - o.x, ay = p.v[i].y - o.y, bx = p.v[i + 1].x - o.x, by = p.v[i + 1].y - o.y;
    const double t = ax * by - bx * ay;
    a2 += t;
    cx += t * (ax + bx);
    cy += t * (ay + by);
  }
  if (a2 == 0.0) {
    double sx = 0.0, sy = 0.0;
    for (int i = 0; i < p.n; ++i) sx += p.v[i].x, sy += p.v[i].y;
    centroid = {sx / p.n, sy / p.n};
    return 0.0;
  }
  centroid = {o.x + cx / (3.0 * a2), o.y + cy / (3.0 * a2)};
  return 0.5 * std::abs(a2);
}

// Keeps the part of `in` where a*x + b*y <= c. (The edges are visited in order, p = v[i] and
// q = v[i + 1], the last one back to v[0], without an integer remainder per vertex.)
inline void clipHalfPlane(const Polygon2& in, double a, double b, double c, Polygon2& out) {
  out.n = 0;
  for (int i = 0; i < in.n; ++i) {
    const Point2& p = in.v[i];
    const Point2& q = in.v[i + 1 < in.n ? i + 1 : 0];
    const double dp = a * p.x + b * p.y - c, dq = a * q.x + b * q.y - c;
    if (dp <= 0.0) out.add(p);
    if ((dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0)) {
      const double t = dp / (dp - dq);
      out.add({p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)});
    }
  }
}

// Keeps the part with coordinate kAxis (0: x, 1: y) >= bound (kKeepAbove) or <= bound; the
// crossing points get that coordinate exactly, so neighbouring pixels share their clipped edges bit
// for bit. (Axis and side are template parameters: this is the rasterizer's innermost loop.)
template <int kAxis, bool kKeepAbove>
inline void clipAxis(const Polygon2& in, double bound, Polygon2& out) {
  out.n = 0;
  auto coord = [](const Point2& p) { return kAxis == 0 ? p.x : p.y; };
  for (int i = 0; i < in.n; ++i) {
    const Point2& p = in.v[i];
    const Point2& q = in.v[i + 1 < in.n ? i + 1 : 0];
    const double dp = kKeepAbove ? bound - coord(p) : coord(p) - bound;
    const double dq = kKeepAbove ? bound - coord(q) : coord(q) - bound;
    if (dp <= 0.0) out.add(p);
    if ((dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0)) {
      const double t = dp / (dp - dq);
      Point2 x{p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)};
      (kAxis == 0 ? x.x : x.y) = bound;
      out.add(x);
    }
  }
}

// Calls visit(i, j, area, centroid) for every pixel (i, j) with i in [iLo, iHi], j in [jLo, jHi]
// that the convex counter-clockwise polygon covers with positive area. Pixels outside the range
// are not visited (their share of the area is simply not reported).
template <class Visit>
void forEachPixelCoverage(const Polygon2& poly, int iLo, int iHi, int jLo, int jHi, Visit&& visit) {
  if (poly.n < 3) return;
  double yMin = poly.v[0].y, yMax = yMin, xMin0 = poly.v[0].x, xMax0 = xMin0;
  for (int k = 1; k < poly.n; ++k) {
    yMin = std::min(yMin, poly.v[k].y), yMax = std::max(yMax, poly.v[k].y);
    xMin0 = std::min(xMin0, poly.v[k].x), xMax0 = std::max(xMax0, poly.v[k].x);
  }
  const int j0 = std::max(jLo, int(std::floor(yMin))), j1 = std::min(jHi, int(std::floor(yMax)));
  // A polygon inside one pixel (a thin beam's slice): its own area and centroid.
  if (int(std::floor(yMin)) == int(std::floor(yMax)) && int(std::floor(xMin0)) == int(std::floor(xMax0))) {
    const int i = int(std::floor(xMin0)), j = int(std::floor(yMin));
    if (i < iLo || i > iHi || j < jLo || j > jHi) return;
    Point2 c;
    const double area = areaAndCentroid(poly, c);
    if (area > 0.0) visit(i, j, area, c);
    return;
  }
  Polygon2 tmp, row, cell, cell2;
  for (int j = j0; j <= j1; ++j) {
    clipAxis<1, true>(poly, double(j), tmp);
    clipAxis<1, false>(tmp, double(j + 1), row);
    if (row.n < 3) continue;
    double xMin = row.v[0].x, xMax = xMin;
    // The chords at the row's bottom and top edges: where the polygon spans the whole row, the
    // pixels between both chords are fully covered (their four corners are inside).
    double bottomLo = 1e300, bottomHi = -1e300, topLo = 1e300, topHi = -1e300;
    for (int k = 0; k < row.n; ++k) {
      const Point2& p = row.v[k];
      xMin = std::min(xMin, p.x), xMax = std::max(xMax, p.x);
      if (p.y == double(j)) bottomLo = std::min(bottomLo, p.x), bottomHi = std::max(bottomHi, p.x);
      if (p.y == double(j + 1)) topLo = std::min(topLo, p.x), topHi = std::max(topHi, p.x);
    }
    const double fullLo = std::max(bottomLo, topLo), fullHi = std::min(bottomHi, topHi);
    const int i0 = std::max(iLo, int(std::floor(xMin))), i1 = std::min(iHi, int(std::floor(xMax)));
    for (int i = i0; i <= i1; ++i) {
      if (double(i) >= fullLo && double(i + 1) <= fullHi) {
        visit(i, j, 1.0, Point2{i + 0.5, j + 0.5});
        continue;
      }
      clipAxis<0, true>(row, double(i), cell);
      clipAxis<0, false>(cell, double(i + 1), cell2);
      Point2 c;
      const double area = areaAndCentroid(cell2, c);
      if (area > 0.0) visit(i, j, area, c);
    }
  }
}

}  // namespace caustic::bake
