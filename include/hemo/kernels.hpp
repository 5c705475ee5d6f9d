#pragma once
/// SPH smoothing kernels. Support radius h: W(r) = 0 for r >= h.
#include <cmath>
#include <numbers>

namespace hemo {

/// Cubic B-spline kernel (Monaghan 1992) written with support h (smoothing length h/2),
/// normalised in 3D: sigma = 8 / (pi h^3). Used with h = 4 r = 2 d (r particle radius, d spacing).
class CubicSplineKernel {
 public:
  explicit CubicSplineKernel(float h)
      : h_(h), inv_h_(1.0f / h), k_(8.0f / (std::numbers::pi_v<float> * h * h * h)) {}

  float support() const { return h_; }

  /// W(r) (unit: 1/m^3).
  float value(float r) const {
    const float q = r * inv_h_;
    if (q >= 1.0f) return 0.0f;
    return q <= 0.5f ? inner(q) : outer(q);
  }
  float value_at_zero() const { return k_; }
  float inverse_support() const { return inv_h_; }
  /// The two pieces of W in q = r / h, for q <= 1/2 and for 1/2 < q < 1, with the arithmetic of
  /// value(): for any type with float arithmetic (e.g. eight SIMD lanes evaluated together).
  template <class T>
  T inner(const T& q) const {
    return k_ * (6.0f * q * q * (q - 1.0f) + 1.0f);
  }
  template <class T>
  T outer(const T& q) const {
    const T a = 1.0f - q;
    return 2.0f * k_ * a * a * a;
  }

  /// value(r) and gradient_factor(r) in one go (one branch), for loops that need both.
  void value_and_gradient(float r, float& w, float& g) const {
    const float q = r * inv_h_;
    if (q >= 1.0f) {
      w = g = 0.0f;
    } else if (q <= 0.5f) {
      w = k_ * (6.0f * q * q * (q - 1.0f) + 1.0f);
      g = k_ * inv_h_ * inv_h_ * (18.0f * q - 12.0f);
    } else {
      const float a = 1.0f - q;
      w = 2.0f * k_ * a * a * a;
      g = -6.0f * k_ * inv_h_ * a * a / r;
    }
  }

  /// Scalar g(r) with grad W(x_i - x_j) = g * (x_i - x_j) (unit: 1/m^5). Finite at r = 0.
  float gradient_factor(float r) const {
    const float q = r * inv_h_;
    if (q >= 1.0f) return 0.0f;
    if (q <= 0.5f) return k_ * inv_h_ * inv_h_ * (18.0f * q - 12.0f);
    const float a = 1.0f - q;
    return -6.0f * k_ * inv_h_ * a * a / r;
  }

 private:
  float h_, inv_h_, k_;
};

/// Cohesion spline of Akinci et al. 2013 (surface tension), support h: repulsive below h/2,
/// attractive between h/2 and h. Unit: 1/m^3.
class CohesionKernel {
 public:
  explicit CohesionKernel(float h)
      : h_(h), k_(32.0f / (std::numbers::pi_v<float> * std::pow(h, 9.0f))), c_(std::pow(h, 6.0f) / 64.0f) {}
  float value(float r) const {
    if (r >= h_ || r <= 0.0f) return 0.0f;
    const float a = (h_ - r) * r;
    const float a3 = a * a * a;
    return 2.0f * r > h_ ? k_ * a3 : k_ * (2.0f * a3 - c_);
  }

 private:
  float h_, k_, c_;
};

/// Adhesion kernel of Akinci et al. 2013 (fluid-boundary attraction), non-zero for h/2 < r < h.
/// Unit: 1/m^3.
class AdhesionKernel {
 public:
  explicit AdhesionKernel(float h) : h_(h), k_(0.007f / std::pow(h, 3.25f)) {}
  float value(float r) const {
    if (r >= h_ || 2.0f * r <= h_) return 0.0f;
    return k_ * std::pow(-4.0f * r * r / h_ + 6.0f * r - 2.0f * h_, 0.25f);
  }
  float support() const { return h_; }
  /// The constant 0.007 / h^3.25.
  float coefficient() const { return k_; }

 private:
  float h_, k_;
};

}  // namespace hemo
