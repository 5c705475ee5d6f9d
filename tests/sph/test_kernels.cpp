#include <gtest/gtest.h>

#include <random>

#include <Eigen/Core>

#include "hemo/kernels.hpp"

using namespace hemo;

TEST(CubicSpline, IntegratesToOneOnAFineLattice) {
  for (float h : {0.004f, 1.0f}) {
    const CubicSplineKernel W(h);
    const int n = 60;  // lattice spacing h / 30
    const double dx = 2.0 * h / n;
    double sum = 0.0;
    for (int i = -n; i <= n; ++i)
      for (int j = -n; j <= n; ++j)
        for (int k = -n; k <= n; ++k)
          sum += W.value(static_cast<float>(dx * std::sqrt(double(i * i + j * j + k * k))));
    EXPECT_NEAR(sum * dx * dx * dx, 1.0, 1e-3) << "h = " << h;
  }
}

TEST(CubicSpline, CompactSupportAndPositive) {
  const CubicSplineKernel W(2.0f);
  EXPECT_EQ(W.value(2.0f), 0.0f);
  EXPECT_EQ(W.value(3.0f), 0.0f);
  EXPECT_EQ(W.gradient_factor(2.0f), 0.0f);
  for (float r = 0.0f; r < 2.0f; r += 0.01f) EXPECT_GT(W.value(r), 0.0f) << r;
}

TEST(CubicSpline, GradientIsAntisymmetricAndMatchesFiniteDifferences) {
  const float h = 0.004f;
  const CubicSplineKernel W(h);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-h, h);
  for (int t = 0; t < 1000; ++t) {
    const Eigen::Vector3f x(u(rng), u(rng), u(rng));
    const float r = x.norm();
    const Eigen::Vector3f g = W.gradient_factor(r) * x;
    const Eigen::Vector3f gm = W.gradient_factor((-x).norm()) * (-x);
    EXPECT_EQ(g, -gm);
    if (r > 0.05f * h && r < 0.95f * h && std::abs(r - 0.5f * h) > 0.02f * h) {
      const double e = 1e-4 * h;
      const double fd = (double(W.value(r + float(e))) - W.value(r - float(e))) / (2 * e);
      EXPECT_NEAR(W.gradient_factor(r) * r, fd, 1e-3 * std::abs(W.value_at_zero() / h) + 1e-3 * std::abs(fd))
          << "r/h = " << r / h;
    }
  }
}

TEST(CubicSpline, GradientSumVanishesOnASymmetricLattice) {
  const float h = 0.004f, d = h / 2;
  const CubicSplineKernel W(h);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int i = -3; i <= 3; ++i)
    for (int j = -3; j <= 3; ++j)
      for (int k = -3; k <= 3; ++k) {
        const Eigen::Vector3f x(d * i, d * j, d * k);
        sum += (W.gradient_factor(x.norm()) * x).cast<double>();
      }
  EXPECT_LT(sum.norm(), 1e-3 * W.value_at_zero() / h);
}

TEST(CubicSpline, ValueAndGradientInOneCallEqualTheSeparateOnes) {
  const float h = 0.004f;
  const CubicSplineKernel W(h);
  // Across both pieces, at the joint q = 0.5, at r = 0 and beyond the support.
  for (int k = 0; k <= 1100; ++k) {
    const float r = h * 1.1f * static_cast<float>(k) / 1100.0f;
    float w = -1.0f, g = -1.0f;
    W.value_and_gradient(r, w, g);
    EXPECT_EQ(w, W.value(r)) << "r = " << r;
    EXPECT_EQ(g, W.gradient_factor(r)) << "r = " << r;
  }
}
