// Smoothness of the baked fluence where the true fluence is smooth (issue 11, Tests: "the
// relative deviation of voxels from a low-order fit is at most 0.2% rms (no aliasing pattern)").
//
// Scene: data/scenes/glass_sphere.json with max_specular_events 2, so that only the refracted
// path (in, out) reaches the floor inside the sphere's shadow: no weak inner-reflection path
// starts or ends there, and between the central focus and the caustic's rim the true irradiance
// is smooth. Region: the floor layer (k = 0), 0.2 <= r <= 0.4 from the axis (the focus is at
// r < 0.05, its cusp ring near r = 0.12, the shadow's edge at r ~ 0.73).
//
// Measure: at every voxel of the region, the least-squares quadratic in (i, j) over its 5 x 5
// neighbourhood (Savitzky-Golay), and the voxel's relative deviation from the fit's value there.
// A smooth field deviates by its third derivatives only; beams that each carry one flux density
// show as steps between neighbouring beams. Measured (2 cores, commit of this test): the default
// light image (64 + 5 levels) 0.10% rms; at 32 + 3 levels 5.3% rms (1.0% with the wavefront
// flux model); a 10^8-photon estimate 0.49% (its noise). Tolerance 0.2% rms (the issue's); the
// largest single deviation is reported, not held.
#include "bake/baker.h"
#include "bake_quietly.h"
#include "scene/scene_json.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>

using namespace caustic;

namespace {

// Weights of the centre value of the least-squares quadratic 1, x, y, x^2, xy, y^2 over the
// 5 x 5 window: solve the 6 x 6 normal equations once, for the row that gives the constant term.
std::array<double, 25> quadraticCentreWeights() {
  std::array<std::array<double, 6>, 25> basis;
  for (int a = -2; a <= 2; ++a)
    for (int b = -2; b <= 2; ++b) basis[size_t((a + 2) * 5 + (b + 2))] = {1.0, double(a), double(b), double(a * a), double(a * b), double(b * b)};
  double m[6][7] = {};  // [X^T X | e_0]
  for (const auto& row : basis)
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) m[r][c] += row[size_t(r)] * row[size_t(c)];
  m[0][6] = 1.0;
  for (int c = 0; c < 6; ++c) {  // Gauss-Jordan with partial pivoting
    int p = c;
    for (int r = c + 1; r < 6; ++r)
      if (std::abs(m[r][c]) > std::abs(m[p][c])) p = r;
    for (int k = 0; k < 7; ++k) std::swap(m[c][k], m[p][k]);
    for (int r = 0; r < 6; ++r) {
      if (r == c) continue;
      const double f = m[r][c] / m[c][c];
      for (int k = 0; k < 7; ++k) m[r][k] -= f * m[c][k];
    }
  }
  // (X^T X)^-1 e_0 (symmetric), then the weights X (X^T X)^-1 e_0.
  double g[6];
  for (int r = 0; r < 6; ++r) g[r] = m[r][6] / m[r][r];
  std::array<double, 25> w{};
  for (size_t k = 0; k < 25; ++k)
    for (int r = 0; r < 6; ++r) w[k] += basis[k][size_t(r)] * g[r];
  return w;
}

}  // namespace

TEST(Smoothness, RefractedCausticInsideIsSmoothAtDefaultSettings) {
  Scene scene = loadScene(std::string(CAUSTICS_DATA_DIR) + "/scenes/glass_sphere.json");
  scene.bake.maxSpecularEvents = 2;
  const bake::BakeResult result = test::bakeQuietly(scene);
  ASSERT_TRUE(result.fluence);
  const double h = scene.bake.voxelSize;
  const std::array<double, 25> w = quadraticCentreWeights();
  double sum = 0.0;  // weights of a fit's centre value sum to 1
  for (double x : w) sum += x;
  ASSERT_NEAR(sum, 1.0, 1e-12);
  auto acc = result.fluence->getConstAccessor();
  const int n = int(std::ceil(0.4 / h)) + 2;
  double sq = 0.0, worst = 0.0;
  int count = 0;
  for (int i = -n; i <= n; ++i)
    for (int j = -n; j <= n; ++j) {
      const double r = std::hypot(i * h, j * h);
      if (r < 0.2 || r > 0.4) continue;
      double fit = 0.0;
      for (int a = -2; a <= 2; ++a)
        for (int b = -2; b <= 2; ++b) fit += w[size_t((a + 2) * 5 + (b + 2))] * acc.getValue(openvdb::Coord(i + a, j + b, 0));
      ASSERT_GT(fit, 0.0) << "no caustic at voxel (" << i << ", " << j << ", 0)";
      const double dev = acc.getValue(openvdb::Coord(i, j, 0)) / fit - 1.0;
      sq += dev * dev;
      worst = std::max(worst, std::abs(dev));
      ++count;
    }
  ASSERT_GT(count, 500);
  const double rms = std::sqrt(sq / count);
  EXPECT_LE(rms, 2e-3) << "relative deviation from the local quadratic fit: rms " << rms << ", max " << worst
                       << " over " << count << " voxels";
  ::testing::Test::RecordProperty("rms", std::to_string(rms));
  ::testing::Test::RecordProperty("max", std::to_string(worst));
}
