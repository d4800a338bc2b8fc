/// @file holdout_volumes.h
/// Hold-out volumes for the adaptive-sampling measurements (compare_bench, docs/theory.md): four
/// synthetic fields that no step rule was tuned on, two like medical scans (a CT-like phantom with
/// noise and thin dense shells, an MR-like head with soft tissue classes, a bias field and noise)
/// and two like simulations (a turbulent density with a Kolmogorov-like spectrum, a wrinkled
/// premixed flame front), each with a gentle and a sharp transfer function written here. Every
/// value is computed from the voxel's indices (hashed noise, fixed modes), so the volumes are the
/// same on every machine and at every thread count.
#pragma once

#include "support/synthetic_ct.h"

#include <nyqvol/core/numeric.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/theory/transfer_function.h>

#include <glm/glm.hpp>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace nyqvol::test {

struct HoldoutVolume {
  std::string name;
  Volume volume;
  TransferFunction gentle, sharp;
};

/// A deterministic value in [-1/2, 1/2] from three indices and a seed.
inline double holdoutNoise(int i, int j, int k, std::uint32_t seed) {
  std::uint32_t x = std::uint32_t(i) * 73856093u ^ std::uint32_t(j) * 19349663u ^ std::uint32_t(k) * 83492791u ^ seed;
  x ^= x >> 13;
  x *= 0x5bd1e995u;
  x ^= x >> 15;
  return double(x & 0xffffu) / 65535.0 - 0.5;
}

/// Position of voxel v of n on [-1, 1].
inline double holdoutCoordinate(int v, int n) { return -1.0 + 2.0 * double(v) / double(n - 1); }

template <class F>
Volume holdoutField(const std::string& name, glm::ivec3 dims, F&& value) {
  std::vector<float> values(std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z));
  std::size_t at = 0;
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) values[at++] = float(value(i, j, k));
  return makeDenseVolume(dims, values, name);
}

inline TransferFunction holdoutTf(std::vector<TfPoint> points, double lo, double hi, const std::string& name) {
  return TransferFunction(std::move(points), {lo, hi}, name);
}

/// CT-like: tests/support/synthetic_ct.h's phantom (a noisy body about 90, two thin shells about
/// 240), 8-bit integers. Gentle: a ramp through the body to the shells; sharp: one narrow peak on
/// the shells' flanks (an iso-surface at 165).
inline HoldoutVolume holdoutCt(int n = 80) {
  const glm::ivec3 dims(n, n, n);
  Volume v = holdoutField("holdout_ct", dims, [&](int i, int j, int k) { return syntheticCtValue(i, j, k, dims); });
  TransferFunction gentle = holdoutTf({{0, {0, 0, 0}, 0},
                                       {60, {0.8f, 0.5f, 0.4f}, 0},
                                       {110, {0.9f, 0.6f, 0.5f}, 0.01},
                                       {200, {1, 0.9f, 0.8f}, 0.08},
                                       {255, {1, 1, 1}, 0.3}},
                                      0, 255, "holdout_ct");
  TransferFunction sharp = holdoutTf({{0, {0, 0, 0}, 0},
                                      {158, {1, 0.9f, 0.8f}, 0},
                                      {165, {1, 0.9f, 0.8f}, 1.0},
                                      {172, {1, 0.9f, 0.8f}, 0},
                                      {255, {0, 0, 0}, 0}},
                                     0, 255, "holdout_ct_sharp");
  return {"holdout_ct", std::move(v), std::move(gentle), std::move(sharp)};
}

/// MR-like head: a scalp shell, grey matter, white matter and ventricles as nested ellipsoids with
/// edges about 1.5 voxels wide, a smooth multiplicative bias field (+-10%) and noise (+-2% of the
/// white-matter level), 12-bit-like integers. Gentle: soft ramps over the tissue classes; sharp: a
/// narrow peak at the grey/white boundary.
inline HoldoutVolume holdoutMr(int n = 80) {
  const glm::ivec3 dims(n, n, n);
  const double h = 2.0 / double(n - 1);
  Volume v = holdoutField("holdout_mr", dims, [&](int i, int j, int k) {
    const glm::dvec3 p(holdoutCoordinate(i, n), holdoutCoordinate(j, n), holdoutCoordinate(k, n));
    const auto inside = [&](glm::dvec3 radii, glm::dvec3 centre) {
      const double e = glm::length((p - centre) / radii);
      return 1.0 - glm::smoothstep(1.0 - 1.5 * h, 1.0 + 1.5 * h, e);
    };
    double value = 300.0 * inside({0.9, 0.8, 0.95}, {0, 0, 0});   // scalp and CSF
    value += 300.0 * inside({0.78, 0.68, 0.84}, {0, 0, 0});       // grey matter (600)
    value += 200.0 * inside({0.6, 0.5, 0.66}, {0, 0.03, 0});      // white matter (800)
    value -= 600.0 * inside({0.12, 0.2, 0.25}, {0.15, 0.05, 0});  // ventricles (200)
    value -= 600.0 * inside({0.12, 0.2, 0.25}, {-0.15, 0.05, 0});
    const double bias = 1.0 + 0.1 * std::sin(1.3 * p.x + 0.7 * p.y) * std::cos(0.9 * p.z);
    return std::round(std::max(0.0, value * bias + 32.0 * holdoutNoise(i, j, k, 7u)));
  });
  TransferFunction gentle = holdoutTf({{0, {0, 0, 0}, 0},
                                       {150, {0.3f, 0.3f, 0.6f}, 0},
                                       {350, {0.5f, 0.4f, 0.7f}, 0.005},
                                       {650, {0.9f, 0.6f, 0.5f}, 0.02},
                                       {900, {1, 0.95f, 0.9f}, 0.06},
                                       {1100, {1, 1, 1}, 0.1}},
                                      0, 1100, "holdout_mr");
  TransferFunction sharp = holdoutTf({{0, {0, 0, 0}, 0},
                                      {685, {1, 0.85f, 0.7f}, 0},
                                      {700, {1, 0.85f, 0.7f}, 0.8},
                                      {715, {1, 0.85f, 0.7f}, 0},
                                      {1100, {0, 0, 0}, 0}},
                                     0, 1100, "holdout_mr_sharp");
  return {"holdout_mr", std::move(v), std::move(gentle), std::move(sharp)};
}

/// Turbulent density: 64 Fourier modes with wave numbers from 1 to 12 cycles per box, amplitude
/// |k|^(-11/6) (a k^(-5/3) energy spectrum), fixed pseudo-random directions and phases, under a
/// smooth spherical envelope; float values in about [0, 1]. Gentle: a ramp over the dense half;
/// sharp: two narrow peaks (iso-surfaces at 0.55 and 0.75).
inline HoldoutVolume holdoutTurbulence(int n = 64) {
  struct Mode {
    glm::dvec3 k;
    double amplitude, phase;
  };
  std::vector<Mode> modes;
  std::uint32_t state = 12345u;
  const auto uniform = [&] {
    state = state * 1664525u + 1013904223u;
    return double(state >> 8) / double(1u << 24);
  };
  for (int m = 0; m < 64; ++m) {
    const double magnitude = 1.0 + 11.0 * uniform();
    const double z = 2.0 * uniform() - 1.0, phi = 2.0 * kPi * uniform();
    const glm::dvec3 dir(std::sqrt(1.0 - z * z) * std::cos(phi), std::sqrt(1.0 - z * z) * std::sin(phi), z);
    modes.push_back({dir * magnitude * kPi, std::pow(magnitude, -11.0 / 6.0), 2.0 * kPi * uniform()});
  }
  Volume v = holdoutField("holdout_turbulence", glm::ivec3(n), [&](int i, int j, int k) {
    const glm::dvec3 p(holdoutCoordinate(i, n), holdoutCoordinate(j, n), holdoutCoordinate(k, n));
    double s = 0.0;
    for (const Mode& m : modes) s += m.amplitude * std::cos(glm::dot(m.k, p) + m.phase);
    const double envelope = std::exp(-1.5 * glm::dot(p, p));
    return std::clamp(envelope * (0.55 + 0.35 * s), 0.0, 1.0);
  });
  TransferFunction gentle = holdoutTf({{0, {0, 0, 0}, 0},
                                       {0.3, {0.2f, 0.3f, 0.8f}, 0},
                                       {0.5, {0.6f, 0.5f, 0.8f}, 0.03},
                                       {0.8, {1, 0.7f, 0.3f}, 0.12},
                                       {1, {1, 1, 0.9f}, 0.3}},
                                      0, 1, "holdout_turbulence");
  TransferFunction sharp = holdoutTf({{0, {0, 0, 0}, 0},
                                      {0.535, {0.3f, 0.55f, 1}, 0},
                                      {0.55, {0.3f, 0.55f, 1}, 0.4},
                                      {0.565, {0.3f, 0.55f, 1}, 0},
                                      {0.735, {1, 0.5f, 0.15f}, 0},
                                      {0.75, {1, 0.5f, 0.15f}, 1.5},
                                      {0.765, {1, 0.5f, 0.15f}, 0},
                                      {1, {0, 0, 0}, 0}},
                                     0, 1, "holdout_turbulence_sharp");
  return {"holdout_turbulence", std::move(v), std::move(gentle), std::move(sharp)};
}

/// Premixed flame: a progress variable c = (1 + tanh(d / 1.5 voxels)) / 2 across a front
/// wrinkled by four sine modes, plus a weak hot-product term behind it; float values in [0, 1].
/// Gentle: a ramp from fresh to burnt gas; sharp: a narrow peak on the front (c = 0.5).
inline HoldoutVolume holdoutFlame(int n = 64) {
  const double h = 2.0 / double(n - 1);
  Volume v = holdoutField("holdout_flame", glm::ivec3(n), [&](int i, int j, int k) {
    const glm::dvec3 p(holdoutCoordinate(i, n), holdoutCoordinate(j, n), holdoutCoordinate(k, n));
    const double front = 0.25 * std::sin(3.0 * p.x + 0.5) * std::cos(2.0 * p.z) + 0.12 * std::sin(7.0 * p.z + 1.0) +
                         0.08 * std::cos(9.0 * p.x - 2.0 * p.z) + 0.05 * std::sin(13.0 * (p.x + p.z));
    const double d = (p.y - front) / (1.5 * h);
    const double c = 0.5 * (1.0 + std::tanh(d));
    const double products = 0.1 * c * std::exp(-2.0 * glm::dot(p, p));
    return std::clamp(0.9 * c + products, 0.0, 1.0);
  });
  TransferFunction gentle = holdoutTf(
      {{0, {0, 0, 0}, 0}, {0.1, {0.2f, 0.3f, 0.9f}, 0}, {0.5, {1, 0.6f, 0.2f}, 0.02}, {1, {1, 0.95f, 0.7f}, 0.06}}, 0,
      1, "holdout_flame");
  TransferFunction sharp = holdoutTf({{0, {0, 0, 0}, 0},
                                      {0.42, {1, 0.6f, 0.2f}, 0},
                                      {0.45, {1, 0.6f, 0.2f}, 1.0},
                                      {0.48, {1, 0.6f, 0.2f}, 0},
                                      {1, {0, 0, 0}, 0}},
                                     0, 1, "holdout_flame_sharp");
  return {"holdout_flame", std::move(v), std::move(gentle), std::move(sharp)};
}

/// Every hold-out, by name.
inline std::vector<std::string> holdoutNames() {
  return {"holdout_ct", "holdout_mr", "holdout_turbulence", "holdout_flame"};
}

inline HoldoutVolume holdoutByName(const std::string& name) {
  if (name == "holdout_ct") return holdoutCt();
  if (name == "holdout_mr") return holdoutMr();
  if (name == "holdout_turbulence") return holdoutTurbulence();
  return holdoutFlame();
}

}  // namespace nyqvol::test
