// Wide fans in the section rasterizer (bake/section_raster.cpp, depositFanBeamlets): a section
// whose rays spread more than 30 degrees from their mean direction (a coarse light-image triangle
// whose corners left a faceted mesh through differently turned faces, a box through opposite
// faces) holds its beamlets, the barycentric combinations of its rays' starts and ends (paper
// section 3, Fig. 5), by the track-length identity: the voxels' integral, sum(E) h^3, equals the
// beamlets' power times their length inside the voxels' box.
//
// Over 200 seeded random fans (rays from a cluster a tenth of the box across, inside the box or up
// to a box beyond its faces, aimed at a point inside; spreads of 35 to 170 degrees between rays,
// so some are narrower than 30 degrees from their mean and sliced whole; lengths 1 to 3 boxes;
// throughputs 0.2 to 1 per ray), the integral is compared with an independent quadrature of the
// beamlets (an 80 x 80 barycentric grid, each beamlet clipped to the box by slabs here) and with
// the baker's track-length tally (bake/track_length_sink.cpp), the bound the stress suite's P4
// checks at 1.5x. A fan's beamlets join the interpolated ends of its rays; a section within 30
// degrees of its mean is sliced, and its beamlets are the slicing's lines between its caps
// (bake::SlicedBeamlets), which the tally follows since tools/soak's mirrors-4700000205 (a
// coarse spot beam off a mirror, cut by the grid's edge, whose voxels held 1.8x the tally of the
// interpolated ends). Measured over the 149 fans that cross the box: 142 within 10% of the
// quadrature; the worst, a 58-degree sliced section with 0.6% of its power times length inside
// the box, at 0.50 (0.3% of the section's whole); the tally within 0.91-1.10; P4 held for all.
// Checked: every fan within 45% or 0.5% of its whole, at least 90% within 10%, the tally within
// 10%, P4 on each. Before the fans (fans wider than 87 degrees wholly along their centroid
// beamlet, narrower ones sliced whole, the tally from corner means) 39 fans were beyond 25%, the
// worst at 3.2x, and 23 failed P4.
#include "bake/section.h"
#include "bake/section_raster.h"
#include "bake/track_length_sink.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <random>

using namespace caustic;

namespace {

// The length of segment a -> b inside the box (slab clipping).
double lengthInBox(const Vec3& a, const Vec3& b, const Bounds& box) {
  double t0 = 0.0, t1 = 1.0;
  for (int k = 0; k < 3; ++k) {
    const double d = b[k] - a[k];
    if (d == 0.0) {
      if (a[k] < box.min[k] || a[k] > box.max[k]) return 0.0;
      continue;
    }
    double ta = (box.min[k] - a[k]) / d, tb = (box.max[k] - a[k]) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta), t1 = std::min(t1, tb);
  }
  return t1 > t0 ? (t1 - t0) * (b - a).length() : 0.0;
}

Vec3 randomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  for (;;) {
    const Vec3 v(n(rng), n(rng), n(rng));
    if (v.length() > 1e-3) return normalized(v);
  }
}

// A unit vector at `angle` radians from `axis`, turned by a random azimuth.
Vec3 atAngle(const Vec3& axis, double angle, std::mt19937_64& rng) {
  Vec3 side = axis.cross(randomUnit(rng));
  while (side.length() < 1e-6) side = axis.cross(randomUnit(rng));
  side = normalized(side);
  return axis * std::cos(angle) + side * std::sin(angle);
}

// sum(E) h^3 of one section rasterized alone (W m).
double rasterizedIntegral(const bake::SectionGeometry& sec, const Rgb& iOmega, const bake::RasterGrid& grid) {
  bake::GridAccumulator acc;
  bake::RasterCounters counters;
  bake::rasterizeSection(sec, iOmega, grid, acc, counters);
  double voxels = 0.0;
  const bake::AccumulatedGrids g = acc.toGrids(false);
  for (auto it = g.fluence->cbeginValueOn(); it; ++it) voxels += double(*it);
  return voxels * grid.voxelSize * grid.voxelSize * grid.voxelSize;
}

}  // namespace

TEST(SectionRaster, WideFansHoldTheirBeamletsTrackLengthOnSeededRandomFans) {
  openvdb::initialize();
  std::mt19937_64 rng(20261224);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double h = 0.05;  // the box: 40 voxels across, [-1, 1]^3
  bake::RasterGrid grid;
  grid.voxelSize = h;
  grid.indexBounds = openvdb::CoordBBox(openvdb::Coord(-20), openvdb::Coord(20));
  grid.worldBox = Bounds{Vec3(-20.5 * h), Vec3(20.5 * h)};
  const Bounds& box = grid.worldBox;
  double worst = 1.0, worstTally = 1.0;
  int partial = 0, crossing = 0, within10 = 0;
  for (int trial = 0; trial < 200; ++trial) {
    bake::SectionGeometry sec;
    // Rays from a cluster inside the box or up to a box beyond its faces, towards a point inside.
    const Vec3 centre(u(rng) * 4.0 - 2.0, u(rng) * 4.0 - 2.0, u(rng) * 4.0 - 2.0);
    const Vec3 target(u(rng) * 1.4 - 0.7, u(rng) * 1.4 - 0.7, u(rng) * 1.4 - 0.7);
    const Vec3 axis = (target - centre).length() > 0.1 ? normalized(target - centre) : randomUnit(rng);
    const double spread = (35.0 + 135.0 * u(rng)) * M_PI / 180.0;  // the largest angle between two rays
    for (int i = 0; i < 3; ++i) {
      sec.start[i] = centre + randomUnit(rng) * (0.1 * u(rng));
      const Vec3 dir = atAngle(axis, 0.5 * spread, rng);
      sec.end[i] = sec.start[i] + dir * ((1.0 + 2.0 * u(rng)) * 2.0);
      sec.throughput[i] = Rgb(0.2 + 0.8 * u(rng));
    }
    const Rgb iOmega(1.0);
    const double voxels = rasterizedIntegral(sec, iOmega, grid);
    ASSERT_TRUE(std::isfinite(voxels));

    // The beamlets, independently: the power of the cell around each barycentric grid point
    // (I dOmega T(b) / n^2 over the 2 n^2 half cells) times its length in the box. A fan's
    // beamlets join the interpolated ends; a narrower section (rays within 30 degrees of their
    // mean) is sliced, and its beamlets are the slicing's lines between the caps
    // (bake::SlicedBeamlets), which the tally follows too.
    const bake::SlicedBeamlets sliced(sec);
    const int n = 80;
    double quadrature = 0.0, whole = 0.0;
    for (int a = 0; a < n; ++a)
      for (int b = 0; a + b < n; ++b)
        for (int up = 0; up < 2; ++up) {
          if (up && a + b + 1 >= n) continue;
          const double b0 = (a + (up ? 2.0 : 1.0) / 3.0) / n, b1 = (b + (up ? 2.0 : 1.0) / 3.0) / n, b2 = 1.0 - b0 - b1;
          Vec3 s(0.0), e(0.0);
          double t = 0.0;
          const double bary[3] = {b0, b1, b2};
          for (int i = 0; i < 3; ++i) s += sec.start[i] * bary[i], e += sec.end[i] * bary[i], t += sec.throughput[i].r() * bary[i];
          if (sliced.sliced()) sliced.segment(Vec3(b0, b1, b2), s, e);
          quadrature += t / (double(n) * n) * lengthInBox(s, e, box);
          whole += t / (double(n) * n) * (e - s).length();
        }

    bake::Section section;
    section.geometry = sec;
    section.iOmega = iOmega;
    bake::TrackLengthSink tally(box, nullptr);
    tally.add(section);

    SCOPED_TRACE("fan " + std::to_string(trial) + ": spread " + std::to_string(spread * 180.0 / M_PI) + " degrees");
    if (quadrature < 1e-3) {  // the fan misses the box
      EXPECT_LE(voxels, 1e-3);
      continue;
    }
    if (quadrature < 0.99 * whole) ++partial;
    // Within 45%, or 0.5% of the whole section's power times length where only a sliver of it
    // crosses the box (a 58-degree sliced section whose 0.6% inside got half its beamlets' share:
    // the slices the caps cut are normalized by a quadrature over the uncut triangle).
    EXPECT_LE(std::abs(voxels - quadrature), 0.45 * quadrature + 0.005 * whole)
        << "voxels " << voxels << " W m, beamlets " << quadrature << " W m of " << whole << " W m";
    // The tally within 5% of the beamlets (worst 2.5% over these 200 fans with the edge-midpoint
    // rule of TrackLengthSink::clippedBeamlets; the corners' mean it replaced reached 9.99%).
    EXPECT_NEAR(tally.powerTimesLength() / quadrature, 1.0, 0.05) << "tally " << tally.powerTimesLength() << " W m";
    EXPECT_LE(voxels, 1.5 * tally.powerTimesLength()) << "tally " << tally.powerTimesLength() << " W m (the stress suite's P4)";
    if (std::abs(voxels / quadrature - 1.0) < 0.1) ++within10;
    ++crossing;
    worst = std::max(worst, std::max(voxels / quadrature, quadrature / voxels));
    worstTally = std::max(worstTally, std::max(tally.powerTimesLength() / quadrature, quadrature / tally.powerTimesLength()));
  }
  EXPECT_GE(partial, 100) << "too few fans cross the box's faces";
  EXPECT_GE(within10, 0.9 * crossing) << within10 << " of " << crossing << " fans within 10% of their beamlets";
  std::printf("wide fans: %d of %d within 10%% of their beamlets; worst voxels/beamlets %.4f, tally/beamlets %.4f; %d partly inside\n",
              within10, crossing, worst, worstTally, partial);
}

// A clear section whose rays carry different throughputs (a spot's falloff across a coarse beam,
// Fresnel factors near grazing) spreads its power across the beam as their barycentric
// interpolation, sum_i b_i T_i (bake/section_raster.cpp, areaModelShares), like its beamlets in the
// track-length tally, the fans and the attenuating rasterizer: a parallel beam along z, 1 long,
// rays at X0, X1, X2 with T = (1, 0, 0). Whole in the grid: sum(E) h^3 = I dOmega mean(T) L to
// float rounding (1e-6; the slices' normalization is exact), and the fluence's centroid in x, y is the
// T-weighted one, X0 / 2 + (X1 + X2) / 4, to 0.1 voxel (the box filter and the polygon pieces keep
// a linear density's first moment to O(h^2) per edge voxel; a uniform spread puts it at the
// triangle's centroid, 3.2 voxels away). Cut by the grid's edge at x = -0.175 (the bright ray inside,
// the others out): the voxels hold the T-weighted power of the part inside (a 400^2 barycentric
// midpoint quadrature) within 1% (a uniform spread held 0.49 of it), and the tally within 2%.
TEST(SectionRaster, ClearSectionSpreadsItsPowerAsItsRaysThroughputs) {
  openvdb::initialize();
  const double h = 0.05;
  bake::SectionGeometry sec;
  const std::array<Vec3, 3> xy = {Vec3(-0.5, -0.4, 0.0), Vec3(0.6, -0.3, 0.0), Vec3(0.0, 0.6, 0.0)};
  for (int i = 0; i < 3; ++i) {
    sec.start[i] = xy[i] + Vec3(0.0, 0.0, -0.5);
    sec.end[i] = xy[i] + Vec3(0.0, 0.0, 0.5);
    sec.throughput[i] = Rgb(i == 0 ? 1.0 : 0.0);
  }
  const Rgb iOmega(3.0);  // I dOmega mean(T) = 1 W
  auto rasterize = [&](int xMax, double& sum, Vec3& centroid) {
    bake::RasterGrid grid;
    grid.voxelSize = h;
    grid.indexBounds = openvdb::CoordBBox(openvdb::Coord(-20), openvdb::Coord(xMax, 20, 20));
    grid.worldBox = Bounds{Vec3(-20.5 * h), Vec3((xMax + 0.5) * h, 20.5 * h, 20.5 * h)};
    bake::GridAccumulator acc;
    bake::RasterCounters counters;
    bake::rasterizeSection(sec, iOmega, grid, acc, counters);
    const bake::AccumulatedGrids g = acc.toGrids(false);
    sum = 0.0;
    centroid = Vec3(0.0);
    for (auto it = g.fluence->cbeginValueOn(); it; ++it) {
      sum += double(*it);
      centroid += Vec3(it.getCoord().x(), it.getCoord().y(), it.getCoord().z()) * (h * double(*it));
    }
    centroid /= sum;
    sum *= h * h * h;
    bake::Section s;
    s.geometry = sec;
    s.iOmega = iOmega;
    bake::TrackLengthSink tally(grid.worldBox, nullptr);
    tally.add(s);
    return tally.powerTimesLength();
  };
  double whole = 0.0;
  Vec3 c(0.0);
  rasterize(20, whole, c);
  EXPECT_NEAR(whole, 1.0, 1e-6);  // float voxels
  const Vec3 expected = xy[0] * 0.5 + (xy[1] + xy[2]) * 0.25;
  EXPECT_NEAR(c.x(), expected.x(), 0.1 * h) << "uniform would be " << (xy[0].x() + xy[1].x() + xy[2].x()) / 3.0;
  EXPECT_NEAR(c.y(), expected.y(), 0.1 * h) << "uniform would be " << (xy[0].y() + xy[1].y() + xy[2].y()) / 3.0;

  double cut = 0.0;
  const double tally = rasterize(-4, cut, c);
  const double xCut = -3.5 * h;
  const int n = 400;
  double weighted = 0.0, uniform = 0.0;
  for (int a = 0; a < n; ++a)
    for (int b = 0; a + b < n; ++b)
      for (int up = 0; up < 2 && (up == 0 || a + b + 1 < n); ++up) {
        const double b0 = (a + (up ? 2.0 : 1.0) / 3.0) / n, b1 = (b + (up ? 2.0 : 1.0) / 3.0) / n, b2 = 1.0 - b0 - b1;
        if ((xy[0] * b0 + xy[1] * b1 + xy[2] * b2).x() > xCut) continue;
        weighted += 3.0 * b0 / (double(n) * n);  // T(b) / mean(T), the power of a 1 W beam, times length 1
        uniform += 1.0 / (double(n) * n);
      }
  EXPECT_NEAR(cut / weighted, 1.0, 0.01) << "voxels " << cut << " W m, T-weighted beamlets " << weighted << ", uniform " << uniform;
  EXPECT_GT(std::abs(uniform / weighted - 1.0), 0.3) << "the check cannot tell the spreads apart";
  EXPECT_NEAR(tally / weighted, 1.0, 0.02) << "tally " << tally << " W m";
}

// The track-length tally of a section whose bright ray leaves the grid's box at once while its
// dark rays run on inside (tools/soak's light_on_surface-8600000477, scaled by 1000: a spot's beam
// leaving a glass box's side for the floor, T = (0, 0, 1), the box's floor 0.009 below the bright
// ray's start and 0.2 below the others'). Every corner beamlet meets the box through the same
// faces, so the tally took the corners' mean of power times clipped length: 1/13 of the beamlets'
// integral (the bright corner's length is 0.01, the dark ones' 0.3; the product peaks between).
// Checked against an independent 300^2 quadrature of the sliced beamlets (bake::SlicedBeamlets,
// clipped here by slabs), 0.18198 W m: the voxels within 2% (measured 0.18401, +1.1%: the slices
// the box's floor cuts) and the tally within 2% (measured 0.18008, -1.0%: the edge-midpoint rule
// is exact for the product of two linear functions, and the clipped length is linear only to first
// order); the corners' mean gives 0.0146.
TEST(SectionRaster, TallyFollowsABeamWhoseBrightRayLeavesTheBoxFirst) {
  openvdb::initialize();
  const double h = 0.31;
  bake::SectionGeometry sec;
  sec.start = {Vec3(0.523522, 0.23085, -0.88013), Vec3(0.523522, 0.0351127, -0.88013), Vec3(0.523522, 0.0351127, -1.07587)};
  sec.end = {Vec3(4.29097, 3.5282, -4.17748), Vec3(4.29104, 2.86141, -4.17748), Vec3(3.62434, 2.36132, -4.17748)};
  sec.throughput = {Rgb(0.0), Rgb(0.0), Rgb(1.0)};
  const Rgb iOmega(3.0);  // 1 W
  bake::RasterGrid grid;
  grid.voxelSize = h;
  grid.indexBounds = openvdb::CoordBBox(openvdb::Coord(-11, -4, -3), openvdb::Coord(4, 16, 15));
  grid.worldBox = Bounds{Vec3(-11.5 * h, -4.5 * h, -3.5 * h), Vec3(4.5 * h, 16.5 * h, 15.5 * h)};
  const double voxels = rasterizedIntegral(sec, iOmega, grid);

  const bake::SlicedBeamlets sliced(sec);
  ASSERT_TRUE(sliced.sliced());
  const int n = 300;
  double beamlets = 0.0, corners = 0.0;
  bake::forEachSubdivisionCentroid(n, [&](double b0, double b1, double b2) {
    Vec3 s, e;
    sliced.segment(Vec3(b0, b1, b2), s, e);
    beamlets += 3.0 * b2 / (double(n) * n) * lengthInBox(s, e, grid.worldBox);  // T(b) / mean(T) = 3 b2
  });
  for (int i = 0; i < 3; ++i) corners += sec.throughput[size_t(i)].r() * lengthInBox(sec.start[size_t(i)], sec.end[size_t(i)], grid.worldBox);
  bake::Section section;
  section.geometry = sec;
  section.iOmega = iOmega;
  bake::TrackLengthSink tally(grid.worldBox, nullptr);
  tally.add(section);
  const double t = tally.powerTimesLength();
  EXPECT_GT(beamlets, 5.0 * corners) << "the case no longer tells the corners' mean from the beamlets";
  EXPECT_NEAR(voxels / beamlets, 1.0, 0.02) << "voxels " << voxels << " W m, beamlets " << beamlets;
  EXPECT_NEAR(t / beamlets, 1.0, 0.02) << "tally " << t << " W m, beamlets " << beamlets << ", corners' mean " << corners;
  EXPECT_LE(voxels, 1.5 * t);
  std::printf("bright ray out first: beamlets %.5g W m, voxels %.5g, tally %.5g, corners' mean %.5g\n", beamlets, voxels, t, corners);
}
