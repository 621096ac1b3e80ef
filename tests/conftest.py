"""Test session set-up shared by every test module."""

# voodoo's process settings (one BLAS thread, heap-kept temporaries) must come before numpy
# loads, as in the voodoo command; a test module that imports dask first would otherwise give
# the tests in this process a threaded BLAS, whose other summation order changes a track's last
# digits, and the tracker's discrete choices (points kept, a limb resized) can grow them
import voodoo_cli  # noqa: F401
