"""Run by run_consumer_test.cmake from a moved install prefix: the installed package imports from
there (not from the build tree) and renders with a bundled preset."""
import sys

import numpy
import nyqvol

prefix = sys.argv[1]
assert nyqvol.__file__.startswith(prefix), nyqvol.__file__
volume = nyqvol.Volume(numpy.ones((4, 4, 4), "float32"))
tf = nyqvol.TransferFunction.load("hipip")
image, stats = nyqvol.render(volume, tf, nyqvol.Camera.orbit(volume, size=(8, 8)), size=(8, 8))
assert image.shape == (8, 8, 4) and stats["rays"] == 64, (image.shape, stats["rays"])
print("python from the moved prefix:", nyqvol.__file__)
# Reading an image opens libnyqvol_oiio.so, which the moved libnyqvol finds beside itself.
out = prefix.rstrip("/") + "-python.exr"
nyqvol.write_image(out, image)
assert (nyqvol.read_image(out) == image).all()
print("python read an image through the moved prefix's OpenImageIO plugin")
