// The packet kernel for AVX-512 (F), built with -mavx512f (src/CMakeLists.txt), run only where the
// CPU has it (fast_packets.cpp).
#include "render/integrate/packets/packet_kernel_impl.h"

namespace nyqvol::packet {
#if XSIMD_WITH_AVX512F
Kernel kernelAvx512() { return kernelFor<xsimd::avx512f>("avx512"); }
#else
Kernel kernelAvx512() { return {}; }
#endif
}  // namespace nyqvol::packet
