/// @file transfer_function_2d_layers.h
/// (internal) What transfer_function_2d.cpp (the type) and transfer_function_2d_bandwidth.cpp (its
/// spectral analysis) share: the exact double-precision evaluation of the layers and the lazily
/// built bandwidth spectra.
#pragma once

#include <nyqvol/theory/transfer_function_2d.h>

#include <glm/glm.hpp>

#include <array>
#include <map>
#include <mutex>
#include <vector>

namespace nyqvol {

namespace detail {

/// Colour and extinction of one layer, or a running sum of layers by the file's rule.
struct SampleD {
  double tau = 0.0;
  glm::dvec3 emission{0.0};  // sum tau_i c_i
  glm::dvec3 single{0.0};    // the colour when at most one layer has tau_i > 0
  glm::dvec3 fallback{0.0};  // the colour where tau = 0
  int layers = 0;
  bool haveFallback = false;

  void add(double t, const glm::dvec3& c) {
    if (!(t > 0.0)) return;
    tau += t;
    emission += t * c;
    single = c;
    ++layers;
  }
  void offerFallback(const glm::dvec3& c) {
    if (!haveFallback) fallback = c;
    haveFallback = true;
  }
  glm::dvec3 color() const {
    if (layers == 0) return fallback;
    if (layers == 1) return single;
    return glm::clamp(emission / tau, 0.0, 1.0);
  }
};

/// Exact layers at (v, g), both already clamped into D (vd x gd), by the file rule of
/// transfer_function_2d.h.
SampleD evaluateLayers(const TfLayers2D& layers, const std::array<double, 2>& vd, const std::array<double, 2>& gd,
                       double v, double g);

}  // namespace detail

/// Power spectra of the four channels, built once on the first bandwidth query.
struct TransferFunction2D::BandwidthCache {
  std::once_flag once;
  int n = 0;          // samples per axis; bins a, b = 0 .. n-1 of the quadrant
  double binV = 0.0;  // frequency spacing along v, cycles per data unit
  double binG = 0.0;  // along g, cycles per gradient unit
  std::array<bool, 4> active{};
  std::array<double, 4> total{};            // non-DC energy per channel
  std::array<std::vector<double>, 4> half;  // per quadrant bin a + n b: half its energy (all sign twins)
  std::mutex mutex;
  std::map<std::array<double, 3>, double> quantiles;  // (|l_v|, |l_g|, fraction) -> v_l
};

}  // namespace nyqvol
