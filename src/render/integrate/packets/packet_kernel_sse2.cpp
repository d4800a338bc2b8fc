// The packet kernel for SSE2, the x86-64 baseline (packet_kernel_impl.h).
#include "render/integrate/packets/packet_kernel_impl.h"

namespace nyqvol::packet {
#if XSIMD_WITH_SSE2
Kernel kernelSse2() { return kernelFor<xsimd::sse2>("sse2"); }
#else
Kernel kernelSse2() { return {}; }
#endif
}  // namespace nyqvol::packet
