// The packet kernel for AVX2, built with -mavx2 (src/CMakeLists.txt), run only where the CPU has
// it (fast_packets.cpp).
#include "render/integrate/packets/packet_kernel_impl.h"

namespace nyqvol::packet {
#if XSIMD_WITH_AVX2
Kernel kernelAvx2() { return kernelFor<xsimd::avx2>("avx2"); }
#else
Kernel kernelAvx2() { return {}; }
#endif
}  // namespace nyqvol::packet
