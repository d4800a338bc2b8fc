"""nyqvol: Nyquist-aware CPU volume ray casting from numpy.

Implements Bergner, Moeller, Weiskopf and Muraki (IEEE TVCG 2006): the composite of a transfer
function g and data f has essential maximum frequency v_g * max|f'| (eq. 13), so a ray needs
steps no finer than that, and an adaptive ray caster can step by a max-filtered |grad f| (§4.1).

    import numpy as np, nyqvol
    z, y, x = np.mgrid[-1:1:64j, -1:1:64j, -1:1:64j]
    vol = nyqvol.Volume(np.exp(-4 * (x*x + y*y + z*z)).astype(np.float32))
    tf = nyqvol.TransferFunction([(0.2, (0.2, 0.4, 1.0), 0.0), (0.8, (1.0, 0.9, 0.6), 0.5)])
    image, stats = nyqvol.render(vol, tf, nyqvol.Camera.orbit(vol), size=(256, 256))

Arrays are indexed [z, y, x] (x fastest in memory, the library's order); spacing and origin are
(x, y, z). Volume(a) borrows a uint8, int8, uint16, int16 or float32 array's buffer, reading it in
place without a copy: do not change the array afterwards, or pass Volume(a, copy=True). Images are float32 (height, width, 4), premultiplied linear RGBA, row 0 at the top.
Bad parameters raise ValueError; problems with files and their contents raise nyqvol.InputError.
"""

from ._nyqvol import (  # noqa: F401  (the public surface)
    DEFAULT_MAX_SAMPLES,
    Camera,
    __version__,
    InputError,
    Renderer,
    TransferFunction,
    TransferFunction2D,
    Volume,
    compare,
    info,
    load,
    read_image,
    simd_kernels,
    snr,
    write_image,
)

__all__ = [
    "Camera", "InputError", "Renderer", "TransferFunction", "TransferFunction2D", "Volume",
    "compare", "info", "load", "read_image", "render", "simd_kernels", "snr", "write_image",
    "DEFAULT_MAX_SAMPLES",
]


def render(volume, tf, camera, **options):
    """Renders `volume` with transfer function `tf` seen by `camera`; returns (image, stats).

    The keyword options are Renderer.render's (size: the one Camera.orbit framed for, else
    (512, 512); sampling="uniform", step=0.5 as the CLI; oversample=2, window=4, shading=None,
    threads=0, ...). Each call derives the volume's
    gradient, filters and tables anew: render several views or settings of one scene through a
    Renderer(volume, tf), which keeps them.
    """
    return Renderer(volume, tf).render(camera, **options)
