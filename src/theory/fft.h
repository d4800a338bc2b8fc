#pragma once

// Private to the library (not installed): the one FFT used by bandwidth.cpp, spectrum.cpp and
// transfer_function_2d_bandwidth.cpp, so that their spectra agree bin for bin.
//
// FFTs: KissFFT's header-only C++ template (BSD-3-Clause; FFTW would be GPL), which gives double
// precision without linking a kissfft library.

#include <nyqvol/core/numeric.h>

#include <kissfft/kissfft.hh>

#include <algorithm>
#include <complex>
#include <cstddef>
#include <optional>
#include <vector>

namespace nyqvol::detail {

/// Largest prime factor of a length for which kissfft's own mixed-radix transform is used.
/// kissfft's generic butterfly costs p multiply-adds per output for a prime factor p; Bluestein's
/// chirp-z costs about three power-of-two FFTs of >= 2x the length, some 12 log2(4n) per output,
/// which is more than 64 for every length we see. (A prime length such as 8191, the default
/// transfer-function sampling, would otherwise cost O(n^2).)
constexpr std::size_t kMaxDirectRadix = 64;

/// Largest prime factor of n (1 for n <= 1).
inline std::size_t largestPrimeFactor(std::size_t n) {
  std::size_t largest = 1;
  for (std::size_t p = 2; p * p <= n; ++p)
    while (n % p == 0) {
      largest = p;
      n /= p;
    }
  return n > 1 ? n : largest;
}

/// Forward DFT X_m = sum_j x_j exp(-2 pi i j m / n) of any length n >= 1, unscaled.
/// Lengths whose largest prime factor is at most kMaxDirectRadix go through kissfft directly;
/// the others through Bluestein's chirp-z on power-of-two kissfft transforms (exact, not an
/// approximation: the same DFT up to rounding).
/// @note Not thread safe (scratch buffers; kissfft's generic butterfly has mutable scratch too):
///       one object per task.
class Dft {
 public:
  using Complex = std::complex<double>;

  explicit Dft(std::size_t n) : mN(n) {
    if (largestPrimeFactor(n) <= kMaxDirectRadix) {
      mDirect.emplace(n, false);
      return;
    }
    // Bluestein: jm = (j^2 + m^2 - (m-j)^2) / 2 turns the DFT into a convolution with the chirp
    // exp(i pi j^2 / n), done by power-of-two FFTs of length >= 2n - 1.
    std::size_t m = 1;
    while (m < 2 * n - 1) m *= 2;
    mForward.emplace(m, false);
    mInverse.emplace(m, true);
    mChirp.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
      // exp(i pi j^2 / n) repeats when j^2 moves by 2n; reducing modulo 2n in integers keeps the
      // phase exact for long signals where j^2 as a double would lose the low bits.
      const std::size_t q = (j * j) % (2 * n);
      mChirp[j] = std::polar(1.0, kPi * double(q) / double(n));
    }
    std::vector<Complex> kernel(m, Complex(0.0));
    kernel[0] = mChirp[0];
    for (std::size_t j = 1; j < n; ++j) kernel[j] = kernel[m - j] = mChirp[j];
    mKernelSpectrum.resize(m);
    mForward->transform(kernel.data(), mKernelSpectrum.data());
    mA.resize(m);
    mB.resize(m);
  }

  /// The transform length n.
  std::size_t size() const { return mN; }
  /// Whether kissfft transforms this length itself (else Bluestein does, at several times the
  /// cost, and a real input no longer halves it).
  bool direct() const { return mDirect.has_value(); }

  /// out[0..n-1] = DFT of in[0..n-1]. in and out must not overlap.
  void forward(const Complex* in, Complex* out) {
    if (mDirect) {
      mDirect->transform(in, out);
      return;
    }
    bluestein(in, out, mN);
  }

  /// As forward(const Complex*, Complex*); resizes out to n.
  void forward(const std::vector<Complex>& in, std::vector<Complex>& out) {
    out.resize(mN);
    forward(in.data(), out.data());
  }

  /// DFT of the real sequence in[0..n-1]: writes only bins 0 .. n/2 to out[0 .. n/2] (the others
  /// are their complex conjugates, X_{n-m} = conj(X_m)). in and out must not overlap.
  /// For even n with a direct (smooth) length, the 2(n/2) reals go through one complex FFT of
  /// length n/2 (kissfft's transform_real), about half the work of the full transform.
  void forwardReal(const double* in, Complex* out) {
    const std::size_t half = mN / 2;
    if (mDirect && mN % 2 == 0) {
      if (!mHalf) {
        mHalf.emplace(half, false);
        mHalfOut.resize(half);
      }
      mHalf->transform_real(in, mHalfOut.data());
      out[0] = mHalfOut[0].real();
      out[half] = mHalfOut[0].imag();  // transform_real packs X_{n/2} there
      std::copy(mHalfOut.begin() + 1, mHalfOut.end(), out + 1);
      return;
    }
    if (mDirect) {
      mRealIn.assign(in, in + mN);
      mRealOut.resize(mN);
      mDirect->transform(mRealIn.data(), mRealOut.data());
      std::copy(mRealOut.begin(), mRealOut.begin() + std::ptrdiff_t(half + 1), out);
      return;
    }
    bluestein(in, out, half + 1);
  }

 private:
  /// Bins 0 .. bins-1 of the DFT of in[0..n-1] (Complex or real samples) by Bluestein.
  template <class Sample>
  void bluestein(const Sample* in, Complex* out, std::size_t bins) {
    const std::size_t m = mA.size();
    std::fill(mA.begin(), mA.end(), Complex(0.0));
    for (std::size_t j = 0; j < mN; ++j) mA[j] = in[j] * std::conj(mChirp[j]);
    mForward->transform(mA.data(), mB.data());
    for (std::size_t j = 0; j < m; ++j) mB[j] *= mKernelSpectrum[j];
    mInverse->transform(mB.data(), mA.data());
    for (std::size_t k = 0; k < bins; ++k) out[k] = std::conj(mChirp[k]) * mA[k] / double(m);
  }

  std::size_t mN;
  std::optional<kissfft<double>> mDirect;
  // forwardReal()'s half-length plan and output, made on its first call.
  std::optional<kissfft<double>> mHalf;
  std::vector<Complex> mHalfOut;
  // forwardReal()'s complex copies for odd direct lengths.
  std::vector<Complex> mRealIn, mRealOut;
  // Bluestein.
  std::optional<kissfft<double>> mForward, mInverse;
  std::vector<Complex> mChirp, mKernelSpectrum, mA, mB;
};

}  // namespace nyqvol::detail
